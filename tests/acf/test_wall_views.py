"""Wall views (``AcfOptions.wall_views``): the image re-projected to face each oblique wall."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from workbench.acf import AcfOptions, load_detector
from workbench.acf.detect import Detector
from workbench.acf.options import options_from_dict
from workbench.acf.prior import image_lines
from workbench.acf.wall_views import boxes_to_image, map_points, wall_views, warp_view
from workbench.annotation import Box
from workbench.cli import main
from workbench.datasets import load
from workbench.errors import WorkbenchError
from workbench.imageio import write_image

W, H = 320, 240


def _camera(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """World -> camera rotation of a camera turned by ``yaw`` about the vertical, then pitched."""
    a, b = np.radians(yaw_deg), np.radians(pitch_deg)
    yaw = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
    pitch = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return pitch @ yaw


def _project(points: np.ndarray, rot: np.ndarray, focal: float) -> np.ndarray:
    cam = points @ rot.T
    return np.c_[focal * cam[:, 0] / cam[:, 2] + W / 2, focal * cam[:, 1] / cam[:, 2] + H / 2]


def _corridor_conf() -> np.ndarray:
    conf = np.zeros((H, W, 6), np.float32)
    conf[:, : W // 3, 1] = 1  # left wall
    conf[:, W // 3: 2 * W // 3, 2] = 1  # middle
    conf[:, 2 * W // 3:, 3] = 1  # right wall
    return conf


@settings(max_examples=40, deadline=None)
@given(yaw=st.floats(-25, 25), pitch=st.floats(-8, 8), focal=st.floats(200, 500),
       z0=st.floats(2.5, 6.0))
def test_a_door_on_a_side_wall_is_an_upright_rectangle_of_its_true_shape_in_the_view(
        yaw, pitch, focal, z0):
    # world: x right (lateral), y down, z along the corridor; the left wall is x = -1.5
    rot = _camera(yaw, pitch)
    directions = np.stack([rot @ [0, 1, 0], rot @ [1, 0, 0], rot @ [0, 0, 1]])
    door = np.array([[-1.5, -1.0, z0], [-1.5, -1.0, z0 + 0.9], [-1.5, 1.0, z0 + 0.9],
                     [-1.5, 1.0, z0]])  # 0.9 m wide, 2 m high, on the wall
    views = {v.face: v for v in wall_views(directions, focal, np.array([W / 2, H / 2]),
                                           _corridor_conf())}
    # a wall seen within 72 degrees of edge-on from every pixel gets no view
    assume("left" in views)
    left = views["left"]
    p, w = map_points(_project(door, rot, focal), left.H)
    assert (w > 0).all()
    # the wall is fronto-parallel in the view: the door's sides are vertical, its lintel
    # and sill horizontal, and its width over height is the true 0.9 / 2.0
    width, height = abs(p[1, 0] - p[0, 0]), abs(p[3, 1] - p[0, 1])
    np.testing.assert_allclose([p[0, 0], p[1, 1], p[2, 1]], [p[3, 0], p[0, 1], p[3, 1]],
                               atol=1e-6 * max(width, height))
    np.testing.assert_allclose(p[1, 0], p[2, 0], atol=1e-6 * width)
    assert width / height == pytest.approx(0.45, rel=1e-6)
    # and the view's box maps back to the image box of the door's corners
    view_box = np.array([[p[:, 0].min(), p[:, 1].min(), width, height]])
    img_pts = _project(door, rot, focal)
    back, ok = boxes_to_image(view_box, left, (10**4, 10**4))  # no clipping
    lo = img_pts.min(0)
    if (lo >= 0).all():
        assert ok[0]
        np.testing.assert_allclose(back[0], [*lo, *(img_pts.max(0) - lo)], rtol=1e-6, atol=1e-6)


def test_a_wall_seen_from_the_front_gets_no_view_and_a_small_wall_none_either():
    directions = np.eye(3)[[1, 0, 2]]  # vertical, lateral, depth = the camera's own axes
    conf = np.zeros((H, W, 6), np.float32)
    conf[..., 2] = 1  # only the middle wall, which the camera faces
    assert wall_views(directions, 300.0, np.array([W / 2, H / 2]), conf) == []
    conf[:, :10, 1], conf[:, :10, 2] = 1, 0  # a sliver of left wall: 3 % of the image
    assert wall_views(directions, 300.0, np.array([W / 2, H / 2]), conf) == []
    # a middle wall seen at 40 degrees does get a view
    turned = np.stack([_camera(40, 0) @ v for v in ([0, 1, 0], [1, 0, 0], [0, 0, 1])])
    conf[:, :10, 1], conf[:, :10, 2] = 0, 1
    (view,) = wall_views(turned, 300.0, np.array([W / 2, H / 2]), conf)
    assert view.face == "middle" and view.turn_deg == pytest.approx(40, abs=1e-6)


def test_warp_view_warps_any_number_of_channels_and_leaves_unseen_pixels_zero():
    directions = np.eye(3)[[1, 0, 2]]
    (view,) = [v for v in wall_views(directions, 300.0, np.array([W / 2, H / 2]),
                                     _corridor_conf()) if v.face == "left"]
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    stack = np.stack([1 + k + xx / W + yy / H for k in range(6)], axis=2)  # never 0 inside
    out = warp_view(stack, view)
    assert out.shape == (view.size[1], view.size[0], 6)
    # OpenCV warps at most four channels at once; inside the image the groups agree with
    # one channel at a time (at the image's edge, where pixels blend with the zeros
    # beyond, its interpolation differs a little between channel counts)
    one = warp_view(stack[..., 5], view)
    inside = (out[..., 0] >= 1) & (one >= 6)
    assert inside.mean() > 0.05
    # (and at a few dozen pixels inside, OpenCV's fixed-point paths differ by up to 0.1)
    assert np.mean(np.abs(out[..., 5] - one)[inside] < 2e-3) > 0.99
    assert np.abs(out[..., 5] - one)[inside].max() < 0.2
    assert np.mean(np.abs(out[..., 5] - out[..., 0] - 5)[inside] < 2e-3) > 0.99
    seen = out[..., 0] > 0
    assert 0.05 < seen.mean() < 1.0  # the view shows the wall and some of what is beside it
    img = warp_view((stack[..., :3] * 100).astype(np.uint8), view)
    assert img.dtype == np.uint8 and img.shape[2] == 3


def test_image_lines_give_the_vanishing_points_of_a_rendered_corridor():
    img = load("synth:doors?n=1&seed=3&width=320&height=240")[0].image
    lines = image_lines(img)
    assert lines.directions is not None and lines.focal > 0
    np.testing.assert_allclose(np.linalg.norm(lines.directions, axis=1), 1, atol=1e-9)
    flat = image_lines(np.full((120, 160, 3), 128, np.uint8))
    assert flat.directions is None and not (flat.membership >= 0).any()


@pytest.fixture(scope="module")
def corridor():
    """A rendered corridor, the shipped prior-mode detector and the image's face confidences."""
    from workbench.acf.prior import recover_confidences

    img = load("synth:doors?n=1&seed=3&width=320&height=240")[0].image
    return img, load_detector(), recover_confidences(img)


