"""Trajectory, map and loop-closure metrics against hand-worked cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim2d.robot import compose
from sim2d.sim_metrics import ate, loop_closure_metrics, map_metrics, rpe
from sim2d.world import World
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan


def square_path(n=40):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([2 * np.cos(t), np.sin(t), t + np.pi / 2], axis=1)


@settings(max_examples=30, deadline=None)
@given(x=st.floats(-10, 10), y=st.floats(-10, 10), th=st.floats(-np.pi, np.pi))
def test_ate_is_zero_for_a_rigidly_moved_copy(x, y, th):
    gt = square_path()
    est = compose(np.array([x, y, th]), gt)
    e = ate(est, gt)
    assert e.rmse_m < 1e-9 and e.rot_rmse_rad < 1e-9


def test_ate_of_a_constant_lateral_offset_without_alignment():
    gt = square_path()
    est = gt.copy()
    est[:, 0] += 0.3
    assert ate(est, gt, align=False).rmse_m == pytest.approx(0.3)
    assert ate(est, gt).rmse_m < 1e-9


def test_rpe_sees_scale_error_but_not_offset():
    gt = np.stack([np.arange(10.0), np.zeros(10), np.zeros(10)], axis=1)
    scaled = gt * [1.1, 1, 1]
    shifted = gt + [5.0, 2.0, 0.0]
    assert rpe(scaled, gt, delta=1).rmse_m == pytest.approx(0.1)
    assert rpe(shifted, gt, delta=1).rmse_m == pytest.approx(0.0, abs=1e-12)


def test_trajectory_shapes_are_validated():
    with pytest.raises(WorkbenchError, match=r"\(N, 3\)"):
        ate(np.zeros((5, 2)), np.zeros((5, 2)))
    with pytest.raises(WorkbenchError, match="must match"):
        ate(np.zeros((5, 3)), np.zeros((4, 3)))


def _truth():
    return World(FloorPlan.box_room(3.0, 2.0)).ground_truth_grid(resolution_m=0.05)


def test_perfect_map_scores_one():
    truth = _truth()
    free = truth.free_from((1.5, 1.0))
    p = np.full(truth.occupied.shape, 0.5)
    p[free] = 0.05
    p[truth.occupied] = 0.95
    m = map_metrics(p, truth.origin, 0.05, truth, start_xy=(1.5, 1.0))
    assert m.iou == pytest.approx(1.0)
    assert m.mean_occupied_distance_m == pytest.approx(0.0)
    assert m.coverage == pytest.approx(1.0)


def test_half_mapped_room_has_iou_about_one_half():
    truth = _truth()
    free = truth.free_from((1.5, 1.0))
    centers = truth.cell_centers()
    p = np.full(truth.occupied.shape, 0.5)
    p[free & (centers[..., 0] < 1.5)] = 0.05
    m = map_metrics(p, truth.origin, 0.05, truth, start_xy=(1.5, 1.0))
    assert m.iou == pytest.approx(0.5, abs=0.03)


def test_map_in_a_rotated_frame_is_compared_in_the_world():
    truth = _truth()
    # the same map expressed in a frame at (1, 0.5, 90 deg): cell centres move
    frame = np.array([1.0, 0.5, np.pi / 2])
    rows, cols = np.nonzero(truth.occupied)
    xy = np.stack([truth.origin[0] + (cols + 0.5) * 0.05,
                   truth.origin[1] + (rows + 0.5) * 0.05], axis=1)
    c, s = np.cos(-frame[2]), np.sin(-frame[2])
    local = (xy - frame[:2]) @ np.array([[c, s], [-s, c]])
    origin = local.min(0) - 0.025 - 0.05
    shape = (int(np.ptp(local[:, 1]) / 0.05) + 4, int(np.ptp(local[:, 0]) / 0.05) + 4)
    q = np.full(shape, 0.5)
    rc = np.floor((local - origin) / 0.05).astype(int)
    q[rc[:, 1], rc[:, 0]] = 0.95
    m = map_metrics(q, tuple(origin), 0.05, truth, start_xy=(1.5, 1.0), frame=frame)
    assert m.mean_occupied_distance_m < 0.03
    assert m.occupied_f1 > 0.95


def test_loop_closure_precision_counts_wrong_accepted_closures():
    kf = np.array([[0.0, 0, 0], [5, 0, 0], [0.2, 0, 0], [5.1, 0, 0]])
    closures = [
        dict(i=0, j=2, relative=[0.2, 0, 0], accepted=True, source="landmark"),
        dict(i=1, j=3, relative=[0.1, 0, 0], accepted=True, source="scan"),
        dict(i=0, j=3, relative=[0.0, 0, 0], accepted=True, source="scan"),   # wrong
        dict(i=1, j=2, relative=[0.0, 0, 0], accepted=False, source="landmark"),
    ]
    m = loop_closure_metrics(closures, kf)
    assert (m.accepted, m.rejected, m.accepted_correct) == (3, 1, 2)
    assert m.precision == pytest.approx(2 / 3)
    assert m.by_source["landmark"]["precision"] == 1.0
    assert m.by_source["scan"]["precision"] == 0.5
