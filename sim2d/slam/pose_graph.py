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

    def _arrays(self):
        E = len(self.edges)
        I = np.fromiter((e.i for e in self.edges), dtype=np.int64, count=E)
        J = np.fromiter((e.j for e in self.edges), dtype=np.int64, count=E)
        Z = np.array([e.z for e in self.edges]).reshape(E, 3)
        Om = np.array([e.information for e in self.edges]).reshape(E, 3, 3)
        return I, J, Z, Om

    @staticmethod
    def _linearize(X, I, J, Z):
        """Errors (E, 3) and Jacobians A, B (E, 3, 3) of all edges (Grisetti et al. 2010)."""
        xi, xj = X[I], X[J]
        ci, si = np.cos(xi[:, 2]), np.sin(xi[:, 2])
        cz, sz = np.cos(Z[:, 2]), np.sin(Z[:, 2])
        dt = xj[:, :2] - xi[:, :2]
        # Ri^T dt and dRi^T/dtheta dt
        q = np.stack([ci * dt[:, 0] + si * dt[:, 1], -si * dt[:, 0] + ci * dt[:, 1]], 1)
        dq = np.stack([-si * dt[:, 0] + ci * dt[:, 1], -ci * dt[:, 0] - si * dt[:, 1]], 1)
        RzT = np.stack([np.stack([cz, sz], 1), np.stack([-sz, cz], 1)], 1)  # (E, 2, 2)
        RiT = np.stack([np.stack([ci, si], 1), np.stack([-si, ci], 1)], 1)
        e = np.empty((len(I), 3))
        e[:, :2] = np.einsum("eij,ej->ei", RzT, q - Z[:, :2])
        e[:, 2] = wrap_angle(xj[:, 2] - xi[:, 2] - Z[:, 2])
        M = np.einsum("eij,ejk->eik", RzT, RiT)
        A = np.zeros((len(I), 3, 3))
        B = np.zeros((len(I), 3, 3))
        A[:, :2, :2] = -M
        A[:, :2, 2] = np.einsum("eij,ej->ei", RzT, dq)
        A[:, 2, 2] = -1.0
        B[:, :2, :2] = M
        B[:, 2, 2] = 1.0
        return e, A, B

    def _cost(self, X, options, arrays=None):
        if not self.edges:
            return 0.0
        I, J, Z, Om = arrays or self._arrays()
        e, _, _ = self._linearize(X, I, J, Z)
        s = np.einsum("ei,eij,ej->e", e, Om, e)
        return 0.5 * float(np.sum(_rho_vec(s, options)[0]))

    def optimize(self, options: OptimizeOptions | None = None) -> OptimizeResult:
        """Optimise all poses (the first is held fixed) and store them in the graph."""
        opt = options or OptimizeOptions()
        X = self.poses.copy()
        n = len(X)
        if n == 0 or not self.edges:
            return OptimizeResult(X, 0.0, 0.0, 0, True)
        if opt.use_gtsam:
            try:
                return self._optimize_gtsam(opt)
            except ImportError:
                pass
        arrays = self._arrays()
        I, J, Z, Om = arrays
        cost0 = cost = self._cost(X, opt, arrays)
        lam = opt.initial_lambda
        converged = False
        it = 0
        k3 = np.arange(3)
        for it in range(1, opt.max_iterations + 1):  # noqa: B007
            e, A, B = self._linearize(X, I, J, Z)
            s = np.einsum("ei,eij,ej->e", e, Om, e)
            w = _rho_vec(s, opt)[1]
            W = Om * w[:, None, None]
            rows, cols, vals = [], [], []
            for (ia, Ja), (ib, Jb) in (((I, A), (I, A)), ((I, A), (J, B)),
                                       ((J, B), (I, A)), ((J, B), (J, B))):
                blk = np.einsum("eki,ekl,elj->eij", Ja, W, Jb)
                rows.append((3 * ia[:, None, None] + k3[None, :, None]).repeat(3, 2).ravel())
                cols.append((3 * ib[:, None, None] + k3[None, None, :]).repeat(3, 1).ravel())
                vals.append(blk.ravel())
            H = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                              shape=(3 * n, 3 * n))
            b = np.zeros(3 * n)
            We = np.einsum("eij,ej->ei", W, e)
            np.add.at(b, (3 * I[:, None] + k3).ravel(), np.einsum("eki,ek->ei", A, We).ravel())
            np.add.at(b, (3 * J[:, None] + k3).ravel(), np.einsum("eki,ek->ei", B, We).ravel())
            # Gauge: fix node 0 by a strong prior.
            H = H + sp.diags(np.r_[np.full(3, 1e12), np.zeros(3 * (n - 1))])
            diag = H.diagonal()
            improved = False
            for _ in range(10):
                Hd = H + sp.diags(lam * np.maximum(diag, 1e-9))
                dx = -spla.spsolve(Hd.tocsc(), b)
                Xn = X + dx.reshape(n, 3)
                Xn[:, 2] = wrap_angle(Xn[:, 2])
                cn = self._cost(Xn, opt, arrays)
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


def _rho_vec(s: np.ndarray, opt: OptimizeOptions) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised robust kernel: values and IRLS weights at squared distances ``s``."""
    k = opt.kernel_width
    s = np.asarray(s, dtype=float)
    if opt.kernel == "huber":
        r = np.sqrt(s)
        inside = r <= k
        return (np.where(inside, s, 2 * k * r - k * k),
                np.where(inside, 1.0, k / np.maximum(r, 1e-300)))
    if opt.kernel == "cauchy":
        return k * k * np.log1p(s / (k * k)), 1.0 / (1.0 + s / (k * k))
    return s, np.ones_like(s)
