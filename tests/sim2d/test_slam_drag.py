"""Scan-to-map tracking is not dragged back by cells that hold two faces of a corner.

A robot driving past door jambs and furniture sees a corner's side face first and its
far face later; a cell holding both has its mean return inside the corner, and the
face seen last was pulled towards it: the tracked distance was 0.5-0.7 % short
(issue #7, house ATE). The grid now keeps a mean return per face direction and the matcher pairs
each return with its own face.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim2d.lidar import Lidar, LidarOptions
from sim2d.slam.grid import OccupancyGrid
from sim2d.slam.normals import N_NORMAL_BINS, normal_bins, surface_normals
from sim2d.slam.scan_matching import LikelihoodField, MatchOptions, match_scan
from sim2d.world import World
from workbench.scene.worlds import world as load_world


def _drive_and_match(start, end, *, noise_m=0.01, keyframe_m=0.2, by_normal=True):
    """Map from keyframes every ``keyframe_m`` at the true poses of a straight drive; match
    the scans in between from the true pose; mean error (forward, lateral, heading)."""
    world = World(load_world("house"))
    lidar = Lidar(world.edges, rng=np.random.default_rng(0), closed_polygons=True,
                  options=LidarOptions(noise_sigma_m=noise_m))
    p0, p1 = np.asarray(start, float), np.asarray(end, float)
    d = p1 - p0
    length, th = float(np.hypot(*d)), float(np.arctan2(d[1], d[0]))
    grid = OccupancyGrid(resolution_m=0.05, origin_xy=(-5.0, -5.0), shape=(200, 200))
    last, errs = None, []
    c, s = np.cos(th), np.sin(th)
    for u in np.arange(0.0, length, 0.044):
        pose = np.array([*(p0 + d / length * u), th])
        scan = lidar.scan(pose)
        if last is None or u - last >= keyframe_m:
            grid.update(pose, scan)
            last = u
            continue
        r = np.asarray(scan.ranges)
        keep = scan.valid() & (r <= scan.range_max - 0.4)
        a = scan.angles[keep]
        pts = np.stack([r[keep] * np.cos(a), r[keep] * np.sin(a)], axis=1)
        field = LikelihoodField.from_grid(grid, center_xy=pose[:2], half_width_m=5.0)
        if not by_normal:
            field.nearest_by_normal = None
        e = match_scan(field, pts, pose, options=MatchOptions()).pose - pose
        errs.append([c * e[0] + s * e[1], -s * e[0] + c * e[1], e[2]])
    return np.mean(errs, axis=0)


@pytest.mark.parametrize("start,end", [((1.0, 5.0), (6.0, 5.0)), ((7.6, 8.0), (7.6, 3.0))])
def test_tracking_has_no_backward_drag_along_the_house_corridor(start, end):
    fwd_plain = _drive_and_match(start, end, by_normal=False)[0]
    fwd, lat, _ = _drive_and_match(start, end)
    # before: 9.5 mm and 4.0 mm behind the truth on every 4.4 cm step (2-20 % short)
    assert fwd_plain < -0.003
    assert abs(fwd) < 0.002 and abs(lat) < 0.003
    assert abs(fwd) < 0.5 * abs(fwd_plain)


def test_surface_normals_point_towards_the_sensor_in_any_frame():
    wall = np.stack([np.full(5, 2.0), np.linspace(-0.2, 0.2, 5)], axis=1)
    n, ok = surface_normals(wall)
    np.testing.assert_allclose(n[ok], [[-1.0, 0.0]] * 3, atol=1e-12)
    # the same wall seen from the other side, and from a shifted sensor
    n2, _ = surface_normals(wall[::-1], origin_xy=(4.0, 0.0))
    np.testing.assert_allclose(n2[ok], [[1.0, 0.0]] * 3, atol=1e-12)
    assert not ok[0] and not ok[-1]


def test_surface_normals_leave_gaps_and_short_scans_without_a_normal():
    pts = np.array([[1.0, 0.0], [1.0, 0.05], [1.0, 0.5], [1.0, 0.55], [1.0, 0.6]])
    _, ok = surface_normals(pts, max_gap_m=0.15)
    assert ok.tolist() == [False, False, False, True, False]
    n, ok = surface_normals(pts[:2])
    assert not ok.any() and not n.any()


def test_normal_bins_split_the_faces_of_any_right_angled_corner():
    a = np.random.default_rng(1).uniform(-np.pi, np.pi, 200)
    n1 = np.stack([np.cos(a), np.sin(a)], axis=1)
    n2 = np.stack([np.cos(a + np.pi / 2), np.sin(a + np.pi / 2)], axis=1)
    b1, b2 = normal_bins(n1), normal_bins(n2)
    assert ((b1 >= 0) & (b1 < N_NORMAL_BINS)).all()
    assert (b1 != b2).all()


def test_grid_keeps_a_mean_return_per_face_in_a_corner_cell():
    g = OccupancyGrid(resolution_m=0.1, origin_xy=(0.0, 0.0), shape=(10, 10))
    # one cell (row 5, col 5) holds returns of a west-facing and a south-facing face
    west = np.array([[0.5, 0.52], [0.5, 0.55], [0.5, 0.58]])
    south = np.array([[0.53, 0.5], [0.56, 0.5], [0.59, 0.5]])
    g.add_hits(np.vstack([west, south]), np.array([[-1.0, 0.0]] * 3 + [[0.0, -1.0]] * 3))
    by_face = g.hit_points_by_normal()[5, 5]
    np.testing.assert_allclose(by_face[2], west.mean(0))   # bin 2: facing west
    np.testing.assert_allclose(by_face[3], south.mean(0))  # bin 3: facing south
    assert np.isnan(by_face[0]).all() and np.isnan(by_face[1]).all()
    # the plain mean lies inside the corner, on neither face
    mean = g.hit_points()[5, 5]
    assert mean[0] > 0.5 + 0.02 and mean[1] > 0.5 + 0.02


def test_grid_copy_rebuild_and_growth_keep_the_face_means():
    g = OccupancyGrid(resolution_m=0.1, origin_xy=(0.0, 0.0), shape=(4, 4), grow_step_m=0.2)
    g.add_hits(np.array([[0.15, 0.15]]), np.array([[1.0, 0.0]]))
    c = g.copy()
    np.testing.assert_allclose(c.hit_points_by_normal()[1, 1, 0], [0.15, 0.15])
    assert np.isnan(g.empty_like().hit_points_by_normal()).all()
    g._grow_to(np.array([[-1, -1]]))           # grows by two cells on the low side
    np.testing.assert_allclose(g.hit_points_by_normal()[3, 3, 0], [0.15, 0.15])
