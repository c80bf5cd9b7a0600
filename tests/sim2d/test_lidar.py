"""LDS-01 ray casting: analytic cases, pymunk reference, chunking, noise."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim2d.lidar import Lidar, LidarOptions, cast_rays
from sim2d.world import World
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan
from workbench.scene.worlds import turtlebot3_world

EXACT = LidarOptions(noise_sigma_m=0.0)


def test_box_room_ranges_match_the_geometry():
    # 4 x 3 room, walls 0.1 thick: inner faces at x = 0.05, 3.95 and y = 0.05, 2.95
    lidar = Lidar(World(FloorPlan.box_room(4.0, 3.0)).edges, options=EXACT)
    r = lidar.true_ranges((1.0, 1.0, 0.0))
    assert r[0] == pytest.approx(2.95)          # east
    assert r[90] == pytest.approx(1.95)         # north
    assert r[180] == pytest.approx(0.95)        # west
    assert r[270] == pytest.approx(0.95)        # south
    assert r[45] == pytest.approx(1.95 * np.sqrt(2))


def test_heading_rotates_the_scan():
    lidar = Lidar(World(FloorPlan.box_room(4.0, 3.0)).edges, options=EXACT)
    a = lidar.true_ranges((1.0, 1.0, 0.0))
    b = lidar.true_ranges((1.0, 1.0, np.pi / 2))
    np.testing.assert_allclose(np.roll(a, -90), b, atol=1e-9)


def test_ranges_equal_pymunk_segment_queries_within_1mm():
    world = World(turtlebot3_world())
    lidar = Lidar(world.edges, options=EXACT)
    pose = (-0.55, -1.6, 0.3)
    ours = lidar.true_ranges(pose)
    ref = np.full(360, np.inf)
    flt = pymunk.ShapeFilter()
    for k, a in enumerate(lidar.beam_angles + pose[2]):
        end = (pose[0] + 3.5 * np.cos(a), pose[1] + 3.5 * np.sin(a))
        hit = world.space.segment_query_first(pose[:2], end, 0.0, flt)
        if hit is not None:
            ref[k] = hit.alpha * 3.5
    assert np.array_equal(np.isfinite(ours), np.isfinite(ref))
    m = np.isfinite(ref)
    assert np.max(np.abs(ours[m] - ref[m])) < 1e-3


@settings(max_examples=25, deadline=None)
@given(chunk=st.integers(1, 400), x=st.floats(0.3, 3.7), y=st.floats(0.3, 2.7),
       th=st.floats(-np.pi, np.pi))
def test_chunking_changes_nothing(chunk, x, y, th):
    edges = World(FloorPlan.box_room(4.0, 3.0)).edges
    angles = np.linspace(-np.pi, np.pi, 361)
    a = cast_rays(np.array([x, y]), angles + th, edges, max_range=3.5, chunk=chunk)
    b = cast_rays(np.array([x, y]), angles + th, edges, max_range=3.5, chunk=361)
    np.testing.assert_array_equal(a, b)


def test_out_of_range_is_inf_and_too_close_is_nan():
    # inner faces at y = 0.05 and 0.25: 0.10 m to either side, 4.95 m along
    lidar = Lidar(World(FloorPlan.box_room(10.0, 0.3)).edges, options=EXACT)
    s = lidar.scan((5.0, 0.15, 0.0))
    assert np.isinf(s.ranges[0]) and np.isinf(s.ranges[180])   # 4.95 m > 3.5 m
    assert np.isnan(s.ranges[90]) and np.isnan(s.ranges[270])  # 0.10 m < 0.12 m
    assert s.ranges.shape == (360,)


def test_noise_has_the_configured_sigma():
    lidar = Lidar(World(FloorPlan.box_room(4.0, 3.0)).edges, rng=3)
    truth = lidar.true_ranges((2.0, 1.5, 0.0))
    err = np.concatenate([lidar.scan((2.0, 1.5, 0.0)).ranges - truth for _ in range(20)])
    assert np.std(err) == pytest.approx(0.01, rel=0.1)
    assert abs(np.mean(err)) < 0.002


def test_same_seed_same_scan():
    edges = World(FloorPlan.box_room(4.0, 3.0)).edges
    a = Lidar(edges, rng=7).scan((2.0, 1.5, 0.1)).ranges
    b = Lidar(edges, rng=7).scan((2.0, 1.5, 0.1)).ranges
    np.testing.assert_array_equal(a, b)


def test_bad_edges_and_options_raise():
    with pytest.raises(WorkbenchError, match=r"edges must be \(M, 4\)"):
        Lidar(np.zeros((3, 3)))
    with pytest.raises(WorkbenchError, match="range_min_m < range_max_m"):
        LidarOptions(range_min_m=4.0)


@settings(max_examples=20, deadline=None)
@given(i=st.integers(0, 10_000), th=st.floats(-np.pi, np.pi))
def test_back_face_culling_changes_no_range(i, th):
    from workbench.scene.worlds import house

    world = World(house())
    rng = np.random.default_rng(i)
    while True:
        xy = rng.uniform([0.2, 0.2], [14.8, 9.8])
        if world.is_free(xy, 0.105):
            break
    pose = (xy[0], xy[1], th)
    a = Lidar(world.edges, options=EXACT).true_ranges(pose)
    b = Lidar(world.edges, options=EXACT, closed_polygons=True).true_ranges(pose)
    np.testing.assert_array_equal(a, b)
