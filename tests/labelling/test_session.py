"""The labelling model: edits, undo/redo, autosave content, lock, resume, bad input."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

import labelling.session as session_mod
from labelling.session import LabelSession
from workbench.annotation import Box, LayoutAnnotation
from workbench.errors import WorkbenchError
from workbench.fileio import read_json


@pytest.fixture
def images():
    return [np.full((60, 80, 3), 40 * i, np.uint8) for i in range(4)]


@pytest.fixture
def session(tmp_path, images):
    s = LabelSession(tmp_path / "labels.json", images)
    yield s
    s.close()


def _disk(s):
    return read_json(s.path)


def test_new_session_writes_a_coco_file_with_all_frames(session):
    doc = _disk(session)
    assert [im["file_name"] for im in doc["images"]] == session.names
    assert [c["name"] for c in doc["categories"]] == ["door", "text", "sign"]
    assert doc["annotations"] == []
    assert doc["workbench_session"]["last_frame"] == 0


def test_add_box_is_saved_at_once(session):
    session.add_box(1, 10, 12, 20, 30, "sign", partial=True)
    doc = _disk(session)
    (a,) = doc["annotations"]
    assert a["bbox"] == [10, 12, 20, 30]
    assert a["partial"] is True
    assert {c["id"]: c["name"] for c in doc["categories"]}[a["category_id"]] == "sign"
    assert a["image_id"] == doc["images"][1]["id"]


def test_every_edit_keeps_the_previous_version_as_bak(session):
    session.add_box(0, 1, 1, 5, 5, "door")
    session.add_box(0, 2, 2, 5, 5, "door")
    bak = json.loads(session.path.with_name("labels.json.bak").read_text())
    assert len(bak["annotations"]) == 1
    assert len(_disk(session)["annotations"]) == 2


def test_move_resize_relabel_delete(session):
    k = session.add_box(0, 10, 10, 20, 20, "door")
    session.move_box(0, k, 5, -3)
    assert session.boxes(0)[k].xywh == (15, 7, 20, 20)
    session.resize_box(0, k, 1, 2, 3, 4)
    assert session.boxes(0)[k].xywh == (1, 2, 3, 4)
    session.relabel_box(0, k, "text")
    assert session.boxes(0)[k].label == "text"
    session.delete_box(0, k)
    assert session.boxes(0) == []
    assert session.history() == ["add door box", "move box", "resize box",
                                 "relabel box as text", "delete box"]


def test_boxes_are_clipped_to_the_image(session):
    session.add_box(0, -10, 50, 30, 30, "door")
    assert session.boxes(0)[0].xywh == (0, 50, 20, 10)


def test_undo_and_redo_restore_exact_states_and_save(session):
    session.add_box(0, 10, 10, 20, 20, "door")
    session.move_box(0, 0, 5, 5)
    assert session.undo()
    assert session.boxes(0)[0].xywh == (10, 10, 20, 20)
    assert _disk(session)["annotations"][0]["bbox"] == [10, 10, 20, 20]
    assert session.undo()
    assert session.boxes(0) == [] and not session.can_undo
    assert not session.undo()
    assert session.redo() and session.redo()
    assert session.boxes(0)[0].xywh == (15, 15, 20, 20)
    assert not session.redo()


def test_a_new_edit_clears_redo(session):
    session.add_box(0, 10, 10, 20, 20, "door")
    session.undo()
    session.add_box(0, 1, 1, 2, 2, "door")
    assert not session.can_redo


def test_an_edit_that_changes_nothing_is_not_recorded(session):
    session.add_box(0, 10, 10, 20, 20, "door")
    session.move_box(0, 0, 0, 0)
    assert session.history() == ["add door box"]


def test_polygons_objects_tags_and_flags_round_trip(tmp_path, images):
    p = tmp_path / "labels.json"
    with LabelSession(p, images) as s:
        s.set_polygon(0, "floor", [[0, 60], [80, 60], [60, 40], [20, 40]])
        s.set_polygon(0, "object", [[5, 5], [15, 5], [10, 15]])
        s.set_tags(0, ["corridor"])
        s.set_flag(0, "done")
    with LabelSession(p, images) as s:
        a = s.annotation(0)
        assert a.layout.polygons["floor"].tolist() == [[0, 60], [80, 60], [60, 40], [20, 40]]
        assert len(s.objects(0)) == 1 and s.objects(0)[0].shape == (3, 2)
        assert a.tags == ["corridor"]
        assert s.flags(0) == {"done": True}
        s.delete_polygon(0, "floor")
        s.delete_polygon(0, "object", 0)
        assert s.annotation(0).layout is None and s.objects(0) == []


def test_reopening_resumes_at_the_last_frame(tmp_path, images):
    p = tmp_path / "labels.json"
    with LabelSession(p, images) as s:
        s.goto(2)
    with LabelSession(p, images) as s:
        assert s.frame == 2


def test_unknown_fields_from_other_tools_are_kept(tmp_path, images):
    p = tmp_path / "labels.json"
    doc = {
        "info": {"description": "from CVAT"}, "licenses": [{"id": 3, "name": "x"}],
        "cvat_meta": {"task": 7},
        "categories": [{"id": 5, "name": "door", "supercategory": ""}],
        "images": [{"id": 11, "file_name": "frame_000000.png", "width": 80, "height": 60,
                    "date_captured": "2020", "cvat_frame": 0}],
        "annotations": [{"id": 99, "image_id": 11, "category_id": 5, "bbox": [1, 2, 10, 20],
                         "area": 200, "iscrowd": 0, "attributes": {"occluded": False},
                         "segmentation": []}],
    }
    p.write_text(json.dumps(doc))
    with LabelSession(p, images) as s:
        assert s.boxes(0)[0].xywh == (1, 2, 10, 20)
        s.add_box(0, 30, 30, 10, 10, "text")
    out = read_json(p)
    assert out["licenses"] == doc["licenses"] and out["cvat_meta"] == {"task": 7}
    assert out["info"]["description"] == "from CVAT"
    im0 = next(im for im in out["images"] if im["file_name"] == "frame_000000.png")
    assert im0["date_captured"] == "2020" and im0["cvat_frame"] == 0
    old = next(a for a in out["annotations"] if a["bbox"] == [1, 2, 10, 20])
    assert old["attributes"] == {"occluded": False} and old["segmentation"] == []


def test_frames_of_the_file_missing_from_the_source_are_kept(tmp_path, images):
    p = tmp_path / "labels.json"
    with LabelSession(p, images) as s:
        s.add_box(3, 1, 1, 10, 10, "door")
    with LabelSession(p, images[:2]) as s:
        s.add_box(0, 1, 1, 10, 10, "door")
    names = [im["file_name"] for im in read_json(p)["images"]]
    assert "frame_000003.png" in names
    assert len(read_json(p)["annotations"]) == 2


def test_second_session_on_the_same_file_is_told(tmp_path, images):
    p = tmp_path / "labels.json"
    with LabelSession(p, images):
        with pytest.raises(WorkbenchError, match="already open in another labelling session"):
            LabelSession(p, images)


def test_lock_of_another_live_process_is_respected(tmp_path, images):
    p = tmp_path / "labels.json"
    lock = tmp_path / "labels.json.lock"
    import socket
    lock.write_text(json.dumps({"pid": os.getppid(), "host": socket.gethostname(),
                                "started": "then"}))
    with pytest.raises(WorkbenchError, match=f"pid {os.getppid()}"):
        LabelSession(p, images)
    assert not p.exists()  # nothing was written


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path, images):
    import socket
    import subprocess
    import sys
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    p = tmp_path / "labels.json"
    (tmp_path / "labels.json.lock").write_text(json.dumps(
        {"pid": int(dead.stdout), "host": socket.gethostname()}))
    with pytest.warns(UserWarning, match="taking over"):
        s = LabelSession(p, images)
    s.close()
    assert not (tmp_path / "labels.json.lock").exists()


def test_force_takes_over_and_the_old_session_stops_writing(tmp_path, images):
    p = tmp_path / "labels.json"
    s1 = LabelSession(p, images)
    s2 = LabelSession(p, images, force=True)
    with pytest.raises(WorkbenchError, match="closed or taken over"):
        s1.add_box(0, 1, 1, 5, 5, "door")
    s2.add_box(0, 1, 1, 5, 5, "door")
    s2.close()


def test_close_releases_the_lock(tmp_path, images):
    p = tmp_path / "labels.json"
    LabelSession(p, images).close()
    assert not (tmp_path / "labels.json.lock").exists()
    LabelSession(p, images).close()


def test_read_only_session_does_not_lock_or_write(tmp_path, images):
    p = tmp_path / "labels.json"
    with LabelSession(p, images) as s:
        s.add_box(0, 1, 1, 5, 5, "door")
        r = LabelSession(p, images, read_only=True)
        assert len(r.boxes(0)) == 1
        with pytest.raises(WorkbenchError, match="read-only"):
            r.add_box(0, 1, 1, 5, 5, "door")


def test_read_only_folder_is_reported_before_any_work(tmp_path, images, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    opened = []
    monkeypatch.setattr(session_mod, "open_source", lambda s: opened.append(s))
    if os.geteuid() == 0:  # root ignores permission bits: simulate the refusal
        monkeypatch.setattr(session_mod.os, "access", lambda *a, **k: False)
    else:
        folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        with pytest.raises(WorkbenchError, match="read-only"):
            LabelSession(folder / "labels.json", images)
    finally:
        folder.chmod(0o755)
    assert opened == []  # the source was not even opened
    assert list(folder.iterdir()) == []


def test_missing_folder_is_reported(tmp_path, images):
    with pytest.raises(WorkbenchError, match="folder does not exist"):
        LabelSession(tmp_path / "nope" / "labels.json", images)


def test_non_json_path_is_refused(tmp_path, images):
    with pytest.raises(WorkbenchError, match="must end in .json"):
        LabelSession(tmp_path / "labels.txt", images)


def test_unknown_class_is_refused_with_a_hint(session):
    with pytest.raises(WorkbenchError, match="did you mean 'door'"):
        session.add_box(0, 1, 1, 5, 5, "dor")


def test_user_class_is_offered_and_saved(tmp_path, images):
    p = tmp_path / "labels.json"
    with LabelSession(p, images) as s:
        s.add_class("window")
        s.add_box(0, 1, 1, 5, 5, "window")
    with LabelSession(p, images) as s:
        assert "window" in s.classes
        assert s.boxes(0)[0].label == "window"


def test_bad_box_and_index_are_refused(session):
    with pytest.raises(WorkbenchError, match="width and height must be > 0"):
        session.add_box(0, 1, 1, 0, 5, "door")
    with pytest.raises(WorkbenchError, match="outside"):
        session.add_box(0, 500, 500, 5, 5, "door")
    with pytest.raises(WorkbenchError, match="box index"):
        session.delete_box(0, 3)
    with pytest.raises(WorkbenchError, match="frame index"):
        session.add_box(9, 1, 1, 5, 5, "door")


def test_bad_polygon_is_refused(session):
    with pytest.raises(WorkbenchError, match="N >= 3"):
        session.set_polygon(0, "floor", [[0, 0], [1, 1]])
    with pytest.raises(WorkbenchError, match="face must be one of"):
        session.set_polygon(0, "roof", [[0, 0], [1, 1], [0, 1]])


def test_malformed_session_file_is_reported(tmp_path, images):
    p = tmp_path / "labels.json"
    p.write_text("{not json")
    with pytest.raises(WorkbenchError, match="malformed JSON"):
        LabelSession(p, images)
    assert not (tmp_path / "labels.json.lock").exists()


def test_session_of_another_source_with_other_sizes_is_refused(tmp_path, images):
    p = tmp_path / "labels.json"
    LabelSession(p, images).close()
    with pytest.raises(WorkbenchError, match="open the session with the source"):
        LabelSession(p, [np.zeros((10, 10, 3), np.uint8)] * 4)


def test_propagated_boxes_are_marked_until_accepted(session):
    session.add_box(0, 10, 10, 20, 20, "door")
    session.set_propagated({1: [Box(12, 10, 20, 20, "door", extra={"propagated": True})],
                            2: [Box(14, 10, 20, 20, "door", extra={"lost": True})]})
    assert session.boxes(1)[0].extra["propagated"] is True
    assert session.boxes(2) == []  # lost tracks are not stored
    assert not session.is_labelled(1)
    assert _disk(session)["annotations"][1]["propagated"] is True
    assert session.accept_propagated() == 1
    assert "propagated" not in session.boxes(1)[0].extra
    assert session.is_labelled(1)


def test_editing_a_propagated_box_accepts_it(session):
    session.set_propagated({1: [Box(12, 10, 20, 20, "door")]})
    session.move_box(1, 0, 1, 0)
    assert "propagated" not in session.boxes(1)[0].extra


def test_set_layout_stores_vanishing_points(session):
    lay = LayoutAnnotation(polygons={"middle": [[10, 10], [70, 10], [70, 50], [10, 50]]})
    vp = np.array([[0, 1, 0], [1, 0, 0], [40, 30, 1]], float)
    session.set_layout(0, lay, vp_image=vp, box_corners=[[10, 10], [70, 10], [70, 50],
                                                         [10, 50]])
    assert np.allclose(session.vp_image(0), vp)
    session.undo()
    assert session.annotation(0).layout is None and session.vp_image(0) is None


def test_observers_are_told_of_edits(session):
    seen = []
    session.observers.append(lambda s, c: seen.append(c.what))
    session.add_box(0, 1, 1, 5, 5, "door")
    session.undo()
    assert seen == ["add door box", "add door box"]


def test_a_crash_during_save_leaves_the_file_intact(session, monkeypatch):
    session.add_box(0, 1, 1, 5, 5, "door")
    before = session.path.read_text()

    def boom(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr("workbench.fileio.os.replace", boom)
    with pytest.raises(WorkbenchError, match="No space left"):
        session.add_box(0, 2, 2, 5, 5, "door")
    assert session.path.read_text() == before
    assert len(session.boxes(0)) == 1 and session.history() == ["add door box"]
    monkeypatch.undo()
    session.add_box(0, 3, 3, 5, 5, "door")
    assert len(json.loads(session.path.read_text())["annotations"]) == 2
