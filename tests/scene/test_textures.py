"""Procedural textures and decoration images."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import WorkbenchError
from workbench.scene.plan import MATERIALS, SIGN_KINDS, Door, Sign, TextPlate
from workbench.scene.textures import (
    FRAME_M,
    door_image,
    material_texture,
    periodic_noise,
    plate_image,
    sign_image,
)


def test_periodic_noise_tiles_without_a_seam():
    n = periodic_noise(np.random.default_rng(0), 128, 2.0)
    inner = np.abs(np.diff(n, axis=1)).mean()
    seam = np.abs(n[:, 0] - n[:, -1]).mean()
    assert seam < 2.0 * inner
    inner_y = np.abs(np.diff(n, axis=0)).mean()
    assert np.abs(n[0] - n[-1]).mean() < 2.0 * inner_y


@pytest.mark.parametrize("material", MATERIALS)
def test_material_patterns_have_mean_about_one(material):
    t = material_texture(material, np.random.default_rng(1), size=64)
    assert t.rgb.shape == (64, 64, 3) and t.rgb.dtype == np.float32
    assert 0.75 < float(t.rgb.mean()) < 1.25
    assert t.tile_m > 0


def test_unknown_material_raises():
    with pytest.raises(WorkbenchError, match="unknown material 'marble'"):
        material_texture("marble", np.random.default_rng(0))


def test_material_texture_is_deterministic():
    a = material_texture("wood", np.random.default_rng(5), size=32).rgb
    b = material_texture("wood", np.random.default_rng(5), size=32).rgb
    np.testing.assert_array_equal(a, b)


def test_door_image_has_frame_and_leaf_sizes():
    rgba, (x0, y0, x1, y1) = door_image(Door(0, 1.0, width_m=0.9, height_m=2.0),
                                        np.random.default_rng(0), px_per_m=100)
    fw = round(FRAME_M * 100)
    assert rgba.shape == (200 + fw, 90 + 2 * fw, 4)
    assert (x1 - x0, y1 - y0) == (90, 200)
    assert rgba.dtype == np.uint8 and np.all(rgba[..., 3] == 255)


@pytest.mark.parametrize("style", ["panel", "flush", "glass", "double"])
def test_door_styles_differ(style):
    rng = np.random.default_rng(0)
    flush, _ = door_image(Door(0, 1.0, style="flush", handle="knob"), rng, px_per_m=60)
    img, _ = door_image(Door(0, 1.0, style=style, handle="knob"), np.random.default_rng(0),
                        px_per_m=60)
    if style != "flush":
        assert np.abs(img.astype(int) - flush.astype(int)).mean() > 1.0


def test_plate_shows_its_text_in_the_text_colour():
    img = plate_image(TextPlate(0, 1.0, "B-214", color=(0, 0, 255), text_color=(255, 255, 0)),
                      px_per_m=600)
    rgb = img[..., :3].astype(int)
    yellow = (rgb[..., 0] > 200) & (rgb[..., 1] > 200) & (rgb[..., 2] < 60)
    blank = plate_image(TextPlate(0, 1.0, " ", color=(0, 0, 255), text_color=(255, 255, 0)))
    blank_yellow = (blank[..., 0] > 200) & (blank[..., 1] > 200) & (blank[..., 2] < 60)
    assert yellow.sum() > blank_yellow.sum() + 200


def test_arrow_signs_are_rotations_of_each_other():
    imgs = {k: sign_image(Sign(0, 1.0, kind=k), px_per_m=400)[..., :3].astype(int)
            for k in SIGN_KINDS if k.startswith("arrow")}
    right = imgs["arrow-right"]
    assert np.abs(np.fliplr(right) - imgs["arrow-left"]).mean() < 3.0
    assert np.abs(np.rot90(right, 1) - imgs["arrow-up"]).mean() < 3.0
    assert np.abs(right - imgs["arrow-left"]).mean() > 10.0


def test_every_sign_kind_draws_a_symbol():
    for kind in SIGN_KINDS:
        img = sign_image(Sign(0, 1.0, kind=kind, color=(0, 0, 0), symbol_color=(255, 255, 255)))
        assert (img[..., 0] > 128).mean() > 0.05, kind


def test_unknown_sign_kind_raises():
    with pytest.raises(WorkbenchError, match="unknown sign kind"):
        sign_image(Sign(0, 1.0, kind="stop"))
