"""The compiled likelihood-field pass against the plain numpy construction."""

import numpy as np
from scipy import ndimage

from sim2d.scan import LaserScan
from sim2d.slam.grid import OccupancyGrid
from sim2d.slam.scan_matching import LikelihoodField


def _reference(grid, sigma_m=0.05, max_distance_m=0.5):
    occ = grid.occupied(0.65)
    d, (ir, ic) = ndimage.distance_transform_edt(~occ, return_indices=True)
    d = np.minimum(d * grid.resolution_m, max_distance_m)
    n = grid._hit_n[ir, ic][..., None]
    o, res = grid.origin_xy, grid.resolution_m
    centres = np.stack([o[0] + (ic + 0.5) * res, o[1] + (ir + 0.5) * res], axis=-1)
    nearest = np.where(n > 0, grid._hit_sum[ir, ic] / np.maximum(n, 1.0), centres)
    lik = np.exp(-0.5 * (d / sigma_m) ** 2).astype(np.float32)
    known = ndimage.binary_dilation(grid.log_odds != 0, iterations=2)
    return d, lik, nearest, known


def test_field_matches_numpy_reference():
    rng = np.random.default_rng(3)
    g = OccupancyGrid(resolution_m=0.05, origin_xy=(-3.0, -3.0), shape=(120, 120))
    for _ in range(4):
        ranges = rng.uniform(0.5, 2.5, 360)
        g.update(np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0]),
                 LaserScan(-np.pi, 2 * np.pi / 360, 0.12, 3.5, ranges))
    f = LikelihoodField.from_grid(g)
    d, lik, nearest, known = _reference(g)
    np.testing.assert_array_equal(f.distance_m, d)
    np.testing.assert_array_equal(f.likelihood, lik)
    np.testing.assert_array_equal(f.nearest_xy, nearest)
    np.testing.assert_array_equal(f.known, known)
