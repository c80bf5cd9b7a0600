import numpy as np
import pytest

from sim2d.navigation.costmap import INSCRIBED, LETHAL, NO_INFORMATION, Costmap, inflation_cost
from sim2d.slam.grid import OccupancyGrid
from workbench.errors import WorkbenchError


def _one_obstacle(n=41, res=0.05):
    occ = np.zeros((n, n), bool)
    occ[n // 2, n // 2] = True
    return OccupancyGrid.from_occupancy(occ, free=~occ, resolution_m=res)


@pytest.mark.parametrize("cells, expected", [
    (0, LETHAL), (1, INSCRIBED), (2, int(252 * np.exp(-3.0 * (0.10 - 0.105)))),
    (3, int(252 * np.exp(-3.0 * (0.15 - 0.105)))), (10, int(252 * np.exp(-3.0 * 0.395))),
    (20, int(252 * np.exp(-3.0 * 0.895))),
])
def test_inflation_matches_ros_formula_along_a_row(cells, expected):
    cm = Costmap.from_grid(_one_obstacle())
    # Cells 2 (0.10 m) is inside the inscribed radius 0.105: ROS gives 253 there.
    want = INSCRIBED if 0 < cells * 0.05 <= 0.105 else expected
    assert cm.costs[20, 20 + cells] == want


def test_inflation_by_hand():
    # 252 * exp(-3 * (0.5 - 0.105)) = 77.04 -> 77 ; beyond 1 m -> 0.
    assert inflation_cost(np.array([0.5, 1.0001, 0.05, 0.0])).tolist() == [77, 0, 253, 254]
    assert inflation_cost(np.array([0.5]), cost_scaling_factor=10.0)[0] == int(
        252 * np.exp(-10 * 0.395))


def test_unknown_cells_are_configurable():
    occ = np.zeros((5, 5), bool)
    g = OccupancyGrid.from_occupancy(occ, resolution_m=0.05)  # all unknown
    assert (Costmap.from_grid(g).costs == NO_INFORMATION).all()
    assert (Costmap.from_grid(g, unknown_cost=10).costs == 10).all()


def test_obstacle_points_are_added_and_inflated():
    g = OccupancyGrid.from_occupancy(np.zeros((20, 20), bool), free=np.ones((20, 20), bool),
                                     resolution_m=0.05)
    cm = Costmap.from_grid(g).with_obstacles([[0.52, 0.52]])
    assert cm.cost_at(np.array([0.52, 0.52])) == LETHAL
    assert cm.cost_at(np.array([0.60, 0.52])) == INSCRIBED
    assert cm.cost_at(np.array([5.0, 5.0])) == NO_INFORMATION  # outside


def test_bad_costmap_inputs():
    with pytest.raises(WorkbenchError, match="OccupancyGrid"):
        Costmap.from_grid(np.zeros((3, 3)))
    with pytest.raises(WorkbenchError, match="robot_radius_m"):
        Costmap.from_grid(_one_obstacle(), robot_radius_m=2.0)


def test_clear_costmap_forgets_live_obstacles_beyond_the_radius():
    g = OccupancyGrid.from_occupancy(np.zeros((40, 40), bool), free=np.ones((40, 40), bool),
                                     resolution_m=0.05)
    base = Costmap.from_grid(g)
    live = base.with_obstacles([[0.3, 0.3], [1.7, 1.7]])
    cleared = live.cleared(np.array([0.3, 0.3]), 0.5, base)
    assert cleared.cost_at(np.array([0.3, 0.3])) == LETHAL  # within the radius: kept
    assert cleared.cost_at(np.array([1.7, 1.7])) == 0  # beyond: back to the static map
