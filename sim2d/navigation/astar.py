"""Global planner: A* on the 8-connected costmap with cost-aware edge weights.

Entering a cell of cost ``c`` (0-252) costs its step length (metres) times
``1 + cost_weight * c / 252``: free space is shortest-path, inflated space near
walls is avoided the way ROS ``navfn``/``global_planner`` avoid it. Cells at or
above ``lethal_cost`` (default 253, inscribed: the robot would touch a wall) are
blocked, and unknown cells (255) too unless ``allow_unknown``. The heuristic is
the octile distance, admissible because every edge costs at least its length.

References
----------
.. [1] P. E. Hart, N. J. Nilsson, B. Raphael, "A formal basis for the heuristic
   determination of minimum cost paths", IEEE Trans. SSC 4(2), 1968.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim2d.navigation._astar_kernel import astar_grid, dijkstra_grid
from sim2d.navigation.costmap import INSCRIBED, NO_INFORMATION, Costmap
from workbench.errors import WorkbenchError

__all__ = ["PlanOptions", "PlanResult", "plan", "plan_path", "cell_step_costs", "cost_field"]


@dataclass(frozen=True)
class PlanOptions:
    """Settings of :func:`plan`.

    Attributes
    ----------
    cost_weight : float
        Weight of the cell cost in the edge weight (0 = pure shortest path).
    lethal_cost : int
        Cells with cost >= this are blocked (253 = inscribed).
    allow_unknown : bool
        Plan through unknown cells (cost 255) as if they cost ``unknown_cost``.
    unknown_cost : int
    goal_tolerance_m : float
        If the goal cell is blocked, use the nearest free cell within this.
    heuristic_weight : float
        1 = optimal A*; > 1 faster, possibly longer paths.
    """

    cost_weight: float = 3.0
    lethal_cost: int = INSCRIBED
    allow_unknown: bool = False
    unknown_cost: int = 50
    goal_tolerance_m: float = 0.0
    heuristic_weight: float = 1.0


@dataclass
class PlanResult:
    """Outcome of :func:`plan`.

    Attributes
    ----------
    path : (N, 2) ndarray or None
        World ``(x, y)`` waypoints from start to goal (cell centres; the ends
        replaced by the exact start and goal), metres; None if there is no path.
    reason : str
        "ok", or why there is no path ("start outside the map", "goal outside the
        map", "goal in an obstacle", "start in an obstacle", "no path": goal not
        connected to the start).
    cost : float
        Path cost (weighted metres); inf without a path.
    length_m : float
    expanded : int
        Cells A* expanded.
    """

    path: np.ndarray | None
    reason: str
    cost: float = float("inf")
    length_m: float = float("inf")
    expanded: int = 0

    @property
    def found(self) -> bool:
        return self.path is not None


def cell_step_costs(costmap: Costmap, options: PlanOptions) -> np.ndarray:
    """Per-cell multiplier of the step length (``inf`` blocked), ``(rows, cols)``."""
    c = costmap.costs.astype(float)
    if options.allow_unknown:
        c = np.where(costmap.costs == NO_INFORMATION, float(options.unknown_cost), c)
    mult = 1.0 + options.cost_weight * np.minimum(c, 252.0) / 252.0
    blocked = c >= options.lethal_cost
    return np.where(blocked, np.inf, mult)


def _point(name, xy) -> np.ndarray:
    p = np.asarray(xy, dtype=float).reshape(-1)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise WorkbenchError(f"plan: `{name}` must be a finite (x, y) in metres, got {xy!r}")
    return p


def plan(
    costmap: Costmap, start_xy, goal_xy, *, options: PlanOptions | None = None
) -> PlanResult:
    """Plan a path on ``costmap`` from ``start_xy`` to ``goal_xy`` (world metres).

    The start cell may be in inflated space (the robot is where it is); the goal
    may not. Failures a caller can expect are values (``path=None`` with a reason).

    Examples
    --------
    >>> from sim2d.slam.grid import OccupancyGrid
    >>> g = OccupancyGrid.from_occupancy(np.zeros((20, 20), bool), free=np.ones((20, 20), bool),
    ...                                  resolution_m=0.1)
    >>> r = plan(Costmap.from_grid(g), (0.05, 0.05), (1.95, 0.05))
    >>> r.reason, round(r.length_m, 2)
    ('ok', 1.9)
    """
    if not isinstance(costmap, Costmap):
        raise WorkbenchError(f"plan: `costmap` must be a Costmap, got {type(costmap).__name__}")
    opt = options or PlanOptions()
    s, g = _point("start_xy", start_xy), _point("goal_xy", goal_xy)
    s_rc, g_rc = costmap.world_to_cell(s), costmap.world_to_cell(g)
    if not costmap.contains(s_rc):
        return PlanResult(None, "start outside the map")
    if not costmap.contains(g_rc):
        return PlanResult(None, "goal outside the map")
    mult = cell_step_costs(costmap, opt)
    if costmap.lethal[s_rc[0], s_rc[1]]:
        return PlanResult(None, "start in an obstacle")
    mult[s_rc[0], s_rc[1]] = max(1.0, mult[s_rc[0], s_rc[1]]) if np.isfinite(
        mult[s_rc[0], s_rc[1]]) else 1.0
    if not np.isfinite(mult[g_rc[0], g_rc[1]]):
        if opt.goal_tolerance_m <= 0:
            return PlanResult(None, "goal in an obstacle")
        free = np.argwhere(np.isfinite(mult))
        if len(free) == 0:
            return PlanResult(None, "goal in an obstacle")
        d = np.hypot(*(costmap.cell_to_world(free) - g).T)
        k = int(np.argmin(d))
        if d[k] > opt.goal_tolerance_m:
            return PlanResult(None, "goal in an obstacle")
        g_rc = free[k]
        g = costmap.cell_to_world(g_rc)
    cols = costmap.shape[1]
    idx, cost, expanded = astar_grid(mult, int(s_rc[0] * cols + s_rc[1]),
                                     int(g_rc[0] * cols + g_rc[1]), costmap.resolution_m,
                                     float(opt.heuristic_weight))
    if len(idx) == 0:
        return PlanResult(None, "no path", expanded=int(expanded))
    rc = np.stack([idx // cols, idx % cols], axis=1)
    path = costmap.cell_to_world(rc)
    path[0], path[-1] = s, g
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if len(path) > 1 else 0.0
    return PlanResult(path, "ok", float(cost), length, int(expanded))


def plan_path(costmap: Costmap, start_xy, goal_xy, *, options: PlanOptions | None = None):
    """:func:`plan`'s path only: ``(N, 2)`` ndarray, or None when there is none."""
    return plan(costmap, start_xy, goal_xy, options=options).path


