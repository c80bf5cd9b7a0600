"""Vanishing-point angular error, horizon error and the cumulative AUC."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from workbench.errors import WorkbenchError
from workbench.metrics.vp import (
    cumulative_auc,
    directions_from_points,
    horizon_error,
    horizon_line,
    vp_angular_errors,
)


def test_angular_error_of_a_rotation_about_the_vertical():
    R = Rotation.from_euler("y", 10, degrees=True).as_matrix()
    gt = np.eye(3)[[1, 0, 2]]  # vertical first
    e = vp_angular_errors((R @ gt.T).T, gt)
    assert np.allclose(e.errors_deg, [0, 10, 10])


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_angular_error_ignores_sign_and_order(seed):
    rng = np.random.default_rng(seed)
    gt = Rotation.random(random_state=seed).as_matrix()
    pred = gt[rng.permutation(3)] * rng.choice([-1, 1], (3, 1)) * rng.uniform(0.5, 3, (3, 1))
    assert np.allclose(vp_angular_errors(pred, gt).errors_deg, 0, atol=1e-5)


def test_missing_prediction_gives_nan_for_that_direction():
    e = vp_angular_errors(np.array([[0, 1.0, 0]]), np.eye(3))
    assert np.isnan(e.errors_deg[0]) and e.errors_deg[1] == 0 and e.matched_pred[1] == 0


def test_zero_direction_is_rejected():
    with pytest.raises(WorkbenchError, match="zero direction"):
        vp_angular_errors(np.zeros((1, 3)), np.eye(3))


def test_points_and_directions_round_trip():
    d = directions_from_points(np.array([[420.0, 140.0]]), 500.0, (320.0, 240.0))[0]
    v = np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]]) @ d
    assert np.allclose(v[:2] / v[2], [420, 140])


def test_horizon_of_a_level_camera_passes_through_the_principal_point():
    a, b, c = horizon_line(np.array([0, 1.0, 0]), 500.0, (320.0, 240.0))
    assert -(a * 100 + c) / b == pytest.approx(240.0)


def test_horizon_of_a_rolled_camera_is_tilted():
    roll = np.radians(5)
    vert = np.array([np.sin(roll), np.cos(roll), 0.0])
    a, b, c = horizon_line(vert, 500.0, (320.0, 240.0))
    assert -a / b == pytest.approx(-np.tan(roll))


def test_horizon_error_is_the_larger_end_gap_over_the_height():
    gt = np.array([0.0, 1.0, -100.0])       # y = 100
    pred = np.array([-0.1, 1.0, -90.0])      # y = 90 + 0.1 x: 90 at x=0, 110 at x=200
    assert horizon_error(pred, gt, 200, 400) == pytest.approx(10 / 400)


def test_vertical_line_is_not_a_horizon():
    with pytest.raises(WorkbenchError, match="vertical"):
        horizon_error(np.array([1.0, 0, -5]), np.array([0, 1.0, -5]), 10, 10)


def test_cumulative_auc_hand_worked():
    # errors 0.05 and 0.2 (and a failure): (0.2 + 0.05) / (3 * 0.25)
    assert cumulative_auc(np.array([0.05, 0.2, np.nan])) == pytest.approx(0.25 / 0.75)
    assert cumulative_auc(np.zeros(4)) == 1.0 and cumulative_auc(np.ones(2)) == 0.0


def test_cumulative_auc_matches_numerical_integration():
    e = np.random.default_rng(0).uniform(0, 0.4, 50)
    grid = np.linspace(0, 0.25, 200001)
    cdf = (e[None, :] <= grid[:, None]).mean(axis=1)
    assert cumulative_auc(e) == pytest.approx(np.trapezoid(cdf, grid) / 0.25, abs=1e-4)


def test_cumulative_auc_rejects_empty_input():
    with pytest.raises(WorkbenchError, match="at least one"):
        cumulative_auc(np.array([]))
