"""LSUN layout geometry: face polygons from type + key points and back (all 11 types)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from workbench.annotation import FACE_CODES, Annotation, LayoutAnnotation
from workbench.datasets.lsun import (
    LSUN_N_POINTS,
    LSUN_TYPE_FACES,
    _type_lines,
    load_lsun,
    lsun_face_polygons,
    lsun_type_and_keypoints,
    write_lsun_json,
)
from workbench.errors import WorkbenchError

W, H = 320, 240
X, Y = W - 1.0, H - 1.0
#: Hand-made key points (0-based) of each type, in the toolkit's order.
BASE = {
    0: [[100, 70], [0, 20], [100, 170], [0, 225], [220, 165], [X, 230], [220, 75], [X, 15]],
    1: [[100, 150], [110, 0], [0, 210], [220, 145], [215, 0], [X, 200]],
    2: [[100, 90], [0, 40], [110, Y], [220, 95], [X, 45], [215, Y]],
    3: [[200, 80], [0, 30], [205, Y], [X, 40]],
    4: [[200, 160], [0, 210], [195, 0], [X, 200]],
    5: [[200, 70], [0, 30], [X, 40], [205, 170], [0, 215], [X, 205]],
    6: [[0, 60], [X, 70], [0, 180], [X, 170]],
    7: [[90, 0], [85, Y], [230, 0], [235, Y]],
    8: [[0, 90], [X, 80]],
    9: [[0, 150], [X, 160]],
    10: [[150, 0], [160, Y]],
}
#: (x, y) -> face the pixel must have, worked out by hand from BASE.
PROBES = {
    0: {(5, 120): "left", (160, 5): "ceiling", (160, 235): "floor", (160, 120): "middle",
        (314, 120): "right"},
    1: {(5, 100): "left", (160, 80): "middle", (160, 230): "floor", (314, 100): "right"},
    2: {(5, 150): "left", (160, 20): "ceiling", (160, 150): "middle", (314, 150): "right"},
    3: {(100, 150): "middle", (100, 5): "ceiling", (300, 150): "right"},
    4: {(100, 100): "middle", (100, 235): "floor", (300, 100): "right"},
    5: {(100, 120): "middle", (100, 5): "ceiling", (100, 235): "floor", (300, 120): "right"},
    6: {(160, 20): "ceiling", (160, 120): "middle", (160, 230): "floor"},
    7: {(20, 120): "left", (160, 120): "middle", (300, 120): "right"},
    8: {(160, 20): "ceiling", (160, 200): "middle"},
    9: {(160, 20): "middle", (160, 200): "floor"},
    10: {(20, 120): "middle", (300, 120): "right"},
}
#: The toolkit's ``type(k).lines`` (RoomLayoutTypes.m), as unordered pairs.
TOOLKIT_LINES = {
    0: [(1, 2), (3, 4), (5, 6), (7, 8), (1, 3), (3, 5), (5, 7), (7, 1)],
    1: [(1, 2), (1, 3), (1, 4), (4, 5), (4, 6)], 2: [(1, 2), (1, 3), (1, 4), (4, 5), (4, 6)],
    3: [(1, 2), (1, 3), (1, 4)], 4: [(1, 2), (1, 3), (1, 4)],
    5: [(1, 2), (1, 3), (1, 4), (4, 5), (4, 6)], 6: [(1, 2), (3, 4)], 7: [(1, 2), (3, 4)],
    8: [(1, 2)], 9: [(1, 2)], 10: [(1, 2)],
}


def _layout(t, pts):
    return LayoutAnnotation(polygons=lsun_face_polygons(t, np.asarray(pts, float), W, H),
                            corners=pts, room_type=t)


@pytest.mark.parametrize("t", range(11))
def test_boundary_lines_are_the_toolkits(t):
    got = {frozenset((i + 1, j + 1)) for i, j, _, _ in _type_lines(t)}
    assert got == {frozenset(p) for p in TOOLKIT_LINES[t]}
    assert LSUN_N_POINTS[t] == len(BASE[t])


@pytest.mark.parametrize("t", range(11))
def test_faces_lie_where_the_type_says_and_cover_the_image(t):
    lay = _layout(t, BASE[t])
    assert sorted(lay.polygons) == sorted(LSUN_TYPE_FACES[t])
    for poly in lay.polygons.values():  # clipped to the image
        assert poly.min() >= 0 and (poly[:, 0] <= X).all() and (poly[:, 1] <= Y).all()
    fm = lay.face_map(W, H)
    assert (fm > 0).all()
    for (x, y), face in PROBES[t].items():
        assert fm[y, x] == FACE_CODES[face], (t, x, y, face)


@pytest.mark.parametrize("t", range(11))
def test_partition_matches_the_toolkit_segmentation(t):
    """getSegmentation.m: draw the lines, label 4-connected components; each component
    must be one of our faces (the toolkit's components carry no names)."""
    pts = np.clip(np.round(np.array(BASE[t])), 0, [X, Y]).astype(int)
    lines = np.zeros((H, W), np.uint8)
    for i, j in TOOLKIT_LINES[t]:
        cv2.line(lines, tuple(pts[i - 1]), tuple(pts[j - 1]), 1, 1)
    comp, n = ndimage.label(lines == 0)
    assert n == len(LSUN_TYPE_FACES[t])
    fm = _layout(t, BASE[t]).face_map(W, H)
    labels = set()
    for k in range(1, n + 1):
        vals = np.bincount(fm[comp == k], minlength=6)
        assert vals.max() / vals.sum() > 0.99
        labels.add(int(vals.argmax()))
    assert len(labels) == n


_INNER = {t: {k for i, j, _, _ in _type_lines(t) for k in (i, j)
              if sum(k in (a, b) for a, b, _, _ in _type_lines(t)) >= 2} for t in range(11)}


def _perturbed(t, moves):
    """BASE[t] with room corners moved and border points slid along their border."""
    pts = np.array(BASE[t], float)
    for k, (dx, dy) in enumerate(moves[:len(pts)]):
        if k in _INNER[t]:
            pts[k] += (dx, dy)
        elif pts[k, 0] in (0.0, X):
            pts[k, 1] = np.clip(pts[k, 1] + dy, 0, Y)
        else:
            pts[k, 0] = np.clip(pts[k, 0] + dx, 0, X)
    return pts


@settings(max_examples=40, deadline=None)
@given(t=st.integers(0, 10),
       moves=st.lists(st.tuples(st.floats(-12, 12), st.floats(-12, 12)), min_size=8,
                      max_size=8))
def test_round_trip_type_and_keypoints(t, moves):
    pts = _perturbed(t, moves)
    lay = _layout(t, pts)
    t2, p2 = lsun_type_and_keypoints(LayoutAnnotation(polygons=lay.polygons), W, H)
    assert t2 == t
    assert np.allclose(p2, pts, atol=1e-6)
    fm, fm2 = lay.face_map(W, H), _layout(t2, p2).face_map(W, H)
    assert (fm > 0).all() and np.mean(fm == fm2) > 0.999


def test_walls_are_renamed_left_to_right():
    """Two walls called left and middle (renderer naming) are LSUN's middle and right."""
    sq = np.array([[0, 0], [X, 0], [X, Y], [0, Y]])
    polys = {"left": sq * [0.5, 1], "middle": sq * [0.5, 1] + [X / 2, 0]}
    t, p = lsun_type_and_keypoints(LayoutAnnotation(polygons=polys), W, H)
    assert t == 10 and np.allclose(p, [[X / 2, 0], [X / 2, Y]])


def test_renderer_clip_convention_is_accepted():
    """Polygons clipped to [0, W] x [0, H] (the renderer) give the same key points."""
    polys = {"floor": [[0, 150], [W, 150], [W, H], [0, H]],
             "middle": [[0, 0], [W, 0], [W, 150], [0, 150]]}
    t, p = lsun_type_and_keypoints(LayoutAnnotation(polygons=polys), W, H)
    assert t == 9 and np.allclose(p, [[0, 150], [X, 150]])


def test_no_lsun_type_is_an_error():
    sq = np.array([[0, 0], [X, 0], [X, Y], [0, Y]])
    with pytest.raises(WorkbenchError, match="no wall face"):
        lsun_type_and_keypoints(LayoutAnnotation(polygons={"floor": sq}), W, H)
    with pytest.raises(WorkbenchError, match=r"type 3 needs 4 finite key points, got 2"):
        lsun_face_polygons(3, np.zeros((2, 2)), W, H)
    with pytest.raises(WorkbenchError, match="must be 0..10"):
        lsun_face_polygons(11, np.zeros((2, 2)), W, H)


def test_loader_derives_faces_and_writer_round_trips(tmp_path):
    pts1 = (np.array(BASE[0]) + 1).tolist()  # the toolkit's 1-based pixels
    doc = {"format": "lsun-room-layout", "images": [
        {"image": "a", "scene": "bedroom", "type": 0, "point": pts1, "resolution": [H, W]}]}
    (tmp_path / "v.json").write_text(json.dumps(doc))
    a = load_lsun(tmp_path / "v.json").annotation(0)
    assert np.allclose(a.layout.corners, BASE[0]) and sorted(a.layout.polygons) == sorted(
        LSUN_TYPE_FACES[0])
    assert a.layout.face_map(W, H)[120, 5] == FACE_CODES["left"]
    b = load_lsun(write_lsun_json([a], tmp_path / "w.json")).annotation(0)
    assert b.layout.room_type == 0 and np.allclose(b.layout.corners, BASE[0])
    # from polygons alone (no type, no corners): the type and key points are inferred
    bare = Annotation("r.png", W, H, layout=LayoutAnnotation(polygons=a.layout.polygons))
    c = load_lsun(write_lsun_json([bare], tmp_path / "x.json")).annotation(0)
    assert c.layout.room_type == 0 and np.allclose(c.layout.corners, BASE[0], atol=1e-3)


def test_writer_warns_on_layouts_without_type(tmp_path):
    sq = np.array([[0, 0], [X, 0], [X, Y], [0, Y]])
    a = Annotation("f.png", W, H, layout=LayoutAnnotation(polygons={"floor": sq}))
    with pytest.warns(UserWarning, match="f.png: .*no wall face"):
        p = write_lsun_json([a], tmp_path / "y.json")
    assert json.loads(p.read_text())["images"][0]["type"] is None


def test_loader_rejects_a_wrong_key_point_count(tmp_path):
    (tmp_path / "v.json").write_text(json.dumps([{"image": "a", "type": 5, "point": [[1, 2]],
                                                  "resolution": [H, W]}]))
    with pytest.raises(WorkbenchError, match=r"v.json: record 0 \(a\): layout type 5 needs 6"):
        load_lsun(tmp_path / "v.json")


def test_renderer_layouts_become_lsun_records():
    """Box-room renderings: the inferred type is the renderer's and the LSUN faces
    rebuilt from the inferred key points agree with the rendered polygons' face map."""
    import math

    from workbench.metrics.layout import lsun_pixel_error
    from workbench.scene import Camera, FloorPlan
    from workbench.scene.render import render

    w, h = 160, 120
    rng = np.random.default_rng(0)
    plan = FloorPlan.box_room(6.0, 5.0)
    types = set()
    for _ in range(12):
        cam = Camera.from_fov(w, h, 60.0, position=(rng.uniform(1, 5), rng.uniform(1, 4),
                                                    rng.uniform(0.5, 2.2)),
                              yaw=rng.uniform(-math.pi, math.pi), pitch=rng.uniform(-0.4, 0.4),
                              roll=rng.uniform(-0.1, 0.1))
        lay = render(plan, cam, rng=0, shade=False).layout
        t, p = lsun_type_and_keypoints(lay, w, h)
        assert t == lay.room_type
        rebuilt = LayoutAnnotation(polygons=lsun_face_polygons(t, p, w, h)).face_map(w, h)
        own = LayoutAnnotation(polygons=lay.polygons).face_map(w, h)
        assert lsun_pixel_error(rebuilt, own).error < 0.01
        types.add(t)
    assert len(types) >= 4
