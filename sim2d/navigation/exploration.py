"""Frontier selection for exploration: information gain per metre of planned travel.

Yamauchi's explorer drives to the *nearest* frontier by path length [1]_. Weighing
what a frontier promises against what reaching it costs is the refinement of
González-Baños & Latombe [2]_ (utility = gain * exp(-lambda * cost)) and of most
frontier explorers since; here, as in the greedy "information gain over cost"
rule [3]_, the utility is

    utility = gain / (cost + cost_offset_m)

with ``gain`` the area of not-yet-mapped cells (never observed, or not often enough
to be called free) a LIDAR at the frontier would see (rays cast on the map from the
frontier's target cell, stopped by cells with any evidence of an obstacle, up to
``gain_range_m``: the expected information gain of González-Baños & Latombe,
counted on the grid) and ``cost`` the planner's cost of
reaching it -- the same weighted metres A* minimises
(:func:`sim2d.navigation.astar.cost_field`; one Dijkstra search from the robot
prices every frontier at once). A frontier behind a wall is therefore as far as the
way round it; a frontier no path reaches (in the inscribed zone of a wall, behind an
unmapped gap) is left out instead of being tried and given up; and a "frontier"
that only borders cells of mixed evidence along a wall or a piece of furniture
(nothing new to see: the cells behind are the obstacle's inside) has no gain and is
left out too, which is what lets exploration *finish*.

References
----------
.. [1] B. Yamauchi, "A frontier-based approach for autonomous exploration", CIRA 1997.
.. [2] H. H. González-Baños, J.-C. Latombe, "Navigation strategies for exploring indoor
   environments", IJRR 21(10-11), 2002.
.. [3] M. Juliá, A. Gil, O. Reinoso, "A comparison of path planning strategies for
   autonomous exploration and mapping of unknown environments", Autonomous Robots
   33(4), 2012.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from sim2d.navigation._gain_kernel import count_visible_unknown
from sim2d.navigation.astar import PlanOptions, cost_field
from sim2d.navigation.costmap import Costmap
from sim2d.navigation.frontiers import Frontier, frontier_clusters
from sim2d.slam.grid import OccupancyGrid
from workbench.errors import WorkbenchError

__all__ = ["FrontierOptions", "ScoredFrontier", "score_frontiers"]


@dataclass(frozen=True)
class FrontierOptions:
    """Settings of :func:`score_frontiers` (lengths in metres).

    Attributes
    ----------
    min_size_cells : int
        Smallest frontier considered, cells (8 = 0.4 m at 0.05 m: narrower gaps are
        mostly noise at the end of the beams or slivers behind furniture).
    approach_m : float
        A frontier cell counts as reached when the robot can get within this of it
        (the planner's goal tolerance; frontier cells hugging a wall are in the
        inscribed zone themselves).
    cost_offset_m : float
        Added to the travel cost in the utility, so that a frontier under the robot
        does not win by division by (almost) zero.
    blacklist_radius_m : float
        Frontiers whose target lies this close to a blacklisted point are skipped.
    gain_range_m : float
        How far the gain's rays look, metres (2.5: well inside the LDS-01's 3.5 m,
        where its beams are still dense enough to clear cells).
    gain_rays : int
        Rays cast per frontier.
    min_gain_m2 : float
        Frontiers that would show less not-yet-mapped area than this are left out,
        square metres (0.1 = 40 cells of 0.05 m).
    plan : PlanOptions
        Edge weights of the cost field (as the explorer's A*).
    """

    min_size_cells: int = 8
    approach_m: float = 0.4
    cost_offset_m: float = 1.0
    blacklist_radius_m: float = 1.0
    gain_range_m: float = 2.5
    gain_rays: int = 120
    min_gain_m2: float = 0.1
    plan: PlanOptions = PlanOptions()

    def __post_init__(self) -> None:
        if self.min_size_cells < 1:
            raise WorkbenchError(f"FrontierOptions: `min_size_cells` must be >= 1, got "
                                 f"{self.min_size_cells}")
        if not (self.approach_m >= 0 and self.cost_offset_m > 0 and self.blacklist_radius_m >= 0
                and self.gain_range_m > 0 and self.gain_rays >= 4 and self.min_gain_m2 >= 0):
            raise WorkbenchError("FrontierOptions: need approach_m >= 0, cost_offset_m > 0, "
                                 "blacklist_radius_m >= 0, gain_range_m > 0, gain_rays >= 4 and "
                                 f"min_gain_m2 >= 0, got {self}")


@dataclass
class ScoredFrontier:
    """A reachable frontier with its price.

    Attributes
    ----------
    frontier : Frontier
    target_xy : (2,) float ndarray
        The reachable frontier cell nearest the frontier's centroid, metres.
    cost_m : float
        Planner cost of getting within ``approach_m`` of the target, weighted metres.
    gain_m2 : float
        Not-yet-mapped area visible from the target, square metres.
    length_m : float
        Frontier length (cells times the cell size), metres.
    utility : float
        ``gain_m2 / (cost_m + cost_offset_m)``, square metres per metre.
    """

    frontier: Frontier
    target_xy: np.ndarray
    cost_m: float
    gain_m2: float
    length_m: float
    utility: float


def score_frontiers(grid: OccupancyGrid, costmap: Costmap, start_xy: Sequence[float], *,
                    frontier_grid: OccupancyGrid | None = None,
                    blacklist: Sequence[Sequence[float]] = (),
                    options: FrontierOptions | None = None) -> list[ScoredFrontier]:
    """Reachable frontiers of ``grid``, best utility first.

    Parameters
    ----------
    grid : OccupancyGrid
        The map the costmap was built from.
    costmap : Costmap
        Costs on ``grid``'s cells (static map; unknown cells blocked unless
        ``options.plan.allow_unknown``).
    start_xy : (float, float)
        Robot position, metres (map frame).
    frontier_grid : OccupancyGrid, optional
        Where to look for frontiers (e.g. ``grid`` with weak evidence reset to
        unknown); default ``grid``. Must have ``grid``'s shape and origin.
    blacklist : sequence of (x, y)
        Points near which frontiers are not offered (given up, or visited).
    options : FrontierOptions, optional

    Returns
    -------
    list of ScoredFrontier
        Unreachable and blacklisted frontiers are left out.

    Examples
    --------
    A free strip known up to x = 1.1 m, unknown beyond: one frontier 1 m long, whose
    target is reached (within 0.4 m) after 0.6 m of travel.

    >>> g = OccupancyGrid(resolution_m=0.1, origin_xy=(0, 0), shape=(10, 30), growable=False)
    >>> g.log_odds[:, :11] = -2.0
    >>> cm = Costmap.from_grid(g, inflation_radius_m=0.2)
    >>> best = score_frontiers(g, cm, (0.05, 0.45))[0]
    >>> best.target_xy.round(2).tolist(), round(best.length_m, 1), round(best.cost_m, 1)
    ([1.05, 0.55], 1.0, 0.6)
    """
    if not isinstance(grid, OccupancyGrid) or not isinstance(costmap, Costmap):
        raise WorkbenchError("score_frontiers: need an OccupancyGrid and a Costmap, got "
                             f"{type(grid).__name__}, {type(costmap).__name__}")
    fgrid = grid if frontier_grid is None else frontier_grid
    if fgrid.shape != grid.shape or costmap.shape != grid.shape:
        raise WorkbenchError(f"score_frontiers: grid {grid.shape}, frontier grid {fgrid.shape} "
                             f"and costmap {costmap.shape} must have the same shape")
    o = options or FrontierOptions()
    clusters = frontier_clusters(fgrid, min_size_cells=o.min_size_cells)
    if not clusters:
        return []
    field = cost_field(costmap, start_xy, options=o.plan)
    # cost of getting within approach_m of each cell: the cheapest reachable cell in a
    # disc around it (a grey erosion; inf stays inf in float32)
    rad = int(round(o.approach_m / grid.resolution_m))
    if rad > 0:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rad + 1, 2 * rad + 1))
        near = cv2.erode(field.astype(np.float32), disc, borderValue=np.inf).astype(float)
    else:
        near = field
    bl = np.asarray(blacklist, dtype=float).reshape(-1, 2)
    # what the gain's rays see: 2 any obstacle evidence (a return ever recorded there: a
    # wall seen at grazing angles is crossed by beams too, and would otherwise leak rays
    # into the never-observed space behind it), 1 confidently free, 0 the rest -- never
    # observed, or seen too few times to be called free yet (the gain to be had)
    blocking = (grid.log_odds > 0.0) | (grid.hit_counts() > 0)
    state = np.where(blocking, 2, np.where(grid.free(), 1, 0)).astype(np.uint8)
    stamp = np.zeros(grid.shape, dtype=np.int64)
    cell_area = grid.resolution_m ** 2
    out = []
    for n, f in enumerate(clusters):
        cost = near[f.cells[:, 0], f.cells[:, 1]]
        ok = np.isfinite(cost)
        if not ok.any():
            continue
        cells, cost = f.cells[ok], cost[ok]
        xy = grid.cell_to_world(cells)
        k = int(np.argmin(np.hypot(*(xy - f.centroid_xy).T)))
        target = xy[k]
        if len(bl) and np.min(np.hypot(*(bl - target).T)) <= o.blacklist_radius_m:
            continue
        seen = count_visible_unknown(state, cells[k, 0] + 0.5, cells[k, 1] + 0.5, o.gain_rays,
                                     o.gain_range_m / grid.resolution_m, stamp, n + 1)
        gain = seen * cell_area
        if gain < o.min_gain_m2:
            continue
        c = float(cost[k])
        out.append(ScoredFrontier(f, target, c, gain, f.size * grid.resolution_m,
                                  gain / (c + o.cost_offset_m)))
    out.sort(key=lambda s: -s.utility)
    return out
