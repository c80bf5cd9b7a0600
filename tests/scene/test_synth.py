"""Synthetic presets: determinism, independence of n, visibility selection, bad options."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.annotation import Sample
from workbench.datasets.synth import CLASSES, PRESETS, load
from workbench.errors import WorkbenchError

SMALL = dict(width=96, height=72)


@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_renders_samples_with_ground_truth(preset):
    ds = load(preset, n=2, seed=0, **SMALL)
    s = ds[1]
    assert isinstance(s, Sample) and s.image.shape == (72, 96, 3) and s.image.dtype == np.uint8
    a = s.annotation
    assert (a.width, a.height) == (96, 72) and a.layout is not None
    assert a.layout.label_map is not None and a.layout.label_map.shape == (72, 96)
    assert {b.label for b in a.boxes} <= set(CLASSES)
    assert set(s.extras) == {"depth", "wall_id", "instance_id", "faces"}
    assert "synthetic" in a.tags and a.extra["preset"] == preset


def test_sample_i_does_not_depend_on_n_and_is_deterministic():
    a = load("doors", n=2, seed=4, **SMALL)[1]
    b = load("doors", n=5, seed=4, **SMALL)[1]
    assert a.image.tobytes() == b.image.tobytes()
    assert a.annotation.boxes == b.annotation.boxes
    c = load("doors", n=5, seed=5, **SMALL)[1]
    assert a.image.tobytes() != c.image.tobytes()


def test_cheap_annotation_matches_the_full_sample():
    ds = load("rooms", n=3, seed=2, **SMALL)
    light = ds.annotation(2)
    full = ds[2].annotation
    assert light.boxes == full.boxes
    assert light.layout.fields is None and full.layout.fields is not None
    assert light.layout.polygons.keys() == full.layout.polygons.keys()
    for k in light.layout.polygons:
        np.testing.assert_array_equal(light.layout.polygons[k], full.layout.polygons[k])


def test_doors_visibility_full_and_partial_select_the_aimed_door():
    full = load("doors", n=3, seed=0, visibility="full", width=160, height=120)
    part = load("doors", n=3, seed=0, visibility="partial", width=160, height=120)
    for i in range(3):
        tf = full.annotation(i).extra["target"]
        tp = part.annotation(i).extra["target"]
        assert tf["accepted"] and not tf["partial"] and tf["visible_fraction"] >= 0.99
        assert tp["accepted"] and tp["partial"]
        # in the "full" set, partially visible objects are ignore regions
        assert all(b.ignore == b.partial for b in full.annotation(i).boxes)
        assert not any(b.ignore for b in part.annotation(i).boxes)


def test_partial_doors_include_occluded_ones_not_only_truncated():
    ds = load("doors", n=10, seed=0, visibility="partial", width=160, height=120)
    truncated = []
    for i in range(10):
        a = ds.annotation(i)
        t = a.extra["target"]
        box = next(b for b in a.boxes if b.label == "door" and b.extra["index"] == t["index"])
        assert t["accepted"] and box.partial
        truncated.append(box.extra["truncated"])
    assert any(truncated) and not all(truncated)


def test_plates_signs_crop_gives_square_crops_around_the_target():
    ds = load("plates-signs", n=2, seed=1, crop=64, width=160, height=120)
    s = ds[0]
    assert s.image.shape == (64, 64, 3)
    t = s.annotation.extra["target"]
    assert t["label"] in ("text", "sign")
    assert any(b.label == t["label"] for b in s.annotation.boxes)


def _aimed_labels(aim: str, n: int = 24) -> list[str]:
    ds = load("plates-signs", n=n, seed=3, width=64, height=48, aim=aim)
    return [ds.annotation(i).extra["target"]["label"] for i in range(n)]


def test_plates_signs_aim_chooses_the_class_the_camera_is_aimed_at():
    any_, balanced = _aimed_labels("any"), _aimed_labels("balanced")
    signs, texts = _aimed_labels("sign"), _aimed_labels("text")
    assert set(texts) == {"text"}
    # a plan without a sign falls back to a plate; the others are all aimed at a sign
    assert signs.count("sign") > len(signs) / 2
    assert any_.count("sign") < balanced.count("sign") < signs.count("sign")
    # each scene aimed at a sign under `any` has a sign, so `sign` aims at one there too
    assert all(s == "sign" for a, s in zip(any_, signs, strict=True) if a == "sign")


def test_plates_signs_default_aim_is_any_and_keeps_the_scenes():
    a = load("plates-signs", n=2, seed=3, width=64, height=48)
    b = load("plates-signs", n=2, seed=3, width=64, height=48, aim="any")
    assert a.name == b.name and "aim" not in a.name
    assert a.annotation(1).boxes == b.annotation(1).boxes
    c = load("plates-signs", n=2, seed=3, width=64, height=48, aim="balanced")
    assert c.name.endswith("&aim=balanced")


def test_corridor_frames_of_a_sequence_walk_along_one_corridor():
    ds = load("corridor", n=6, seed=0, frames_per_sequence=3, step_m=0.5, **SMALL)
    cams = [ds.annotation(i).extra["camera"]["position"] for i in range(6)]
    seqs = [ds.annotation(i).extra["sequence"] for i in range(6)]
    assert seqs == [0, 0, 0, 1, 1, 1]
    steps = [abs(cams[i + 1][0] - cams[i][0]) for i in (0, 1, 3, 4)]
    np.testing.assert_allclose(steps, 0.5, atol=1e-3)
    assert all(c[2] == pytest.approx(0.47) for c in cams)


def test_string_options_from_spec_strings_are_converted():
    ds = load("plates-signs", n=1, crop="48", **SMALL)
    assert ds.options["crop"] == 48
    assert ds.name.startswith("synth:plates-signs?n=1&seed=0")


@pytest.mark.parametrize("kw, match", [
    (dict(preset="door"), "did you mean 'doors'"),
    (dict(preset="doors", n=0), "`n` must be an integer >= 1"),
    (dict(preset="doors", visiblity="full"), "did you mean 'visibility'"),
    (dict(preset="doors", visibility="most"), "visibility must be one of"),
    (dict(preset="plates-signs", crop=500), "crop must be 0"),
    (dict(preset="plates-signs", aim="signs"), "aim must be one of .* did you mean 'sign'"),
    (dict(preset="rooms", max_clutter="many"), "must be a int"),
    (dict(preset="rooms", seed=-1), "seed"),
    (dict(preset="rooms", realism="photo"), "realism"),
])
def test_bad_presets_and_options_raise(kw, match):
    kw = {"n": 2, **kw}
    with pytest.raises(WorkbenchError, match=match):
        load(kw.pop("preset"), **{**SMALL, **kw})


def test_index_out_of_range():
    ds = load("rooms", n=2, **SMALL)
    with pytest.raises(IndexError):
        ds.annotation(2)
