"""Active loop closing: finding the loops the pose graph has not joined, and where to
revisit them (issue #7: `explore` on corridor-loop ended after one unclosed lap)."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sim2d.runner import RunOptions, _Navigate
from sim2d.slam import PoseGraph, Slam, SlamOptions
from sim2d.slam.se2 import relative
from workbench.errors import WorkbenchError


def _helpers():
    here = Path(__file__).resolve().parents[1] / "slam"
    if str(here) not in sys.path:
        sys.path.insert(0, str(here))
    import slam_sim_helpers

    return slam_sim_helpers


@pytest.fixture(scope="module")
def lap_without_closures():
    """1.15 laps of the 8 x 6 m corridor loop, scan closures off: the start is driven
    again but never joined."""
    h = _helpers()
    world, gt = h.loop_world(), h.loop_path(laps=1.15, step_m=0.05)
    odom = h.noisy_odometry(gt, rng=1)
    slam = Slam(SlamOptions(loop_min_travel_m=1e9))
    truth = []
    for k in range(len(gt)):
        n = len(slam.keyframes)
        slam.update(odom[k], h.raycast(gt[k], world, sigma_m=0.01, rng=k))
        truth += [gt[k]] * (len(slam.keyframes) - n)
    return slam, np.asarray(truth)


def test_unclosed_loops_finds_the_start_driven_twice(lap_without_closures):
    slam, truth = lap_without_closures
    loops = slam.unclosed_loops(max_distance_m=0.5, min_graph_distance_m=10.0)
    assert loops
    for lp in loops:
        assert lp.i > lp.j and lp.distance_m <= 0.5
        # truly the same place, driven a lap (28 m) apart
        assert np.hypot(*(truth[lp.i, :2] - truth[lp.j, :2])) < 0.8
        assert slam.keyframes[lp.i].travelled_m - slam.keyframes[lp.j].travelled_m > 20.0
    assert [lp.j for lp in loops] == sorted(lp.j for lp in loops)


def test_a_closure_edge_joins_the_loop(lap_without_closures):
    slam, truth = lap_without_closures
    lp = slam.unclosed_loops(max_distance_m=0.5)[0]
    graph = PoseGraph(nodes=list(slam.graph.nodes), edges=list(slam.graph.edges))
    graph.add_edge(lp.j, lp.i, relative(truth[lp.j], truth[lp.i]), np.eye(3) * 1e4, "scan")
    joined = Slam(slam.options)
    joined.graph = graph
    assert joined.unclosed_loops(max_distance_m=0.5) == []


def test_unclosed_loops_on_a_short_graph_is_empty_and_validates():
    slam = Slam()
    assert slam.unclosed_loops() == []
    with pytest.raises(WorkbenchError, match="must be > 0"):
        slam.unclosed_loops(max_distance_m=0.0)


def test_revisit_target_is_on_the_old_pass_and_not_repeated(lap_without_closures):
    slam, _ = lap_without_closures
    nav = _Navigate.__new__(_Navigate)
    nav.run = SimpleNamespace(slam=slam, options=RunOptions(loop_revisit_graph_m=10.0))
    nav.revisited = []
    loops = slam.unclosed_loops(min_graph_distance_m=10.0)
    poses = slam.keyframe_poses()
    target = nav._revisit_target()
    assert target is not None
    k = int(np.argmin(np.hypot(*(poses[:, :2] - target).T)))
    # a keyframe of the first pass, 2-4 m further along it than the unjoined place
    ahead = slam.keyframes[k].travelled_m - slam.keyframes[loops[0].j].travelled_m
    assert k < loops[0].i and 2.0 - 0.3 <= ahead <= 4.0 + 0.3
    nav.revisited = [target]
    again = nav._revisit_target()
    assert again is None or np.hypot(*(again - target)) > 1.0


@pytest.mark.parametrize("max_window_m,accepted", [(1.6, True), (0.8, False)])
def test_closure_window_widens_with_the_drift_gate(lap_without_closures, max_window_m,
                                                   accepted):
    """A drift of 1.1 m (wider than the old fixed +-0.8 m window) is found when the
    window may widen to the drift gate; with the window held at 0.8 m it is rejected,
    not accepted somewhere wrong."""
    import copy
    from dataclasses import replace

    slam0, truth = lap_without_closures
    lp = slam0.unclosed_loops(max_distance_m=0.5)[0]
    slam = copy.deepcopy(slam0)
    slam.options = replace(slam.options, loop_max_window_m=max_window_m)
    here = slam.graph.nodes[lp.i]
    guess = here + np.array([1.1, 0.0, 0.0])              # the drift, along the corridor
    slam.graph.nodes[lp.i] = guess.copy()
    ok = slam._verify(lp.i, lp.j, guess, "scan")
    assert ok is accepted, slam.loop_closures[-1].reason
    if ok:
        rel = relative(slam.graph.nodes[lp.j], slam.graph.nodes[lp.i])
        np.testing.assert_allclose(rel[:2], relative(truth[lp.j], truth[lp.i])[:2], atol=0.1)


def test_run_options_reject_bad_loop_revisit_settings():
    with pytest.raises(WorkbenchError, match="loop_revisit_graph_m must be > 0"):
        RunOptions(loop_revisit_graph_m=0.0)
    with pytest.raises(WorkbenchError, match="max_loop_revisits must be >= 0"):
        RunOptions(max_loop_revisits=-1)


def test_slam_options_reject_bad_closure_window_and_submap_travel():
    with pytest.raises(WorkbenchError, match="loop_max_window_m"):
        SlamOptions(loop_max_window_m=0.0)
    with pytest.raises(WorkbenchError, match="submap_travel_m"):
        SlamOptions(submap_travel_m=-1.0)
