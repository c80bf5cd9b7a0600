"""Frontier clusters against the per-label construction (one argwhere per cluster)."""

import numpy as np
from scipy import ndimage

from sim2d.navigation.frontiers import frontier_clusters
from sim2d.slam.grid import OccupancyGrid


def test_clusters_match_per_label_reference():
    rng = np.random.default_rng(5)
    g = OccupancyGrid(resolution_m=0.1, origin_xy=(0.0, 0.0), shape=(60, 70), growable=False)
    g.log_odds[:] = rng.choice([0.0, -2.0, 2.0], size=g.log_odds.shape, p=[0.65, 0.3, 0.05])
    eight = np.ones((3, 3), dtype=bool)
    frontier = g.free() & ndimage.binary_dilation(g.unknown(), structure=eight)
    labels, n = ndimage.label(frontier, structure=eight)
    ref = [np.argwhere(labels == k) for k in range(1, n + 1)]
    ref = sorted((c for c in ref if len(c) >= 2), key=lambda c: -len(c))
    got = frontier_clusters(g, min_size_cells=2)
    assert len(got) == len(ref) > 3
    for f, cells in zip(got, ref, strict=True):
        np.testing.assert_array_equal(f.cells, cells)
        assert f.size == len(cells)
