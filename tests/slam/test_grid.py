import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from slam_sim_helpers import raycast, rectangle

from sim2d.scan import LaserScan
from sim2d.slam.grid import OccupancyGrid, SensorModel, rasterize_segments
from workbench.errors import WorkbenchError


@settings(max_examples=50, deadline=None)
@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.01, 0.5))
def test_world_to_cell_round_trip_lands_in_same_cell(x, y, res):
    g = OccupancyGrid(resolution_m=res, origin_xy=(-3.0, 2.0), shape=(10, 10))
    rc = g.world_to_cell([x, y])
    centre = g.cell_to_world(rc)
    assert np.all(np.abs(centre - [x, y]) <= 0.5 * res + 1e-9)
    assert np.array_equal(g.world_to_cell(centre), rc)


def test_contains_rejects_negative_indices_instead_of_wrapping():
    g = OccupancyGrid(resolution_m=0.1, origin_xy=(0, 0), shape=(5, 5))
    assert g.contains([[0, 0], [4, 4]]).tolist() == [True, True]
    assert g.contains([[-1, 0], [0, -1], [5, 0]]).tolist() == [False, False, False]


def test_update_marks_hit_cells_occupied_and_beam_cells_free():
    g = OccupancyGrid(resolution_m=0.05, origin_xy=(-1, -1), shape=(40, 80), growable=False)
    scan = LaserScan(0.0, 1.0, 0.12, 3.5, np.array([1.0]))  # one beam along +x
    g.update([0.0, 0.0, 0.0], scan)
    hit = g.world_to_cell([1.0, 0.0])
    assert g.occupied()[hit[0], hit[1]]
    for x in np.arange(0.0, 0.95, 0.05):
        rc = g.world_to_cell([x + 0.01, 0.0])
        assert g.free(0.45)[rc[0], rc[1]], x
    behind = g.world_to_cell([1.2, 0.0])
    assert g.unknown()[behind[0], behind[1]]


def test_log_odds_are_clamped_after_many_updates():
    g = OccupancyGrid(resolution_m=0.05, origin_xy=(-1, -1), shape=(40, 80), growable=False)
    scan = LaserScan(0.0, 1.0, 0.12, 3.5, np.array([1.0]))
    for _ in range(100):
        g.update([0.0, 0.0, 0.0], scan)
    p = g.probabilities()
    assert p.max() == pytest.approx(0.97, abs=1e-4) and p.min() == pytest.approx(0.12, abs=1e-4)


def test_growable_grid_extends_to_hold_the_scan():
    g = OccupancyGrid(resolution_m=0.05, origin_xy=(0, 0), shape=(10, 10))
    scan = raycast([0.0, 0.0, 0.0], rectangle(-2, -2, 2, 2))
    g.update([0.0, 0.0, 0.0], scan)
    x0, x1, y0, y1 = g.extent
    assert x0 <= -2 and y0 <= -2 and x1 >= 2 and y1 >= 2
    assert g.occupied().sum() > 200


def test_fixed_grid_clips_beams_without_error():
    g = OccupancyGrid(resolution_m=0.05, origin_xy=(0, 0), shape=(10, 10), growable=False)
    g.update([0.25, 0.25, 0.0], raycast([0.25, 0.25, 0.0], rectangle(-2, -2, 2, 2)))
    assert g.shape == (10, 10) and (g.log_odds < 0).any()


def test_rasterized_room_has_free_interior_and_walls():
    g = rasterize_segments(rectangle(0, 0, 2, 1), resolution_m=0.1, free_seed_xy=(1, 0.5))
    assert g.free().sum() == 19 * 9
    with pytest.raises(WorkbenchError, match="free_seed_xy"):
        rasterize_segments(rectangle(0, 0, 2, 1), free_seed_xy=(50, 50))


def test_bad_inputs_raise_workbench_error():
    with pytest.raises(WorkbenchError, match="resolution_m"):
        OccupancyGrid(resolution_m=0.0)
    with pytest.raises(WorkbenchError, match="pose"):
        OccupancyGrid().update([0.0, np.nan, 0.0], LaserScan(0, 1, 0.1, 3, np.ones(1)))
    with pytest.raises(WorkbenchError, match="p_miss < 0.5 < p_hit"):
        SensorModel(p_hit=0.4)
