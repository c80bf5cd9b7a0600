"""Spec strings: parsing, sniffing bare paths, options and their errors."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.annotation import Annotation, Box
from workbench.datasets.coco import write_coco
from workbench.datasets.spec import SCHEMES, load, parse_classes, parse_spec, sniff
from workbench.errors import WorkbenchError
from workbench.imageio import write_image


def test_parse_spec_splits_scheme_location_and_options():
    s = parse_spec("synth:doors?n=900&seed=3&partial=0.5")
    assert (s.scheme, s.location, s.options) == ("synth", "doors",
                                                 {"n": "900", "seed": "3", "partial": "0.5"})


def test_unknown_scheme_lists_schemes_and_suggests():
    with pytest.raises(WorkbenchError,
                       match=r"unknown data set scheme 'yoloo'.*did you mean 'yolo'"):
        parse_spec("yoloo:/x")


def test_empty_spec_is_rejected():
    with pytest.raises(WorkbenchError, match="non-empty"):
        parse_spec("  ")


def test_scheme_without_location_is_rejected():
    with pytest.raises(WorkbenchError, match="names no location"):
        parse_spec("coco:")


def test_parse_classes_list_and_mapping():
    assert parse_classes("door,handle") == ["door", "handle"]
    assert parse_classes("Exit_sign:sign") == {"Exit_sign": "sign"}


def test_yolo_spec_with_class_mapping_merges_classes(tiny_yolo):
    ds = load(f"yolo:{tiny_yolo}?classes=door,cabinet+door:door")
    assert ds.class_counts() == {"door": 2}
    assert ds.name.startswith("yolo:")


def test_unknown_option_suggests_the_right_one(tiny_yolo):
    with pytest.raises(WorkbenchError, match="unknown option 'clases'.*did you mean 'classes'"):
        load(f"yolo:{tiny_yolo}?clases=door")


def test_limit_takes_the_first_samples(tmp_path):
    write_image(tmp_path / "a.png", np.zeros((4, 4, 3), np.uint8))
    write_image(tmp_path / "b.png", np.zeros((4, 4, 3), np.uint8))
    assert len(load(f"folder:{tmp_path}?limit=1")) == 1
    with pytest.raises(WorkbenchError, match="'limit' must be an integer"):
        load(f"folder:{tmp_path}?limit=x")


@pytest.mark.parametrize("make, scheme", [
    (lambda p: (p / "labels").mkdir() or (p / "images").mkdir() or p, "yolo"),
    (lambda p: write_coco([Annotation("a.png", 4, 4)], p / "g.json"), "coco"),
    (lambda p: (p / "b.csv").write_text("x") and p / "b.csv", "csv"),
    (lambda p: write_image(p / "i.png", np.zeros((2, 2, 3), np.uint8)) and p, "folder"),
])
def test_bare_paths_are_sniffed(tmp_path, make, scheme):
    target = make(tmp_path)
    assert sniff(str(target)) == scheme


def test_bare_coco_path_loads(tmp_path):
    a = Annotation("a.png", 4, 4, boxes=[Box(0, 0, 2, 2, "door")])
    p = write_coco([a], tmp_path / "g.json")
    assert load(str(p)).classes == ["door"]


def test_coco_folder_uses_its_annotations_json(tmp_path):
    write_coco([Annotation("a.png", 4, 4)], tmp_path / "annotations.json")
    assert len(load(f"coco:{tmp_path}")) == 1


def test_missing_bare_path_is_named(tmp_path):
    with pytest.raises(WorkbenchError, match="nothing: no such file or folder"):
        load(str(tmp_path / "nothing"))


def test_unknown_file_type_asks_for_a_scheme(tmp_path):
    (tmp_path / "x.bin").write_bytes(b"1")
    with pytest.raises(WorkbenchError, match="cannot tell the format"):
        load(str(tmp_path / "x.bin"))


def test_strict_option_must_be_boolean(tiny_yolo):
    with pytest.raises(WorkbenchError, match="'strict' must be 0 or 1"):
        load(f"yolo:{tiny_yolo}?strict=maybe")


def test_every_scheme_is_documented_in_the_module():
    import workbench.datasets.spec as spec

    for s in SCHEMES:
        assert f"``{s}:" in spec.__doc__


def test_synth_spec_calls_the_renderer_presets():
    pytest.importorskip("workbench.datasets.synth")
    ds = load("synth:doors?n=2&seed=1")
    assert len(ds) == 2 and ds.annotation(0).width > 0


def test_real_specs(shared_data):
    root = shared_data("doordetect").parent
    assert len(load(f"yolo:{root / 'doordetect'}?classes=door")) == 138
    assert load(f"csv:{root / 'exitsigns' / 'boxes.csv'}?classes=Exit_sign:sign").classes == \
        ["sign"]
    assert sniff(str(root / "hedau")) == "hedau" and sniff(str(root / "yorkurban")) == "yorkurban"
