"""``workbench synth`` writes images + COCO JSON that load back with boxes and layout."""

from __future__ import annotations

import json

import pytest

from workbench.cli import main
from workbench.errors import WorkbenchError


def test_synth_writes_images_and_coco_with_layout(tmp_path, capsys):
    out = tmp_path / "rooms"
    rc = main(["synth", "--preset", "rooms", "--n", "3", "--seed", "1", "--out", str(out),
               "--width", "96", "--height", "72", "--no-progress"])
    assert rc == 0
    assert sorted(p.name for p in (out / "images").iterdir()) == [
        "rooms_000000.jpg", "rooms_000001.jpg", "rooms_000002.jpg"]
    doc = json.loads((out / "annotations.json").read_text())
    assert [c["name"] for c in doc["categories"]] == ["door", "text", "sign"]
    assert all("layout" in im and im["layout"]["polygons"] for im in doc["images"])
    from workbench.datasets.coco import load_coco

    ds = load_coco(out / "annotations.json")
    assert len(ds) == 3 and ds[0].image.shape == (72, 96, 3)
    assert "floor" in ds.annotation(0).layout.polygons


def test_synth_same_seed_gives_identical_files(tmp_path):
    args = ["synth", "--preset", "doors", "--n", "2", "--seed", "3", "--width", "96",
            "--height", "72", "--no-progress", "--format", "png"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    for name in ("doors_000000.png", "doors_000001.png"):
        assert (tmp_path / "a" / "images" / name).read_bytes() == \
            (tmp_path / "b" / "images" / name).read_bytes()
    assert (tmp_path / "a" / "annotations.json").read_text() == \
        (tmp_path / "b" / "annotations.json").read_text()


def test_synth_bad_option_exits_with_status_2(tmp_path, capsys):
    rc = main(["synth", "--preset", "doors", "--n", "1", "--out", str(tmp_path),
               "--option", "visiblity=full"])
    assert rc == 2
    assert "did you mean 'visibility'" in capsys.readouterr().err
    assert main(["synth", "--preset", "doors", "--n", "1", "--out", str(tmp_path),
                 "--option", "novalue"]) == 2


def test_spec_string_reaches_the_preset():
    spec = pytest.importorskip("workbench.datasets.spec")
    ds = spec.load("synth:plates-signs?n=2&seed=1&crop=48&width=96&height=72")
    assert len(ds) == 2 and ds[0].image.shape == (48, 48, 3)
    with pytest.raises(WorkbenchError, match="did you mean"):
        spec.load("synth:door?n=2")
