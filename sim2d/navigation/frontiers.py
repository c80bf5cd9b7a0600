"""Frontier-based exploration targets (Yamauchi 1997).

A frontier cell is a free cell with an unknown 8-neighbour; 8-connected frontier
cells form a frontier. Each frontier is summarised by the frontier cell nearest
to its centroid, so the target is always on the known/unknown boundary (a bent
frontier's centroid itself may lie in unknown space or inside a wall).

References
----------
.. [1] B. Yamauchi, "A frontier-based approach for autonomous exploration", CIRA 1997.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sim2d.slam.grid import OccupancyGrid
from workbench.errors import WorkbenchError

__all__ = ["Frontier", "frontier_clusters", "frontiers"]


@dataclass
class Frontier:
    """One frontier.

    Attributes
    ----------
    cells : (K, 2) int ndarray
        ``(row, col)`` of its cells.
    target_xy : (2,) ndarray
        World position of the cell nearest to the centroid, metres.
    centroid_xy : (2,) ndarray
        Mean of the cell centres, metres.
    size : int
    """

    cells: np.ndarray
    target_xy: np.ndarray
    centroid_xy: np.ndarray
    size: int


def frontier_clusters(grid: OccupancyGrid, *, min_size_cells: int = 5) -> list[Frontier]:
    """All frontiers with at least ``min_size_cells`` cells, largest first."""
    if not isinstance(grid, OccupancyGrid):
        raise WorkbenchError(f"frontiers: `grid` must be an OccupancyGrid, got "
                             f"{type(grid).__name__}")
    if min_size_cells < 1:
        raise WorkbenchError(f"frontiers: `min_size_cells` must be >= 1, got {min_size_cells}")
    free, unknown = grid.free(), grid.unknown()
    eight = np.ones((3, 3), dtype=bool)
    near_unknown = ndimage.binary_dilation(unknown, structure=eight)
    frontier = free & near_unknown
    labels, n = ndimage.label(frontier, structure=eight)
    # Group all frontier cells by label in one stable sort (row-major within a
    # label, as np.argwhere(labels == k) gives) instead of one full scan per label.
    rc = np.argwhere(labels)
    lab = labels[rc[:, 0], rc[:, 1]]
    order = np.argsort(lab, kind="stable")
    rc, lab = rc[order], lab[order]
    bounds = np.searchsorted(lab, np.arange(1, n + 2))
    out = []
    for k in range(n):
        cells = rc[bounds[k] : bounds[k + 1]]
        if len(cells) < min_size_cells:
            continue
        xy = grid.cell_to_world(cells)
        c = xy.mean(axis=0)
        target = xy[int(np.argmin(np.hypot(*(xy - c).T)))]
        out.append(Frontier(cells, target, c, len(cells)))
    out.sort(key=lambda f: -f.size)
    return out


def frontiers(grid: OccupancyGrid, *, min_size_cells: int = 5) -> list[tuple[float, float]]:
    """Frontier targets ``(x, y)`` in metres, largest frontier first.

    Examples
    --------
    >>> g = OccupancyGrid(resolution_m=0.1, origin_xy=(0, 0), shape=(11, 10), growable=False)
    >>> g.log_odds[:, :5] = -2.0  # left half known free, right half unknown
    >>> frontiers(g)
    [(0.45, 0.55)]
    """
    return [(float(f.target_xy[0]), float(f.target_xy[1]))
            for f in frontier_clusters(grid, min_size_cells=min_size_cells)]
