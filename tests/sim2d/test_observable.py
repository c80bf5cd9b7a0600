"""The map's ground truth: free cells a LIDAR on the robot can observe."""

from __future__ import annotations

import numpy as np
import pytest

from sim2d.sim_metrics import (
    ObservableOptions,
    map_metrics,
    observable_free,
    observable_free_cached,
    trajectory_alignment,
)
from sim2d.world import World
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan, Wall


def _room_with_closet():
    """A 4 x 3 m room; a partition at x = 3 m leaves a 0.15 m slit at y = 1.5 m into a
    1 x 3 m closet -- narrower than the Burger (0.21 m), so the closet can only be
    seen through the slit."""
    c = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]
    walls = [Wall(c[i], c[(i + 1) % 4]) for i in range(4)]
    walls += [Wall((3.0, 0.0), (3.0, 1.425)), Wall((3.0, 1.575), (3.0, 3.0))]
    return FloorPlan(walls=walls, name="closet").validate()


@pytest.fixture(scope="module")
def closet():
    w = World(_room_with_closet())
    truth = w.ground_truth_grid(resolution_m=0.05)
    return w, truth, observable_free(truth, w.edges, (1.0, 1.5))


def test_a_closet_behind_a_slit_is_only_partly_observable(closet):
    w, truth, seen = closet
    conn = truth.free_from((1.0, 1.5))
    centers = truth.cell_centers()
    in_closet = conn & (centers[..., 0] > 3.1)
    assert not (seen & ~conn).any()              # never more than the connected space
    assert in_closet.any() and seen[in_closet].any()          # the fan through the slit
    assert seen[in_closet].mean() < 0.7                        # ... but not the corners
    # the closet's corners are hidden from every reachable pose
    for xy in ((3.9, 0.1), (3.9, 2.9), (3.15, 0.2)):
        r, c = truth.world_to_cell(np.array(xy))
        assert conn[r, c] and not seen[r, c]
    # the main room is entirely observable
    assert seen[conn & (centers[..., 0] < 2.9)].all()


def test_a_perfect_map_of_the_observable_space_scores_one(closet):
    w, truth, seen = closet
    p = np.full(truth.occupied.shape, 0.5)
    p[seen] = 0.05
    p[truth.occupied] = 0.95
    m = map_metrics(p, truth.origin, 0.05, truth, start_xy=(1.0, 1.5), observable=seen)
    assert m.rule == "observable"
    assert m.iou == pytest.approx(1.0) and m.coverage == pytest.approx(1.0)
    assert m.iou_connected < 0.97          # the old rule counts the hidden corners
    assert m.n_free_connected > m.n_free_true


def test_observable_mask_of_the_wrong_shape_is_refused(closet):
    w, truth, seen = closet
    with pytest.raises(WorkbenchError, match="observable"):
        map_metrics(np.full(truth.occupied.shape, 0.5), truth.origin, 0.05, truth,
                    start_xy=(1.0, 1.5), observable=seen[:-1])


def test_cached_observable_equals_the_direct_one(closet):
    w, truth, seen = closet
    a = observable_free_cached(truth, w.edges, (1.0, 1.5))
    a[:] = False  # the cache hands out copies
    np.testing.assert_array_equal(observable_free_cached(truth, w.edges, (1.0, 1.5)), seen)


@pytest.mark.parametrize("kwargs", [dict(viewpoint_step_m=0.0), dict(n_beams=4),
                                    dict(range_min_m=4.0)])
def test_bad_observable_options_raise(kwargs):
    with pytest.raises(WorkbenchError, match="ObservableOptions"):
        ObservableOptions(**kwargs)


def test_trajectory_alignment_recovers_a_rigid_motion_and_a_spin():
    rng = np.random.default_rng(0)
    gt = np.cumsum(rng.normal(0, 0.3, (50, 3)), axis=0)
    frame = np.array([0.4, -0.2, 0.05])
    c, s = np.cos(-frame[2]), np.sin(-frame[2])
    est = gt.copy()
    est[:, :2] = (gt[:, :2] - frame[:2]) @ np.array([[c, s], [-s, c]])
    est[:, 2] = gt[:, 2] - frame[2]
    np.testing.assert_allclose(trajectory_alignment(est, gt), frame, atol=1e-9)
    spin = np.stack([np.zeros(20), np.zeros(20), np.linspace(0, 6, 20)], axis=1)
    got = trajectory_alignment(spin - [0.0, 0.0, 0.02], spin)
    np.testing.assert_allclose(got, [0.0, 0.0, 0.02], atol=1e-9)