def test_view_detections_are_mapped_back_into_the_image(corridor, monkeypatch):
    img, det, conf = corridor
    lines = image_lines(img)
    views = wall_views(lines.directions, lines.focal, lines.principal_point, conf)
    assert views, "the rendered corridor shows a wall obliquely"
    # every view "finds" one box in its middle: the result is that box, mapped back
    sizes = []

    def one_box(self, pyr, *, conf=None, min_score=None, stretched=None):
        w, h = pyr.image_size[1], pyr.image_size[0]
        sizes.append((w, h))
        return [Box(w / 4, h / 4, w / 2, h / 2, label="door", score=0.7,
                    extra={"acf_score": 1.0, "acf_model": 0})]

    monkeypatch.setattr(Detector, "detect_pyramid", one_box)
    got = det.detect_wall_views(img, conf)
    assert sizes == [(v.size[0], v.size[1]) for v in views]
    assert [b.extra["acf_view"] for b in got] == [v.face for v in views]
    for b, v in zip(got, views, strict=True):
        want, ok = boxes_to_image(np.array([[v.size[0] / 4, v.size[1] / 4, v.size[0] / 2,
                                             v.size[1] / 2]]), v, img.shape[:2])
        assert ok[0]
        np.testing.assert_allclose(b.xywh, want[0])
        assert 0 <= b.x and b.x + b.w <= W + 1e-9 and 0 <= b.y and b.y + b.h <= H + 1e-9


