"""SE(2) pose-graph optimisation by Levenberg-Marquardt on sparse normal equations.

Nodes are poses ``x_i = (x, y, theta)``; an edge ``(i, j, z_ij, Omega_ij)`` says
"pose ``j`` seen from pose ``i`` is ``z_ij``" with information matrix ``Omega``.
The error is ``e_ij = t2v(Z_ij^-1 X_i^-1 X_j)`` and the solver minimises
``sum rho(e^T Omega e)`` with analytic Jacobians, the first node fixed (the gauge).
A robust kernel (Huber or Cauchy, by iteratively reweighted least squares) damps
the pull of a bad edge. gtsam is used instead when installed and asked for.

References
----------
.. [1] G. Grisetti, R. Kümmerle, C. Stachniss, W. Burgard, "A tutorial on
   graph-based SLAM", IEEE ITS Magazine 2(4), 2010.
.. [2] F. Lu, E. Milios, "Globally consistent range scan alignment for environment
   mapping", Autonomous Robots 4, 1997.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sim2d.slam.se2 import compose, inverse, wrap_angle
from workbench.errors import WorkbenchError

__all__ = ["Edge", "PoseGraph", "OptimizeOptions", "OptimizeResult"]

KERNELS = ("none", "huber", "cauchy")


@dataclass
class Edge:
    """A relative-pose constraint: pose ``j`` in the frame of pose ``i`` is ``z``.

    Attributes
    ----------
    i, j : int
        Node indices.
    z : (3,) ndarray
        Measured relative pose, metres and radians.
    information : (3, 3) ndarray
        Inverse covariance of ``z``.
    kind : str
        Free label ("odometry", "scan", "landmark").
    """

    i: int
    j: int
    z: np.ndarray
    information: np.ndarray
    kind: str = "odometry"


@dataclass(frozen=True)
class OptimizeOptions:
    """Settings of :meth:`PoseGraph.optimize`.

    Attributes
    ----------
    max_iterations : int
    tolerance : float
        Stop when the relative decrease of the cost is below this.
    kernel : str
        "none", "huber" or "cauchy" (robust kernel on the Mahalanobis distance).
    kernel_width : float
        Kernel width on ``sqrt(e^T Omega e)``.
    initial_lambda : float
        Starting Levenberg-Marquardt damping.
    use_gtsam : bool
        Use gtsam's Levenberg-Marquardt when it is importable.
    """

    max_iterations: int = 50
    tolerance: float = 1e-9
    kernel: str = "none"
    kernel_width: float = 3.0
    initial_lambda: float = 1e-4
    use_gtsam: bool = False

    def __post_init__(self) -> None:
        if self.kernel not in KERNELS:
            raise WorkbenchError(f"OptimizeOptions: `kernel` must be one of {KERNELS}, "
                                 f"got {self.kernel!r}")


@dataclass
class OptimizeResult:
    """Outcome of :meth:`PoseGraph.optimize`.

    Attributes
    ----------
    poses : (N, 3) ndarray
    initial_cost, final_cost : float
        ``0.5 * sum rho(e^T Omega e)`` before and after.
    iterations : int
    converged : bool
    backend : str
        "scipy" or "gtsam".
    """

    poses: np.ndarray
    initial_cost: float
    final_cost: float
    iterations: int
    converged: bool
    backend: str = "scipy"


def _edge_error_and_jacobians(xi, xj, z):
    """Error (3,) and Jacobians (3, 3) wrt ``xi`` and ``xj`` (Grisetti et al. 2010)."""
    ci, si = np.cos(xi[2]), np.sin(xi[2])
    cz, sz = np.cos(z[2]), np.sin(z[2])
    Ri_T = np.array([[ci, si], [-si, ci]])
    Rz_T = np.array([[cz, sz], [-sz, cz]])
    dt = xj[:2] - xi[:2]
    e = np.empty(3)
    e[:2] = Rz_T @ (Ri_T @ dt - z[:2])
    e[2] = wrap_angle(xj[2] - xi[2] - z[2])
    dRi_T = np.array([[-si, ci], [-ci, -si]])
    A = np.zeros((3, 3))
    A[:2, :2] = -Rz_T @ Ri_T
    A[:2, 2] = Rz_T @ dRi_T @ dt
    A[2, 2] = -1.0
    B = np.zeros((3, 3))
    B[:2, :2] = Rz_T @ Ri_T
    B[2, 2] = 1.0
    return e, A, B


@dataclass
class PoseGraph:
    """A graph of SE(2) poses and relative-pose edges.

    Examples
    --------
    A square driven with a biased heading, closed by one loop edge:

    >>> g = PoseGraph()
    >>> for k in range(5):
    ...     _ = g.add_node([k * 0.1, 0.0, 0.0])
    >>> for k in range(4):
    ...     g.add_edge(k, k + 1, [1.0, 0.0, 0.0], np.eye(3))
    >>> g.add_edge(0, 4, [4.0, 0.0, 0.0], np.eye(3) * 100)
    >>> r = g.optimize()
    >>> np.round(r.poses[4], 3).tolist()
    [4.0, 0.0, 0.0]
    """

    nodes: list[np.ndarray] = field(default_factory=list)
    edges: list[Edge] = field(default_factory=list)

    def add_node(self, pose: np.ndarray) -> int:
        """Add a pose (3,); returns its index."""
        p = np.asarray(pose, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise WorkbenchError(f"PoseGraph.add_node: `pose` must be finite (3,), got {pose}")
        self.nodes.append(p.copy())
        return len(self.nodes) - 1

    def add_edge(
        self, i: int, j: int, z: np.ndarray, information: np.ndarray, kind: str = "odometry"
    ) -> None:
        """Add the constraint "pose ``j`` in the frame of pose ``i`` is ``z``"."""
        n = len(self.nodes)
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise WorkbenchError(f"PoseGraph.add_edge: nodes ({i}, {j}) must be distinct and "
                                 f"in [0, {n})")
        z = np.asarray(z, dtype=float).reshape(3)
        info = np.asarray(information, dtype=float).reshape(3, 3)
        if not np.all(np.isfinite(info)) or np.any(np.linalg.eigvalsh(0.5 * (info + info.T)) < 0):
            raise WorkbenchError("PoseGraph.add_edge: `information` must be symmetric PSD")
        self.edges.append(Edge(int(i), int(j), z, info, kind))

    @property
    def poses(self) -> np.ndarray:
        """All poses, ``(N, 3)``."""
        return np.array(self.nodes).reshape(-1, 3)

    def relative_measurement(self, i: int, j: int) -> np.ndarray:
        """Current relative pose of ``j`` in the frame of ``i``."""
        return compose(inverse(self.nodes[i]), self.nodes[j])

    def _cost(self, X, options):
        total = 0.0
        for ed in self.edges:
            e, _, _ = _edge_error_and_jacobians(X[ed.i], X[ed.j], ed.z)
            total += _rho(float(e @ ed.information @ e), options)[0]
        return 0.5 * total

    def optimize(self, options: OptimizeOptions | None = None) -> OptimizeResult:
        """Optimise all poses (the first is held fixed) and store them in the graph."""
        opt = options or OptimizeOptions()
        X = self.poses.copy()
        n = len(X)
        if n == 0:
            return OptimizeResult(X, 0.0, 0.0, 0, True)
        if opt.use_gtsam:
            try:
                return self._optimize_gtsam(opt)
            except ImportError:
                pass
        cost0 = cost = self._cost(X, opt)
        lam = opt.initial_lambda
        converged = False
        it = 0
        for it in range(1, opt.max_iterations + 1):  # noqa: B007
            rows, cols, vals = [], [], []
            b = np.zeros(3 * n)
            for ed in self.edges:
                e, A, B = _edge_error_and_jacobians(X[ed.i], X[ed.j], ed.z)
                w = _rho(float(e @ ed.information @ e), opt)[1]
                om = w * ed.information
                ii, jj = 3 * ed.i, 3 * ed.j
                for (ra, Ja), (cb, Jb) in (
                    ((ii, A), (ii, A)), ((ii, A), (jj, B)), ((jj, B), (ii, A)), ((jj, B), (jj, B))
                ):
                    blk = Ja.T @ om @ Jb
                    r_idx, c_idx = np.meshgrid(np.arange(ra, ra + 3), np.arange(cb, cb + 3),
                                               indexing="ij")
                    rows.append(r_idx.ravel())
                    cols.append(c_idx.ravel())
                    vals.append(blk.ravel())
                b[ii : ii + 3] += A.T @ om @ e
                b[jj : jj + 3] += B.T @ om @ e
            H = sp.csr_matrix(
                (np.concatenate(vals) if vals else np.zeros(0),
                 (np.concatenate(rows) if rows else np.zeros(0, int),
                  np.concatenate(cols) if cols else np.zeros(0, int))),
                shape=(3 * n, 3 * n),
            )
            # Gauge: fix node 0 by a strong prior.
            H = H + sp.diags(np.r_[np.full(3, 1e12), np.zeros(3 * (n - 1))])
            diag = H.diagonal()
            improved = False
            for _ in range(10):
                Hd = H + sp.diags(lam * np.maximum(diag, 1e-9))
                dx = -spla.spsolve(Hd.tocsc(), b)
                Xn = X + dx.reshape(n, 3)
                Xn[:, 2] = wrap_angle(Xn[:, 2])
                cn = self._cost(Xn, opt)
                if cn <= cost:
                    improved = True
                    lam = max(lam / 10.0, 1e-12)
                    break
                lam *= 10.0
            if not improved:
                converged = True
                break
            rel = (cost - cn) / max(cost, 1e-300)
            X, cost = Xn, cn
            if rel < opt.tolerance or cost < 1e-18:
                converged = True
                break
        for k in range(n):
            self.nodes[k] = X[k].copy()
        return OptimizeResult(X, cost0, cost, it, converged)

    def _optimize_gtsam(self, opt: OptimizeOptions) -> OptimizeResult:  # pragma: no cover
        import gtsam  # optional; not installed in CI

        graph = gtsam.NonlinearFactorGraph()
        init = gtsam.Values()
        for k, p in enumerate(self.nodes):
            init.insert(k, gtsam.Pose2(*p))
        graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*self.nodes[0]),
                                         gtsam.noiseModel.Constrained.All(3)))
        for ed in self.edges:
            noise = gtsam.noiseModel.Gaussian.Information(ed.information)
            graph.add(gtsam.BetweenFactorPose2(ed.i, ed.j, gtsam.Pose2(*ed.z), noise))
        c0 = graph.error(init)
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(opt.max_iterations)
        out = gtsam.LevenbergMarquardtOptimizer(graph, init, params).optimize()
        X = np.array([[out.atPose2(k).x(), out.atPose2(k).y(), out.atPose2(k).theta()]
                      for k in range(len(self.nodes))])
        for k in range(len(X)):
            self.nodes[k] = X[k].copy()
        return OptimizeResult(X, c0, graph.error(out), opt.max_iterations, True, "gtsam")


def _rho(s: float, opt: OptimizeOptions) -> tuple[float, float]:
    """Robust kernel value and IRLS weight at squared Mahalanobis distance ``s``."""
    k = opt.kernel_width
    if opt.kernel == "huber":
        r = np.sqrt(s)
        if r <= k:
            return s, 1.0
        return 2 * k * r - k * k, k / r
    if opt.kernel == "cauchy":
        return k * k * np.log1p(s / (k * k)), 1.0 / (1.0 + s / (k * k))
    return s, 1.0
