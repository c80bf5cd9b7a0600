"""Built-in worlds: structure, JSON round trip, bad files."""

from __future__ import annotations

import pytest

from sim2d.world import World
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan
from workbench.scene.worlds import SPAWNS, WORLDS, corridor_loop, house, world


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_world_json_round_trip_is_identical(name, tmp_path):
    plan = WORLDS[name]()
    path = plan.save(tmp_path / f"{name}.json")
    assert FloorPlan.load(path) == plan


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_default_spawn_is_free_space(name):
    World(WORLDS[name]()).check_spawn(SPAWNS[name], 0.105)


def test_house_is_15_by_10_with_named_plates_and_open_doors():
    plan = house()
    x0, y0, x1, y1 = plan.bounds()
    assert (x1 - x0, y1 - y0) == (15.0, 10.0)
    texts = {p.text for p in plan.plates}
    assert {"Room 1", "Room 2", "Room 3", "Kitchen"} <= texts
    assert all(d.state == "open" for d in plan.doors)
    assert len(plan.signs) >= 4 and len(plan.clutter) >= 8


def test_house_rooms_are_connected_to_the_corridor():
    from matplotlib.path import Path as MplPath

    truth = World(house()).ground_truth_grid()
    free = truth.free_from(SPAWNS["house"][:2])
    centers = truth.cell_centers()
    for room in house().rooms:
        inside = MplPath(room.polygon).contains_points(centers.reshape(-1, 2))
        inside = inside.reshape(free.shape)
        assert free[inside].mean() > 0.8, room.name


def test_corridor_loop_plates_are_distinct_landmarks():
    plan = corridor_loop()
    texts = [p.text for p in plan.plates]
    assert len(texts) == len(set(texts)) >= 6
    assert all(d.state == "closed" for d in plan.doors)


def test_corridor_loop_rejects_a_loop_too_small():
    with pytest.raises(WorkbenchError, match="corridor_loop"):
        corridor_loop(width_m=4.0, depth_m=4.0)


def test_malformed_world_file_names_the_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"walls": [ {"a": [0, 0], ', encoding="utf-8")
    with pytest.raises(WorkbenchError, match="broken.json.*malformed JSON"):
        world(str(bad))


def test_world_file_with_bad_wall_index_names_the_file(tmp_path):
    plan = FloorPlan.box_room(3.0, 3.0).to_dict()
    plan["doors"] = [{"wall": 9, "offset_m": 1.0}]
    p = tmp_path / "doors.json"
    import json

    p.write_text(json.dumps(plan), encoding="utf-8")
    with pytest.raises(WorkbenchError, match="doors.json.*wall 9"):
        world(str(p))


def test_unknown_world_name_suggests_the_closest():
    with pytest.raises(WorkbenchError, match="did you mean 'house'"):
        world("hous")
