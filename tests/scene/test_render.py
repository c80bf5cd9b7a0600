"""Renderer: face labels, layout, depth, boxes with visibility, determinism, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import FACE_CODES, LayoutAnnotation, Sample
from workbench.errors import WorkbenchError
from workbench.scene import Camera, Clutter, Door, FloorPlan, Opening, Sign, TextPlate
from workbench.scene.render import INSTANCE_BASE, Renderer, RenderOptions, render

W, H = 160, 120


def room(**kw) -> FloorPlan:
    """4 x 3 m box room; walls 0 south, 1 east, 2 north, 3 west (left side inside)."""
    plan = FloorPlan.box_room(4.0, 3.0)
    for k, v in kw.items():
        setattr(plan, k, v)
    return plan


def cam(x=0.5, y=1.5, z=1.3, yaw=0.0, pitch=0.0, roll=0.0, hfov=60.0, w=W, h=H) -> Camera:
    return Camera.from_fov(w, h, hfov, position=(x, y, z), yaw=yaw, pitch=pitch, roll=roll)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.logical_and(a, b).sum() / max(np.logical_or(a, b).sum(), 1))


def test_box_room_from_its_centre_has_floor_at_the_bottom_and_ceiling_at_the_top():
    out = render(FloorPlan.box_room(8.0, 6.0), cam(4.0, 3.0, yaw=0.3), rng=0, realism="fast")
    assert np.all(out.faces[-1] == FACE_CODES["floor"])
    assert np.all(out.faces[0] == FACE_CODES["ceiling"])
    assert out.image.shape == (H, W, 3) and out.image.dtype == np.uint8


def test_hedau_wall_labels_follow_the_view_direction():
    out = render(room(), cam(0.5, 1.5), rng=0, realism="fast", shade=False)
    mid = H // 2
    # looking east: the east wall (1) ahead is middle, north wall (2) on the left is left
    assert out.wall_id[mid, W // 2] == 1 and out.faces[mid, W // 2] == FACE_CODES["middle"]
    assert out.wall_id[mid, 0] == 2 and out.faces[mid, 0] == FACE_CODES["left"]
    assert out.wall_id[mid, W - 1] == 0 and out.faces[mid, W - 1] == FACE_CODES["right"]
    # turned round (looking west) the west wall is middle and the south wall is left
    back = render(room(), cam(3.5, 1.5, yaw=math.pi), rng=0, shade=False)
    assert back.wall_id[mid, W // 2] == 3 and back.faces[mid, W // 2] == FACE_CODES["middle"]
    assert back.wall_id[mid, 0] == 0 and back.faces[mid, 0] == FACE_CODES["left"]


def test_depth_of_the_wall_ahead_is_its_distance():
    out = render(room(), cam(0.5, 1.5), rng=0, shade=False)
    # pixel centres straddle the optical axis; the wall is a plane at x = 4, so z = 3.5 m
    assert out.depth[H // 2, W // 2] == pytest.approx(3.5, abs=1e-4)
    assert out.depth.dtype == np.float32 and np.all(out.depth > 0)


@pytest.mark.parametrize("pose", [dict(), dict(yaw=0.5, pitch=-0.2), dict(yaw=-0.7, roll=0.05),
                                  dict(x=2.0, y=1.0, yaw=2.5, pitch=0.25, z=2.0)])
def test_empty_room_faces_agree_with_the_layout(pose):
    out = render(room(), cam(**pose), rng=0, shade=False)
    lay = out.layout
    for name in ("floor", "left", "middle", "right", "ceiling"):
        code = FACE_CODES[name]
        seen = out.faces == code
        if seen.sum() == 0:
            continue
        assert iou(seen, lay.fields == code) > 0.99, name


@pytest.mark.parametrize("pose", [dict(), dict(yaw=0.5, pitch=-0.2), dict(yaw=-0.7, roll=0.05)])
def test_layout_polygons_rasterise_to_the_rendered_faces(pose):
    out = render(room(), cam(**pose, w=320, h=240), rng=0, shade=False)
    poly_map = LayoutAnnotation(polygons=out.layout.polygons).face_map(320, 240)
    for name, code in FACE_CODES.items():
        seen = out.faces == code
        if seen.sum() > 2000:  # thin faces are dominated by boundary pixels
            assert iou(seen, poly_map == code) > 0.9, name


def test_layout_ignores_clutter_but_the_label_map_shows_it():
    plan = room(clutter=[Clutter((3.0, 1.5), (0.6, 1.0, 0.9))])
    out = render(plan, cam(0.5, 1.5), rng=0, shade=False)
    obj = out.faces == FACE_CODES["object"]
    assert obj.sum() > 100
    assert not np.any(out.layout.fields == FACE_CODES["object"])
    assert set(np.unique(out.layout.fields[obj])) <= {FACE_CODES["floor"], FACE_CODES["middle"]}
    assert np.all(out.instance_id[obj] == INSTANCE_BASE["clutter"])


def test_layout_corners_and_vanishing_points():
    out = render(room(), cam(0.5, 1.5), rng=0, shade=False)
    lay = out.layout
    # the two far corners of the east wall at floor and ceiling height are in front
    assert len(lay.corners) == 4  # the four corners at x = 0 are behind the camera
    np.testing.assert_allclose(lay.vp[0], [0.0, -1.0, 0.0], atol=1e-12)   # vertical first
    np.testing.assert_allclose(lay.vp[1], [0.0, 0.0, 1.0], atol=1e-12)    # the view axis
    assert lay.focal == pytest.approx(out.camera.fx)


def test_corridor_layout_is_the_corridor_segment():
    from workbench.scene._generators import random_corridor

    plan = random_corridor(np.random.default_rng(3))
    L, Wd = plan.walls[0].length_m, plan.walls[1].length_m
    c = Camera.michigan(1.0, Wd / 2, 0.0, width=W, height=H)
    out = render(plan, c, rng=0, shade=False)
    assert set(out.layout.polygons) >= {"floor", "left", "middle", "right", "ceiling"}
    # the far end wall of the corridor is the middle face of the layout
    box = plan.rooms[0].polygon
    assert box[1] == (L, 0.0)
    assert out.layout.fields[H // 2, W // 2] == FACE_CODES["middle"]


def door_room(**door_kw) -> FloorPlan:
    return room(doors=[Door(1, 1.5, **door_kw)])


def test_door_fully_in_view_has_visible_fraction_one():
    out = render(door_room(), cam(0.5, 1.5), rng=0, shade=False)
    (box,) = out.boxes
    assert box.label == "door" and not box.partial and box.visible_fraction == 1.0
    assert box.extra["instance_id"] == INSTANCE_BASE["door"]
    # the box is the projection of the door and its frame
    uv, _ = out.camera.project([[4.0, 1.5 + 0.51, 0.0], [4.0, 1.5 - 0.51, 2.11]])
    assert box.x == pytest.approx(uv[0, 0], abs=0.05)
    assert box.x + box.w == pytest.approx(uv[1, 0], abs=0.05)
    assert box.y == pytest.approx(uv[1, 1], abs=0.05)


def test_door_cut_by_the_image_border_is_partial():
    out = render(door_room(), cam(0.5, 1.5, yaw=math.radians(25)), rng=0, shade=False)
    (box,) = out.boxes
    assert box.partial and box.extra["truncated"]
    assert 0.2 < box.visible_fraction < 0.9
    assert box.x + box.w == pytest.approx(W)


def test_occlusion_by_clutter_reduces_the_visible_fraction():
    plan = door_room()
    plan.clutter.append(Clutter((2.5, 1.5), (0.3, 0.4, 1.0)))
    out = render(plan, cam(0.5, 1.5), rng=0, shade=False)
    (box,) = out.boxes
    assert box.partial and not box.extra["truncated"]
    assert 0.6 < box.visible_fraction < 0.95
    vx, vy, vw, vh = box.extra["visible_box"]
    assert vw <= box.w + 1 and vh <= box.h + 1


def test_plates_and_signs_get_text_and_sign_boxes():
    plan = room(plates=[TextPlate(1, 0.6, "B-214")],
                signs=[Sign(1, 2.4, kind="exit", elevation_m=1.6)])
    out = render(plan, cam(0.5, 1.5), rng=0, shade=False)
    assert sorted(b.label for b in out.boxes) == ["sign", "text"]
    text = next(b for b in out.boxes if b.label == "text")
    assert text.extra["text"] == "B-214" and text.visible_fraction == 1.0
    # the plate is left of the image centre's right half: offset 0.6 m from a = (4, 0)
    assert text.x + text.w / 2 > W / 2


def test_open_door_leaf_is_an_object_of_the_door_and_the_doorway_shows_beyond():
    plan = door_room(state="open", handle_side="right")
    plan.walls.extend([])  # nothing behind: rays through the doorway meet the background
    out = render(plan, cam(0.5, 1.5), rng=0, shade=False)
    code = INSTANCE_BASE["door"]
    leaf = (out.instance_id == code) & (out.faces == FACE_CODES["object"])
    assert leaf.sum() > 20
    (box,) = out.boxes
    assert box.extra["state"] == "open" and box.visible_fraction > 0.95


def test_open_door_whose_frame_is_out_of_view_still_has_a_box_around_its_leaf():
    # beside the east wall, looking north: the leaf swung into the room is in view,
    # its frame in the wall is not. The door must still be an object of the image
    # (truncated), not background (before the fix it had no box at all)
    plan = door_room(state="open", handle_side="right")
    out = render(plan, cam(3.0, 0.3, yaw=math.radians(90)), rng=0, shade=False)
    code = INSTANCE_BASE["door"]
    seen = out.instance_id == code
    assert (seen & (out.faces == FACE_CODES["object"])).sum() > 1000
    assert not (seen & (out.faces != FACE_CODES["object"])).any()   # no frame pixel
    (box,) = out.boxes
    assert box.extra["truncated"] and box.partial and 0 < box.visible_fraction < 0.5
    ys, xs = np.nonzero(seen)
    assert box.x <= xs.min() + 0.5 and box.x + box.w >= xs.max() + 0.5
    assert box.y <= ys.min() + 0.5 and box.y + box.h >= ys.max() + 0.5


@settings(max_examples=25, deadline=None)
@given(x=st.floats(0.3, 3.7), y=st.floats(0.3, 2.7), yaw=st.floats(-math.pi, math.pi),
       state=st.sampled_from(["ajar", "open"]), double=st.booleans())
def test_every_door_seen_by_enough_pixels_has_a_box_holding_them(x, y, yaw, state, double):
    plan = room(doors=[Door(1, 1.5, state=state, style="double" if double else "panel",
                            width_m=1.4 if double else 0.9), Door(2, 2.0, state=state)])
    out = render(plan, cam(x, y, 1.2, yaw, w=96, h=72), rng=0, shade=False)
    boxes = {b.extra["instance_id"]: b for b in out.boxes}
    for j in range(2):
        code = INSTANCE_BASE["door"] + j
        ys, xs = np.nonzero(out.instance_id == code)
        if len(xs) < RenderOptions().min_visible_px:
            continue
        b = boxes[code]   # every door seen by enough pixels has its box, around
        # the centres of its pixels (the box is the projection; a pixel is a square)
        assert b.x <= xs.min() + 0.5 and b.x + b.w >= xs.max() + 0.5
        assert b.y <= ys.min() + 0.5 and b.y + b.h >= ys.max() + 0.5


def test_opening_lets_rays_through_the_wall():
    plan = room(openings=[Opening(1, 1.5, width_m=1.0, height_m=2.0)])
    out = render(plan, cam(0.5, 1.5), rng=0, shade=False)
    assert out.wall_id[H // 2 + 10, W // 2] != 1          # through the gap
    assert out.wall_id[5, W // 2] in (1, -1)              # lintel above (or ceiling)


def test_same_seed_gives_the_same_bytes_and_another_seed_does_not():
    plan = room(doors=[Door(1, 1.5, style="glass")], plates=[TextPlate(1, 0.6, "Lab 3")],
                clutter=[Clutter((3.0, 0.5))])
    a = render(plan, cam(0.5, 1.5), rng=7)
    b = render(plan, cam(0.5, 1.5), rng=7)
    c = render(plan, cam(0.5, 1.5), rng=8)
    assert a.image.tobytes() == b.image.tobytes()
    assert a.image.tobytes() != c.image.tobytes()
    assert a.boxes == b.boxes


def test_ground_truth_does_not_depend_on_shading():
    plan = door_room()
    r = Renderer(plan, rng=0)
    a = r.render(cam(0.6, 1.2, yaw=0.2), shade=True, rng=1)
    b = r.render(cam(0.6, 1.2, yaw=0.2), shade=False)
    assert b.image is None
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.depth, b.depth)
    assert a.boxes == b.boxes


def test_realism_levels_differ_and_full_adds_noise():
    plan = room()
    fast = render(plan, cam(), rng=0, realism="fast").image.astype(int)
    full = render(plan, cam(), rng=0, realism="full").image.astype(int)
    assert np.abs(fast - full).mean() > 1.0


def test_to_sample_carries_dense_ground_truth():
    out = render(door_room(), cam(), rng=0)
    s = out.to_sample("x.png")
    assert isinstance(s, Sample) and s.annotation.file_name == "x.png"
    assert set(s.extras) == {"depth", "wall_id", "instance_id", "faces"}
    assert s.annotation.layout.label_map is out.faces
    assert out.annotation(dense=False).layout.fields is None


@pytest.mark.parametrize("camera, match", [
    (cam(0.02, 1.5), "inside wall 3"),
    (cam(2.0, 1.5, z=2.7), "between the floor"),
    (cam(2.0, 1.5, z=-0.1), "between the floor"),
    (cam(3.0, 1.5, z=0.5), "inside clutter box 0"),
])
def test_bad_camera_positions_raise(camera, match):
    plan = room(clutter=[Clutter((3.0, 1.5), (0.6, 0.6, 0.8))])
    with pytest.raises(WorkbenchError, match=match):
        render(plan, camera, shade=False)


def test_bad_arguments_raise():
    with pytest.raises(WorkbenchError, match="Camera"):
        render(room(), "camera")  # type: ignore[arg-type]
    with pytest.raises(WorkbenchError, match="FloorPlan"):
        Renderer({"walls": []})  # type: ignore[arg-type]
    with pytest.raises(WorkbenchError, match="realism"):
        render(room(), cam(), realism="photo")
    with pytest.raises(WorkbenchError, match="min_visible_px"):
        RenderOptions(min_visible_px=0)


def test_shade_finishes_a_ground_truth_rendering_with_the_same_bytes():
    plan = door_room()
    r = Renderer(plan, rng=3)
    c = cam(0.6, 1.2, yaw=0.2)
    direct = r.render(c, rng=5)
    finished = r.shade(r.render(c, shade=False), rng=5)
    assert direct.image.tobytes() == finished.image.tobytes()
    with pytest.raises(WorkbenchError, match="shade=False"):
        r.shade(direct)
    with pytest.raises(WorkbenchError, match="this renderer"):
        Renderer(plan, rng=3).shade(r.render(c, shade=False))


@settings(max_examples=25, deadline=None)
@given(x=st.floats(0.2, 3.8), y=st.floats(0.2, 2.8), z=st.floats(0.2, 2.4),
       yaw=st.floats(-math.pi, math.pi), pitch=st.floats(-1.0, 1.0),
       roll=st.floats(-0.3, 0.3))
def test_empty_room_faces_equal_the_layout_from_any_pose(x, y, z, yaw, pitch, roll):
    out = render(room(), cam(x, y, z, yaw, pitch, roll, w=64, h=48), rng=0, shade=False)
    assert np.all((out.faces >= 1) & (out.faces <= 5))       # every ray meets the box
    assert np.mean(out.faces == out.layout.fields) > 0.99
    assert np.all(out.depth > 0)


@settings(max_examples=25, deadline=None)
@given(x=st.floats(0.3, 3.0), y=st.floats(0.3, 2.7), yaw=st.floats(-math.pi, math.pi),
       state=st.sampled_from(["closed", "ajar", "open"]))
def test_visible_fractions_are_fractions(x, y, yaw, state):
    plan = room(doors=[Door(1, 1.5, state=state), Door(2, 2.0, state=state)],
                plates=[TextPlate(1, 0.5, "A1")], clutter=[Clutter((3.4, 1.0), (0.4, 0.4, 1.2))])
    out = render(plan, cam(x, y, 1.2, yaw, w=96, h=72), rng=0, shade=False)
    for b in out.boxes:
        assert 0.0 < b.visible_fraction <= 1.0
        assert b.partial == (b.visible_fraction < 0.99 or b.extra["truncated"])
        assert 0 <= b.x and b.x + b.w <= 96 + 1e-9 and 0 <= b.y and b.y + b.h <= 72 + 1e-9


def test_door_halved_by_the_image_border_has_visible_fraction_one_half():
    # the right border of a 60 degree view turned 30 degrees left passes through the
    # door's centre line, so half of its surface is in view
    out = render(door_room(), cam(0.5, 1.5, yaw=math.radians(30)), rng=0, shade=False)
    (box,) = out.boxes
    assert box.visible_fraction == pytest.approx(0.5, abs=0.01)
    assert box.partial and box.extra["truncated"]


@pytest.mark.parametrize("pose, expected", [
    (dict(x=0.3, y=1.5, z=1.3, hfov=100.0), 0),               # four corners of the far wall
    (dict(x=0.3, y=1.5, z=1.3, pitch=-0.5, hfov=60.0), 1),    # looking down: no ceiling
    (dict(x=0.3, y=1.5, z=1.3, pitch=0.5, hfov=60.0), 2),     # looking up: no floor
    (dict(x=0.3, y=1.5, z=1.3, hfov=30.0, w=60, h=160), 6),  # tall view of the far wall
    (dict(x=2.0, y=1.5, z=1.3, yaw=math.radians(38), hfov=40.0, w=60, h=160), 5),  # corner
    (dict(x=2.0, y=1.5, z=1.3, yaw=math.radians(38), hfov=40.0), 10),  # corner, no floor
])
def test_lsun_room_type_of_rendered_views(pose, expected):
    out = render(room(), cam(**{"w": 160, "h": 120, **pose}), rng=0, shade=False)
    assert out.layout.room_type == expected
