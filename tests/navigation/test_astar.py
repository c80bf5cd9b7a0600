import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from sim2d.navigation.astar import PlanOptions, cell_step_costs, plan, plan_path
from sim2d.navigation.costmap import Costmap
from sim2d.slam.grid import OccupancyGrid
from workbench.errors import WorkbenchError


def _grid(occ, res=0.1):
    return OccupancyGrid.from_occupancy(occ, free=~occ, resolution_m=res)


def _dijkstra_cost(mult, s, g, res):
    rows, cols = mult.shape
    r_i, c_i, w = [], [], []
    for r in range(rows):
        for c in range(cols):
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    nr, nc = r + dr, c + dc
                    if (dr or dc) and 0 <= nr < rows and 0 <= nc < cols and np.isfinite(
                            mult[nr, nc]):
                        r_i.append(r * cols + c)
                        c_i.append(nr * cols + nc)
                        w.append(res * np.hypot(dr, dc) * mult[nr, nc])
    G = sp.csr_matrix((w, (r_i, c_i)), shape=(rows * cols, rows * cols))
    return dijkstra(G, indices=s[0] * cols + s[1])[g[0] * cols + g[1]]


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_astar_cost_equals_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((14, 16)) < 0.08
    occ[0, 0] = occ[-1, -1] = False
    cm = Costmap.from_grid(_grid(occ), inflation_radius_m=0.4, robot_radius_m=0.05)
    opt = PlanOptions()
    mult = cell_step_costs(cm, opt)
    r = plan(cm, (0.05, 0.05), (1.55, 1.35), options=opt)
    if not np.isfinite(mult[-1, -1]):
        assert r.reason == "goal in an obstacle"
        return
    mult[0, 0] = 1.0 if not np.isfinite(mult[0, 0]) else mult[0, 0]
    ref = _dijkstra_cost(mult, (0, 0), (13, 15), 0.1)
    if np.isinf(ref):
        assert r.path is None and r.reason == "no path"
    else:
        assert r.cost == pytest.approx(ref, rel=1e-9)


def test_shortest_path_length_in_empty_grid_is_octile():
    cm = Costmap.from_grid(_grid(np.zeros((10, 10), bool)))
    r = plan(cm, (0.05, 0.05), (0.95, 0.45), options=PlanOptions(cost_weight=0.0))
    assert r.cost == pytest.approx(0.1 * (4 * np.sqrt(2) + 5))


def test_walled_off_goal_is_unreachable():
    occ = np.zeros((20, 20), bool)
    occ[5:15, 5] = occ[5:15, 14] = occ[5, 5:15] = occ[14, 5:15] = True
    cm = Costmap.from_grid(_grid(occ), robot_radius_m=0.05, inflation_radius_m=0.2)
    r = plan(cm, (0.15, 0.15), (1.0, 1.0))
    assert r.path is None and r.reason == "no path"
    assert plan_path(cm, (0.15, 0.15), (1.0, 1.0)) is None


def test_outside_and_bad_endpoints():
    cm = Costmap.from_grid(_grid(np.zeros((10, 10), bool)))
    assert plan(cm, (-1, 0), (0.5, 0.5)).reason == "start outside the map"
    assert plan(cm, (0.5, 0.5), (9, 9)).reason == "goal outside the map"
    with pytest.raises(WorkbenchError, match="goal_xy"):
        plan(cm, (0.5, 0.5), (np.nan, 0.0))
