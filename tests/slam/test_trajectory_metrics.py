import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from slam_sim_helpers import rectangle

from sim2d.slam.grid import rasterize_segments
from sim2d.slam.se2 import compose
from sim2d.trajectory_metrics import ate, map_iou, mean_occupied_distance, rpe
from workbench.errors import WorkbenchError

GT = np.column_stack([np.linspace(0, 5, 30), np.sin(np.linspace(0, 5, 30)),
                      np.linspace(0, 1, 30)])


@settings(max_examples=40, deadline=None)
@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-np.pi, np.pi))
def test_ate_of_rigidly_moved_trajectory_is_zero_after_alignment(x, y, t):
    moved = compose([x, y, t], GT)
    r = ate(GT, moved)
    assert r.rmse_m < 1e-7 and r.rotation_rmse_rad < 1e-7
    assert rpe(GT, moved, 3).translation_rmse_m < 1e-7


def test_ate_without_alignment_sees_the_offset():
    assert ate(GT, GT + [0.3, 0.4, 0.0], align=False).rmse_m == pytest.approx(0.5)


def test_rpe_measures_a_constant_per_step_heading_error():
    est = GT.copy()
    est[:, 2] += 0.01 * np.arange(30)
    assert rpe(GT, est, 1).rotation_rmse_rad == pytest.approx(0.01)


def test_map_metrics_on_shifted_map():
    gt = rasterize_segments(rectangle(0, 0, 3, 2), free_seed_xy=(1, 1))
    assert map_iou(gt, gt) == 1.0 and mean_occupied_distance(gt, gt) == 0.0
    shifted = rasterize_segments(rectangle(0.1, 0, 3.1, 2), free_seed_xy=(1, 1))
    assert 0.9 < map_iou(shifted, gt) < 1.0
    assert 0.0 < mean_occupied_distance(shifted, gt) <= 0.1 + 1e-9


def test_metric_inputs_are_validated():
    with pytest.raises(WorkbenchError, match="same"):
        ate(GT, GT[:-1])
    with pytest.raises(WorkbenchError, match="delta"):
        rpe(GT, GT, 0)
    with pytest.raises(WorkbenchError, match="kind"):
        gt = rasterize_segments(rectangle(0, 0, 1, 1))
        map_iou(gt, gt, kind="walls")