def test_wall_views_pool_with_the_image_detections_by_nms(corridor, monkeypatch):
    img, det, conf = corridor
    base = [Box(10, 10, 40, 80, label="door", score=0.6), Box(200, 20, 30, 60, label="door",
                                                               score=0.9)]
    view = [Box(12, 12, 40, 80, label="door", score=0.8, extra={"acf_view": "left"}),
            Box(100, 100, 20, 20, label="sign", score=0.3, extra={"acf_view": "left"})]
    monkeypatch.setattr(Detector, "detect_pyramid",
                        lambda self, pyr, conf=None, min_score=None, stretched=None: list(base))
    monkeypatch.setattr(Detector, "detect_wall_views", lambda self, image, conf: list(view))
    on = det.with_options(wall_views=True)
    got = on.detect(img, layout=conf)
    # the view's door suppresses the image's weaker one beside it; classes kept apart
    assert [(b.label, b.score) for b in got] == [("door", 0.9), ("door", 0.8), ("sign", 0.3)]
    assert [b.score for b in on.detect(img, layout=conf, min_score=0.5)] == [0.9, 0.8]
    assert det.detect(img, layout=conf) == base  # off: the image only


def test_the_shipped_model_detects_with_wall_views_from_the_command_line(corridor, tmp_path,
                                                                         capsys):
    img, det, _ = corridor
    write_image(tmp_path / "a.png", img)
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "o"),
                 "--min-confidence", "0", "--wall-views"]) == 0
    got = json.loads((tmp_path / "o" / "a.json").read_text())["detections"]
    want = det.with_options(wall_views=True).detect(img)
    assert [d["bbox"] for d in got] == [[round(v, 2) for v in b.xywh] for b in want]
    assert main(["detect", "--model", "fast", str(tmp_path / "a.png"), "--out",
                 str(tmp_path / "x"), "--wall-views"]) == 2
    assert "--wall-views needs a model of the prior mode" in capsys.readouterr().err


def test_a_raw_model_ignores_wall_views_and_old_files_load_without_them(corridor):
    img, _, _ = corridor
    fast = load_detector("fast")
    assert replace(fast, options=replace(fast.options, wall_views=True)).detect(img) == \
        fast.detect(img)
    data = AcfOptions().to_dict()
    data.pop("wall_views")
    assert options_from_dict(data).wall_views is False
    with pytest.raises(WorkbenchError, match="wall_views must be true or false"):
        AcfOptions(wall_views=1)


def test_wall_view_classes_detect_only_those_classes_in_the_views(corridor, monkeypatch):
    img, det, conf = corridor
    seen = []

    def classes_scanned(self, pyr, *, conf=None, min_score=None, stretched=None):
        seen.append(tuple(self.classes))
        return [Box(5, 5, 20, 20, label=c, score=0.5) for c in self.classes]

    monkeypatch.setattr(Detector, "detect_pyramid", classes_scanned)
    texts = det.with_options(wall_views=True, wall_view_classes=["text"])
    assert texts.options.wall_view_classes == ("text",)
    got = texts.detect_wall_views(img, conf)
    assert got and {b.label for b in got} == {"text"} and set(seen) == {("text",)}
    seen.clear()
    every = det.with_options(wall_views=True).detect_wall_views(img, conf)
    assert set(seen) == {tuple(det.classes)} and {b.label for b in every} == set(det.classes)
    with pytest.raises(WorkbenchError, match="wall_view_classes names chair"):
        det.with_options(wall_views=True, wall_view_classes=("chair",)).detect_wall_views(img,
                                                                                        conf)
    with pytest.raises(WorkbenchError, match="non-empty list of class names"):
        AcfOptions(wall_view_classes=())
    data = AcfOptions(wall_views=True, wall_view_classes=("text", "sign")).to_dict()
    assert options_from_dict(data).wall_view_classes == ("text", "sign")
    data.pop("wall_view_classes")  # files from before the option: every class
    assert options_from_dict(data).wall_view_classes is None


def test_wall_views_of_some_classes_from_the_command_line(corridor, tmp_path, capsys):
    img, det, _ = corridor
    write_image(tmp_path / "a.png", img)
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "o"),
                 "--min-confidence", "0", "--wall-views", "--wall-view-classes",
                 "text,sign"]) == 0
    got = json.loads((tmp_path / "o" / "a.json").read_text())["detections"]
    want = det.with_options(wall_views=True, wall_view_classes=("text", "sign")).detect(img)
    assert [d["bbox"] for d in got] == [[round(v, 2) for v in b.xywh] for b in want]
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "x"),
                 "--wall-views", "--wall-view-classes", "chair"]) == 2
    assert "--wall-view-classes must name classes of the model" in capsys.readouterr().err
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "x"),
                 "--wall-view-classes", "text"]) == 2
    assert "--wall-view-classes needs --wall-views" in capsys.readouterr().err