def cost_field(costmap: Costmap, start_xy, *, options: PlanOptions | None = None,
               max_cost: float = np.inf) -> np.ndarray:
    """Cost of the cheapest path from ``start_xy`` to every cell (Dijkstra, 1959).

    The same edge weights as :func:`plan` (weighted metres), so ``field[goal]`` is the
    cost :func:`plan` reports for that goal; one call prices every frontier at once.

    Parameters
    ----------
    costmap : Costmap
    start_xy : (float, float)
        World metres. As in :func:`plan`, the start cell may be in inflated space.
    options : PlanOptions, optional
        ``cost_weight``, ``lethal_cost``, ``allow_unknown``, ``unknown_cost``.
    max_cost : float
        Cells costing more are left ``inf`` (stops the search early).

    Returns
    -------
    (rows, cols) float ndarray
        Weighted metres; ``inf`` where unreachable (all ``inf`` if the start is outside
        the map or in an obstacle).

    Examples
    --------
    >>> from sim2d.slam.grid import OccupancyGrid
    >>> g = OccupancyGrid.from_occupancy(np.zeros((20, 20), bool), free=np.ones((20, 20), bool),
    ...                                  resolution_m=0.1)
    >>> cm = Costmap.from_grid(g)
    >>> f = cost_field(cm, (0.05, 0.05))
    >>> bool(np.isclose(f[0, 19], plan(cm, (0.05, 0.05), (1.95, 0.05)).cost))
    True
    """
    if not isinstance(costmap, Costmap):
        raise WorkbenchError(f"cost_field: `costmap` must be a Costmap, got "
                             f"{type(costmap).__name__}")
    opt = options or PlanOptions()
    s = _point("start_xy", start_xy)
    s_rc = costmap.world_to_cell(s)
    if not costmap.contains(s_rc) or costmap.lethal[s_rc[0], s_rc[1]]:
        return np.full(costmap.shape, np.inf)
    mult = cell_step_costs(costmap, opt)
    m0 = mult[s_rc[0], s_rc[1]]
    mult[s_rc[0], s_rc[1]] = max(1.0, m0) if np.isfinite(m0) else 1.0
    cols = costmap.shape[1]
    return dijkstra_grid(mult, int(s_rc[0] * cols + s_rc[1]), costmap.resolution_m,
                         float(max_cost))
