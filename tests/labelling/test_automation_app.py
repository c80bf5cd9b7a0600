"""Automations (propagation, layout pre-fill, box layouts, corner drags) and the Labeler app."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from labelling import Labeler, LabelSession
from labelling.automation import (
    box_layout,
    default_box_layout,
    drag_corner,
    prefill_layout,
    propagate,
)
from labelling.widget import LabelCanvas, encode_image
from workbench.annotation import LayoutAnnotation
from workbench.errors import WorkbenchError
from workbench.tracking import box_iou

FRONTAL = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [50.0, 40.0, 1.0]])


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _face_at(layout, x, y):
    import cv2
    for f, p in layout.polygons.items():
        if cv2.pointPolygonTest(p.astype(np.float32).reshape(-1, 1, 2), (x, y), False) > 0:
            return f
    return None


# ---------------------------------------------------------------- propagation

def test_propagate_matches_the_true_motion_and_is_one_undo_step(tmp_path, make_textured):
    base = make_textured(160, 200, seed=4)
    frames = [np.roll(base, 3 * t, axis=1) for t in range(5)]
    with LabelSession(tmp_path / "s.json", frames) as s:
        s.add_box(0, 40, 50, 50, 40, "door")
        r = propagate(s, 0, 3, detector="harris")
        assert r.frames == [1, 2, 3] and r.n_boxes == 3 and r.n_lost == 0
        for t in (1, 2, 3):
            (b,) = s.boxes(t)
            assert b.extra["propagated"] is True
            truth = s.boxes(0)[0]
            truth = type(truth)(truth.x + 3 * t, truth.y, truth.w, truth.h, "door")
            assert box_iou(b, truth) > 0.9
        assert s.boxes(4) == []
        s.undo()
        assert all(s.boxes(t) == [] for t in (1, 2, 3))


def test_propagate_again_replaces_unaccepted_boxes_only(tmp_path, make_textured):
    base = make_textured(seed=6)
    frames = [np.roll(base, t, axis=1) for t in range(3)]
    with LabelSession(tmp_path / "s.json", frames) as s:
        s.add_box(0, 40, 40, 40, 40, "door")
        s.add_box(1, 5, 5, 10, 10, "sign")  # a person's box on frame 1
        propagate(s, 0, 2)
        propagate(s, 0, 2)
        labels = sorted(b.label for b in s.boxes(1))
        assert labels == ["door", "sign"]


def test_propagate_without_boxes_is_refused(tmp_path):
    with LabelSession(tmp_path / "s.json", [np.zeros((20, 20, 3), np.uint8)] * 2) as s:
        with pytest.raises(WorkbenchError, match="no boxes to propagate"):
            propagate(s, 0, 1)
        with pytest.raises(WorkbenchError, match="positive number"):
            propagate(s, 0, 0)


# ---------------------------------------------------------------- layouts

def test_box_layout_tiles_the_image_with_the_five_faces():
    lay = box_layout(FRONTAL, [[30, 20], [70, 20], [70, 60], [30, 60]], 100, 80)
    assert sorted(lay.polygons) == ["ceiling", "floor", "left", "middle", "right"]
    assert sum(_area(p) for p in lay.polygons.values()) == pytest.approx(100 * 80, rel=1e-3)
    assert _area(lay.polygons["middle"]) == pytest.approx(40 * 40, rel=1e-3)
    assert [_face_at(lay, *p) for p in [(50, 5), (50, 75), (5, 40), (95, 40), (50, 40)]] == \
        ["ceiling", "floor", "left", "right", "middle"]


def test_default_box_layout_is_centred():
    lay, vp = default_box_layout(90, 60)
    assert np.allclose(vp[2], [45, 30, 1])
    assert np.allclose(sorted(lay.polygons["middle"][:, 0].round(3).tolist())[::2], [30, 60])


def test_drag_corner_keeps_edges_on_the_vanishing_lines(tmp_path):
    vp = np.array([[0.0, 1.0, 0.0], [400.0, 45.0, 1.0], [50.0, 40.0, 1.0]])
    corners = np.array([[30.0, 20.0], [70.0, 20.0], [70.0, 60.0], [30.0, 60.0]])
    with LabelSession(tmp_path / "s.json", [np.zeros((80, 100, 3), np.uint8)]) as s:
        lay = box_layout(vp, corners, 100, 80)
        s.set_layout(0, lay, vp_image=vp, box_corners=lay.corners)
        start = lay.corners[0]
        assert drag_corner(s, 0, tuple(start), (24.0, 14.0))
        c = np.asarray(s.annotation(0).extra["box_corners"])
        assert np.allclose(c[0], [24, 14], atol=1e-3)
        assert np.allclose(c[2], lay.corners[2], atol=1e-3)  # the opposite corner stays

        def distance_px(p, q, v):  # of the finite point v from the line pq
            line = np.cross(np.r_[p, 1.0], np.r_[q, 1.0])
            return abs(line @ v) / np.linalg.norm(line[:2]) / abs(v[2])
        assert distance_px(c[0], c[1], vp[1]) < 1e-2   # top edge through the lateral vp
        assert distance_px(c[3], c[2], vp[1]) < 1e-2   # bottom edge too
        assert abs(c[0, 0] - c[3, 0]) < 1e-3           # left edge vertical (vp at infinity)
        s.undo()
        assert np.allclose(s.annotation(0).extra["box_corners"], lay.corners)


def test_drag_vertex_without_vanishing_points_moves_shared_vertices(tmp_path):
    lay = LayoutAnnotation(polygons={"floor": [[0, 80], [100, 80], [70, 60], [30, 60]],
                                     "middle": [[30, 20], [70, 20], [70, 60], [30, 60]]})
    with LabelSession(tmp_path / "s.json", [np.zeros((80, 100, 3), np.uint8)]) as s:
        s.set_layout(0, lay)
        assert drag_corner(s, 0, (70, 60), (72, 58))
        polys = s.annotation(0).layout.polygons
        assert [72, 58] in polys["floor"].tolist() and [72, 58] in polys["middle"].tolist()
        assert not drag_corner(s, 0, (5, 5), (6, 6))


def test_prefill_layout_stores_the_recovered_faces(tmp_path):
    lay = box_layout(FRONTAL, [[30, 20], [70, 20], [70, 60], [30, 60]], 100, 80)
    fake = SimpleNamespace(found=True, reason="", faces=lay.polygons,
                           corners=np.array([[30, 20]]), vp_image=FRONTAL, vp=np.eye(3),
                           focal=100.0, image_scale=1.0,
                           best=SimpleNamespace(corners=lay.corners))
    with LabelSession(tmp_path / "s.json", [np.zeros((80, 100, 3), np.uint8)]) as s:
        prefill_layout(s, 0, recover=lambda im: fake)
        got = s.annotation(0)
        assert sorted(got.layout.polygons) == sorted(lay.polygons)
        assert np.allclose(s.vp_image(0), FRONTAL)
        assert drag_corner(s, 0, (30, 20), (28, 18))  # constrained drag works after pre-fill


def test_prefill_layout_reports_when_no_room_is_found(tmp_path):
    fake = SimpleNamespace(found=False, reason="only 0 line segments")
    with LabelSession(tmp_path / "s.json", [np.zeros((80, 100, 3), np.uint8)]) as s:
        with pytest.raises(WorkbenchError, match="only 0 line segments"):
            prefill_layout(s, 0, recover=lambda im: fake)


def test_box_layout_refuses_bad_input():
    with pytest.raises(WorkbenchError, match="vp_image must be"):
        box_layout(np.eye(2), np.zeros((4, 2)), 10, 10)
    with pytest.raises(WorkbenchError, match="corners must be"):
        box_layout(FRONTAL, np.zeros((3, 2)), 10, 10)


# ---------------------------------------------------------------- app

@pytest.fixture
def app(tmp_path, make_textured):
    base = make_textured(120, 160, seed=8)
    a = Labeler([np.roll(base, 2 * t, axis=1) for t in range(4)], tmp_path / "s.json")
    yield a
    a.close()


def test_canvas_events_edit_the_session(app):
    c, s = app.canvas, app.session
    c.dispatch({"event": "box_add", "box": {"x": 10, "y": 10, "w": 30, "h": 40,
                                            "label": "door"}})
    assert c.boxes == [{"x": 10.0, "y": 10.0, "w": 30.0, "h": 40.0, "label": "door",
                        "partial": False, "propagated": False}]
    assert c.selected == 0
    c.dispatch({"event": "box_move", "index": 0, "box": {"x": 12, "y": 10, "w": 30, "h": 40}})
    c.dispatch({"event": "box_relabel", "index": 0, "label": "sign"})
    c.dispatch({"event": "box_partial", "index": 0})
    b = s.boxes(0)[0]
    assert (b.x, b.label, b.partial) == (12, "sign", True)
    c.dispatch({"event": "polygon_add", "face": "floor",
                "points": [[0, 120], [160, 120], [100, 80]]})
    assert [p["face"] for p in c.polygons] == ["floor"]
    c.dispatch({"event": "polygon_delete", "index": 0})
    assert c.polygons == []
    c.dispatch({"event": "box_delete", "index": 0})
    assert c.boxes == [] and c.selected == -1
    c.dispatch({"event": "undo"})
    assert len(c.boxes) == 1
    c.dispatch({"event": "redo"})
    assert c.boxes == []


def test_navigation_keys_and_slider_move_frames(app):
    app.canvas.dispatch({"event": "nav", "delta": 1})
    assert app.frame == 1 and app.slider.value == 1
    app.slider.value = 3
    assert app.frame == 3 and "frame 4/4" in app.canvas.frame_label
    app.canvas.dispatch({"event": "nav", "delta": 1})
    assert app.frame == 3


def test_undo_of_an_edit_on_another_frame_shows_that_frame(app):
    app.canvas.dispatch({"event": "box_add", "box": {"x": 10, "y": 10, "w": 30, "h": 40}})
    app.canvas.dispatch({"event": "nav", "delta": 1})
    app.canvas.dispatch({"event": "undo"})
    assert app.frame == 0 and app.canvas.boxes == []


def test_bad_events_are_reported_not_raised(app):
    app.canvas.dispatch({"event": "box_add", "box": {"x": 10, "y": 10, "w": 0, "h": 40}})
    assert "error" in app.canvas.status and app.session.boxes(0) == []
    app.canvas.dispatch({"event": "box_delete"})
    assert "malformed" in app.canvas.status
    app.canvas.dispatch({"event": "explode"})
    assert "unknown event" in app.canvas.status


def test_propagate_accept_and_export_buttons(app, tmp_path):
    app.canvas.dispatch({"event": "box_add", "box": {"x": 40, "y": 40, "w": 40, "h": 40}})
    app.n_frames.value = 2
    app.detector.value = "fast"
    app.propagate_btn.click()
    assert "propagated to 2 frames" in app.status.value
    assert app.session.boxes(2)[0].extra["propagated"]
    app.slider.value = 1
    assert app.canvas.boxes[0]["propagated"] is True
    app.canvas.dispatch({"event": "accept"})
    assert app.canvas.boxes[0]["propagated"] is False
    app.export_path.value = str(tmp_path / "exp")
    app.export_btn.click()
    assert (tmp_path / "exp" / "annotations.json").is_file()
    assert "train-detector --data coco:" in app.status.value


def test_default_layout_button_and_vertex_drag(app):
    app.boxlayout_btn.click()
    assert app.canvas.mode == "layout"
    assert sorted(p["face"] for p in app.canvas.polygons) == sorted(
        ["floor", "left", "middle", "right", "ceiling"])
    corner = app.session.annotation(0).extra["box_corners"][0]
    app.canvas.dispatch({"event": "vertex_move", "from": corner,
                         "to": [corner[0] - 5, corner[1] - 5]})
    assert np.allclose(app.session.annotation(0).extra["box_corners"][0],
                       [corner[0] - 5, corner[1] - 5])


def test_tags_flags_and_user_classes(app):
    app.tags.value = ["corridor"]
    assert app.session.annotation(0).tags == ["corridor"]
    app.done.value = True
    assert app.session.flags(0)["done"]
    app.new_class.value = "window"
    app.add_class_btn.click()
    assert "window" in app.canvas.classes and app.canvas.current_class == "window"
    app.new_tag.value = "lab"
    app.add_tag_btn.click()
    assert "lab" in app.tags.allowed_tags


def test_import_button_adds_labels_of_another_file(app, tmp_path):
    from workbench.annotation import Annotation, Box
    from workbench.datasets import write_coco
    other = tmp_path / "other.json"
    write_coco([Annotation("frame_000002.png", 160, 120, boxes=[Box(1, 2, 30, 40, "door")])],
               other)
    app.import_btn.click()
    assert "type a label file" in app.status.value
    app.import_spec.value = f"coco:{other}"
    app.import_btn.click()
    assert "imported labels into 1 frames" in app.status.value
    assert app.session.boxes(2)[0].xywh == (1, 2, 30, 40)


def test_skipped_files_are_listed_in_the_status(tmp_path):
    from workbench.imageio import write_image
    d = tmp_path / "imgs"
    d.mkdir()
    write_image(d / "a.png", np.zeros((10, 12, 3), np.uint8))
    (d / "b.txt").write_text("x")
    a = Labeler(d, tmp_path / "s.json")
    try:
        assert "skipped 1 file(s): b.txt" in a.status.value
    finally:
        a.close()


def test_rerunning_the_cell_replaces_the_earlier_labeler_of_the_file(app):
    again = Labeler([np.zeros((120, 160, 3), np.uint8)] * 4, app.session.path)
    try:
        assert app.session.closed and not again.session.closed
        again.canvas.dispatch({"event": "box_add", "box": {"x": 1, "y": 1, "w": 9, "h": 9}})
        assert len(again.session.boxes(0)) == 1
    finally:
        again.close()


def test_a_labeler_on_a_file_another_session_holds_is_told(tmp_path):
    frames = [np.zeros((20, 20, 3), np.uint8)]
    with LabelSession(tmp_path / "s.json", frames):
        with pytest.raises(WorkbenchError, match="already open"):
            Labeler(frames, tmp_path / "s.json")


def test_canvas_image_is_a_data_url():
    c = LabelCanvas()
    c.set_image(np.zeros((7, 9, 3), np.uint8))
    assert (c.image_width, c.image_height) == (9, 7)
    assert c.image_src.startswith("data:image/jpeg;base64,")
    big = np.zeros((300, 500, 3), np.uint8)
    c.set_image(big, max_side_px=100)
    assert (c.image_width, c.image_height) == (500, 300)  # coordinates stay in frame pixels
    import base64

    import cv2
    data = base64.b64decode(c.image_src.split(",", 1)[1])
    assert cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).shape[:2] == (60, 100)
    with pytest.raises(WorkbenchError, match="fmt must be"):
        encode_image(np.zeros((2, 2, 3), np.uint8), fmt="gif")


def test_prefill_with_the_real_layout_recovery_when_its_model_is_installed(tmp_path):
    from pathlib import Path

    import workbench.layout as layout_pkg
    from workbench.datasets import load

    model = Path(layout_pkg.__path__[0]) / "models" / "default.npz"
    if not model.is_file():
        pytest.skip(f"the layout model {model} is not built yet (workbench train-layout)")
    rooms = load("synth:rooms?n=1&seed=0&width=320&height=240")
    with LabelSession(tmp_path / "s.json", rooms) as s:
        lay = prefill_layout(s, 0)
        assert len(lay.polygons) >= 2 and s.vp_image(0) is not None
        corners = s.annotation(0).extra.get("box_corners")
        if corners is not None:
            c = corners[0]
            assert drag_corner(s, 0, tuple(c), (c[0] - 3, c[1] - 3))
