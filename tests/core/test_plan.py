import json

import numpy as np
import pytest

from workbench import WorkbenchError
from workbench.scene import Door, FloorPlan, Opening, Sign


def test_box_room_walls_face_inwards():
    plan = FloorPlan.box_room(4.0, 3.0)
    centre = np.array([2.0, 1.5])
    for w in plan.walls:
        mid = (np.asarray(w.a) + np.asarray(w.b)) / 2
        assert np.dot(centre - mid, w.normal) > 0


def test_plan_json_round_trip_with_items(tmp_path):
    plan = FloorPlan.box_room(5.0, 4.0)
    plan.doors.append(Door(wall=0, offset_m=2.0, state="ajar"))
    plan.signs.append(Sign(wall=1, offset_m=1.0, kind="arrow-left"))
    path = plan.save(tmp_path / "p.json")
    assert FloorPlan.load(path) == plan


def test_open_door_and_opening_cut_solid_segments():
    plan = FloorPlan.box_room(4.0, 3.0)
    plan.doors.append(Door(wall=0, offset_m=1.0, width_m=0.8, state="open"))
    plan.openings.append(Opening(wall=0, offset_m=3.0, width_m=0.5))
    segs = [s for s in plan.solid_segments() if s[2] == 0]
    lengths = sorted(float(np.linalg.norm(b - a)) for a, b, _ in segs)
    assert np.allclose(lengths, [0.6, 0.75, 1.35])


def test_closed_door_is_solid():
    plan = FloorPlan.box_room(4.0, 3.0)
    plan.doors.append(Door(wall=0, offset_m=1.0))
    assert len(plan.solid_segments()) == 4


def test_door_on_missing_wall_is_named():
    plan = FloorPlan.box_room(4.0, 3.0)
    plan.doors.append(Door(wall=7, offset_m=1.0))
    with pytest.raises(WorkbenchError, match=r"doors\[0\] refers to wall 7"):
        plan.validate()


def test_unknown_key_in_file_is_named(tmp_path):
    p = tmp_path / "w.json"
    d = FloorPlan.box_room(2, 2).to_dict()
    d["walls"][0]["colour"] = [1, 2, 3]
    p.write_text(json.dumps(d))
    with pytest.raises(WorkbenchError, match=r"w.json: walls\[0\] has unknown keys \['colour'\]"):
        FloorPlan.load(p)


def test_newer_format_version_is_refused():
    d = FloorPlan.box_room(2, 2).to_dict()
    d["format_version"] = 99
    with pytest.raises(WorkbenchError, match="newer than this workbench"):
        FloorPlan.from_dict(d)
