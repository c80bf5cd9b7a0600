"""The square and the navigator goal, on the simulated base and on the emulated robot."""

from __future__ import annotations

import numpy as np
import pytest

from sim2d.hardware.drills import SquareOptions, drive_square, navigate_to, plot_trajectory
from workbench.errors import WorkbenchError

QUICK = SquareOptions(side_m=0.1, speed_mps=0.2, turn_radps=2.5, period_s=0.02)


def _check_square(result, side, tol_m=0.01, tol_rad=0.02):
    assert result.completed, result.reason
    c = result.corners
    assert c.shape == (8, 3)
    # leg ends at (side, 0), (side, side), (0, side), (0, 0) on a counter-clockwise square
    expected = np.array([[side, 0], [side, side], [0, side], [0, 0]])
    assert np.abs(c[0::2, :2] - expected).max() < tol_m
    assert np.abs(np.hypot(*result.final_pose[:2])) < tol_m
    assert abs(np.angle(np.exp(1j * result.final_pose[2]))) < tol_rad


def test_square_on_the_emulated_stock_robot(hw):
    emu, base = hw.make("opencr")  # both backends' odometry is tested in test_driver.py
    try:
        # real time on a shared CI host: a late control tick overshoots a leg by a
        # centimetre or two (the simulated-time test below holds 1 cm)
        _check_square(drive_square(base, options=QUICK), 0.1, tol_m=0.03, tol_rad=0.05)
    finally:
        base.close()
        emu.stop()


def _sim_base():
    sim = pytest.importorskip("sim2d.robot")
    from sim2d.world import World
    from workbench.scene.plan import FloorPlan

    return sim.SimBase(World(FloorPlan.box_room(3.0, 3.0)), (1.5, 1.5, 0.0),
                       noise=sim.OdometryNoise(0.0, 0.0))


def test_square_on_the_simulated_base_with_the_same_code():
    _check_square(drive_square(_sim_base(), options=QUICK), 0.1)  # stepped with advance()


def test_navigator_goal_on_the_emulated_robot(hw):
    pytest.importorskip("sim2d.navigation")
    emu, base = hw.make("motors")
    try:
        result = navigate_to(base, (0.4, 0.0), period_s=0.1, timeout_s=15.0)
        assert result.completed, result.reason
        assert np.hypot(*(result.final_pose[:2] - [0.4, 0.0])) < 0.2  # goal tolerance 0.15
    finally:
        base.close()
        emu.stop()


def test_plot_trajectory_draws_the_path():
    import matplotlib

    matplotlib.use("Agg")
    result = drive_square(_sim_base(), options=QUICK)
    ax = plot_trajectory(result)
    assert len(ax.lines[0].get_xdata()) == len(result.trajectory)


def test_bad_drill_inputs():
    with pytest.raises(WorkbenchError, match="side_m"):
        SquareOptions(side_m=0)
    with pytest.raises(WorkbenchError, match="goal_xy"):
        navigate_to(object(), (np.nan, 0.0))


def test_estop_click_ends_a_background_drill(hw):
    from sim2d.hardware.drills import in_background
    from sim2d.hardware.errors import EmergencyStopError
    from sim2d.hardware.widgets import EStopPanel

    emu, base = hw.make("opencr")
    try:
        panel = EStopPanel(base)
        job = in_background(drive_square, base, options=QUICK)
        assert hw.wait_until(lambda: base.status()["command"][0] > 0, 2.0)
        panel.stop_button.click()  # handled now: the cell is not blocked by the drill
        with pytest.raises(EmergencyStopError):
            job.result(timeout=5.0)
        assert emu.device(200).get("motor_torque_enable") == 0
        assert base.status()["command"] == (0.0, 0.0)
    finally:
        base.close()
        emu.stop()
