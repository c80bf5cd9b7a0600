"""meshcat overlay: the static scene needs no server; a live server listens on loopback only."""

from __future__ import annotations

import numpy as np
import psutil
import pytest

from sim2d.overlay import Overlay
from sim2d.scan import LaserScan
from workbench.scene.plan import FloorPlan
from workbench.scene.worlds import house


def n_commands(html: str) -> int:
    return html.count("handle_command_bytearray(")


def test_static_scene_holds_every_wall_door_plate_sign_and_furniture():
    plan = house()
    ov = Overlay(plan)
    nodes = ov.recorder.tree["meshcat"]["world"]
    assert len(nodes["walls"]) == len(plan.solid_segments())
    assert len(nodes["doors"]) == len(plan.doors)
    assert len(nodes["plates"]) == len(plan.plates)
    assert len(nodes["signs"]) == len(plan.signs)
    assert len(nodes["clutter"]) == len(plan.clutter)
    html = ov.static_html()
    assert html.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in html
    assert n_commands(html) >= 2 * (len(plan.solid_segments()) + len(plan.clutter))


def test_dynamic_layers_are_added_and_replaced():
    ov = Overlay(FloorPlan.box_room(3.0, 2.0))
    ov.set_robot((1.0, 1.0, 0.5))
    scan = LaserScan(0.0, np.pi / 2, 0.12, 3.5, np.array([1.0, np.inf, 0.5, 0.7]))
    ov.set_scan((1.0, 1.0, 0.0), scan)
    p = np.full((10, 10), 0.5)
    p[0] = 0.9
    p[1:] = 0.1
    ov.set_map(p, (0.0, 0.0), 0.1)
    ov.set_path(np.array([[0.5, 0.5], [1.5, 1.0], [2.0, 1.5]]))
    ov.set_landmarks([(1.0, 2.0, "door"), (2.0, 2.0, "plate")])
    before = n_commands(ov.static_html())
    ov.set_robot((1.5, 1.0, 0.0))          # replaces the transform, adds nothing
    ov.set_landmarks([(1.0, 2.0, "door")])  # one landmark fewer
    after = n_commands(ov.static_html())
    assert after == before - 2
    ov.set_path(None)
    assert "path" not in ov.recorder.tree["meshcat"]


def test_save_html_writes_a_self_contained_page(tmp_path):
    ov = Overlay(FloorPlan.box_room(3.0, 2.0))
    path = ov.save_html(tmp_path / "scene.html")
    text = path.read_text(encoding="utf-8")
    assert "http://" not in text.split("<script>")[0]
    assert len(text) > 100_000  # the viewer itself is inlined
    assert "iframe" in ov.render_static().data


def test_live_server_listens_on_loopback_only_and_is_shut_down():
    ov = Overlay(FloorPlan.box_room(3.0, 2.0), server=True)
    try:
        assert ov.url.startswith("http://127.0.0.1:")
        proc = psutil.Process(ov._proc.pid)
        listening = [c for c in proc.net_connections(kind="inet") if c.status == "LISTEN"]
        assert len(listening) >= 2  # ZMQ and the web page
        assert {c.laddr.ip for c in listening} == {"127.0.0.1"}
        ov.set_robot((1.0, 1.0, 0.0))  # forwarded to the live server without error
    finally:
        pid = ov._proc.pid
        ov.close()
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_overlay_rejects_a_non_plan():
    from workbench.errors import WorkbenchError

    with pytest.raises(WorkbenchError, match="FloorPlan"):
        Overlay("house")
