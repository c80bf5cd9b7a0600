import numpy as np
import pytest
from slam_sim_helpers import loop_world, raycast

from sim2d.slam.grid import OccupancyGrid
from sim2d.slam.scan_matching import LikelihoodField, MatchOptions, match_scan
from workbench.errors import WorkbenchError


def _map_at(pose, world):
    g = OccupancyGrid()
    g.update(pose, raycast(pose, world, sigma_m=0.01, rng=1))
    return g


@pytest.mark.parametrize("offset", [(0.08, -0.06, 0.05), (-0.1, 0.04, -0.08), (0.0, 0.0, 0.0)])
def test_match_recovers_known_offset(offset):
    world = loop_world()
    true = np.array([0.5, 0.6, 0.3])
    g = _map_at(true, world)
    # A second scan from a nearby true pose, matched from a perturbed guess.
    true2 = true + [0.05, 0.0, 0.02]
    scan = raycast(true2, world, sigma_m=0.01, rng=2)
    m = match_scan(LikelihoodField.from_grid(g), scan.points(), true2 + offset)
    assert m.ok
    assert np.hypot(*(m.pose[:2] - true2[:2])) < 0.02
    assert abs(m.pose[2] - true2[2]) < np.deg2rad(0.5)
    assert m.inlier_fraction > 0.9 and m.score > 0.6


def test_wide_window_uses_branch_and_bound_to_same_answer_as_exhaustive():
    world = loop_world()
    true = np.array([7.5, 3.0, 1.4])
    g = _map_at(true, world)
    f = LikelihoodField.from_grid(g)
    pts = raycast(true, world, sigma_m=0.01, rng=3).points()
    guess = true + [0.4, -0.3, 0.1]
    opt = MatchOptions(linear_window_m=0.6, angular_window_rad=0.2, angular_step_rad=0.01)
    bb = match_scan(f, pts, guess, options=opt)
    ex = match_scan(f, pts, guess, options=MatchOptions(
        linear_window_m=0.6, angular_window_rad=0.2, angular_step_rad=0.01, coarse_factor=1))
    assert bb.search_score == pytest.approx(ex.search_score, abs=1e-6)
    assert np.hypot(*(bb.pose[:2] - true[:2])) < 0.03


def test_corridor_is_reported_as_weakly_constrained():
    corridor = np.array([[-10, -0.5, 10, -0.5], [-10, 0.5, 10, 0.5]], dtype=float)
    pose = np.array([0.0, 0.0, 0.0])
    g = _map_at(pose, corridor)
    m = match_scan(g, raycast(pose, corridor, rng=4).points(), pose)
    corner = loop_world()
    p2 = np.array([0.5, 0.5, 0.0])
    m2 = match_scan(_map_at(p2, corner), raycast(p2, corner, rng=5).points(), p2)
    assert m.constraint < 0.02 < 0.1 < m2.constraint


def test_too_few_points_or_bad_shapes():
    g = _map_at(np.array([0.5, 0.5, 0.0]), loop_world())
    m = match_scan(g, np.zeros((3, 2)), [0.5, 0.5, 0.0])
    assert not m.ok
    with pytest.raises(WorkbenchError, match="points"):
        match_scan(g, np.zeros((3, 3)), [0, 0, 0])
    with pytest.raises(WorkbenchError, match="initial_pose"):
        match_scan(g, np.zeros((30, 2)), [0, 0])
