import numpy as np
import pytest

from sim2d.slam.pose_graph import OptimizeOptions, PoseGraph
from sim2d.slam.se2 import compose, relative
from workbench.errors import WorkbenchError


def _square(n_side=5, side=4.0):
    # Walk the square: straight steps, turn 90 degrees at corners.
    true = [np.zeros(3)]
    step = side / n_side
    for k in range(4 * n_side - 1):
        turn = np.pi / 2 if (k + 1) % n_side == 0 else 0.0
        true.append(compose(true[-1], [step, 0.0, turn]))
    return np.array(true)


def test_square_loop_is_recovered_from_noisy_odometry_and_one_closure():
    rng = np.random.default_rng(0)
    true = _square()
    g = PoseGraph()
    odo = [true[0]]
    meas = []
    for k in range(1, len(true)):
        z = relative(true[k - 1], true[k]) + rng.normal(0, [0.02, 0.02, 0.02])
        z[2] += 0.03  # heading bias: the loop does not close by odometry
        meas.append(z)
        odo.append(compose(odo[-1], z))
    for p in odo:
        g.add_node(p)
    info = np.diag([1 / 0.02**2, 1 / 0.02**2, 1 / 0.03**2])
    for k, z in enumerate(meas):
        g.add_edge(k, k + 1, z, info)
    g.add_edge(len(true) - 1, 0, relative(true[-1], true[0]), np.eye(3) * 1e4, "scan")
    before = np.hypot(*(np.array(odo)[:, :2] - true[:, :2]).T).max()
    r = g.optimize()
    after = np.hypot(*(r.poses[:, :2] - true[:, :2]).T).max()
    assert r.converged and r.final_cost < r.initial_cost
    assert before > 0.5 and after < 0.15
    assert np.allclose(r.poses[0], true[0])


def test_robust_kernel_limits_the_pull_of_a_wrong_edge():
    true = _square()
    def build():
        g = PoseGraph()
        for p in true:
            g.add_node(p)
        for k in range(1, len(true)):
            g.add_edge(k - 1, k, relative(true[k - 1], true[k]), np.eye(3) * 2500)
        g.add_edge(10, 0, [1.0, 1.0, 0.5], np.eye(3) * 2500, "scan")  # wrong closure
        return g
    plain = build().optimize(OptimizeOptions(kernel="none")).poses
    robust = build().optimize(OptimizeOptions(kernel="cauchy", kernel_width=1.0)).poses
    err = lambda P: np.hypot(*(P[:, :2] - true[:, :2]).T).max()  # noqa: E731
    assert err(robust) < 0.5 * err(plain)


def test_bad_edges_raise():
    g = PoseGraph()
    g.add_node([0, 0, 0])
    with pytest.raises(WorkbenchError, match="distinct"):
        g.add_edge(0, 1, [0, 0, 0], np.eye(3))
    g.add_node([1, 0, 0])
    with pytest.raises(WorkbenchError, match="PSD"):
        g.add_edge(0, 1, [1, 0, 0], -np.eye(3))
    with pytest.raises(WorkbenchError, match="kernel"):
        OptimizeOptions(kernel="tukey")


def test_analytic_jacobians_match_finite_differences():
    rng = np.random.default_rng(3)
    X = rng.normal(0, 1, (2, 3))
    Z = rng.normal(0, 1, (1, 3))
    I, J = np.array([0]), np.array([1])
    e, A, B = PoseGraph._linearize(X, I, J, Z)
    h = 1e-6
    for node, jac in ((0, A), (1, B)):
        for k in range(3):
            Xp = X.copy()
            Xp[node, k] += h
            ep, _, _ = PoseGraph._linearize(Xp, I, J, Z)
            assert np.allclose((ep - e)[0] / h, jac[0][:, k], atol=1e-4)
