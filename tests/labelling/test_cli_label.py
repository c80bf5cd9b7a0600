"""``workbench label info`` and ``workbench label export``."""

from __future__ import annotations

import numpy as np

from labelling.session import LabelSession
from workbench.cli import main
from workbench.datasets import load_coco
from workbench.imageio import write_image


def _session(tmp_path):
    d = tmp_path / "imgs"
    d.mkdir()
    for i in range(3):
        write_image(d / f"im{i}.png", np.full((30, 40, 3), 60 * i, np.uint8))
    p = tmp_path / "labels.json"
    with LabelSession(p, d) as s:
        s.add_box(0, 1, 2, 10, 12, "door")
        s.add_box(1, 3, 3, 8, 8, "sign")
        s.set_propagated({2: [s.boxes(1)[0]]})
    return p, d


def test_info_lists_boxes_per_class(tmp_path, capsys):
    p, _ = _session(tmp_path)
    assert main(["label", "info", str(p)]) == 0
    out = capsys.readouterr().out
    assert "frames: 3 (with boxes 3" in out and "boxes: 3 (1 propagated" in out
    assert "door: 1" in out and "sign: 2" in out


def test_export_finds_the_stored_source(tmp_path, capsys):
    p, _ = _session(tmp_path)
    assert main(["label", "export", str(p), "--out", str(tmp_path / "train")]) == 0
    ds = load_coco(tmp_path / "train" / "annotations.json")
    assert len(ds) == 2 and ds[1].image.shape == (30, 40, 3)
    assert "train-detector --data coco:" in capsys.readouterr().out


def test_export_with_propagated_and_all_frames(tmp_path):
    p, d = _session(tmp_path)
    assert main(["label", "export", str(p), "--out", str(tmp_path / "t"), "--source", str(d),
                 "--include-propagated", "--all-frames"]) == 0
    assert sum(len(a.boxes) for a in load_coco(tmp_path / "t" / "annotations.json")
               .annotations()) == 3


def test_export_of_a_missing_session_is_a_user_error(tmp_path, capsys):
    assert main(["label", "export", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 2
    assert "session file not found" in capsys.readouterr().err


def test_export_of_in_memory_frames_needs_a_source(tmp_path, capsys):
    p = tmp_path / "mem.json"
    with LabelSession(p, [np.zeros((10, 10, 3), np.uint8)]) as s:
        s.add_box(0, 1, 1, 5, 5, "door")
    assert main(["label", "export", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "give --source" in capsys.readouterr().err


def test_exported_training_data_trains_with_the_detector_cli(tmp_path):
    from workbench.datasets import load

    doors = load("synth:corridor?n=4&seed=0&width=160&height=120")
    p = tmp_path / "labels.json"
    with LabelSession(p, doors) as s:
        for i in range(len(doors)):
            for b in doors.annotation(i).boxes:
                if not b.ignore and min(b.w, b.h) >= 2:
                    s.add_box(i, *b.xywh, b.label, partial=b.partial)
        out = s.export(tmp_path / "train")
    model = tmp_path / "door_model"
    assert main(["train-detector", "--data", f"coco:{out}", "--classes", "door",
                 "--n-weak", "4,8", "--n-neg", "50", "--n-shapes", "1", "--jobs", "1",
                 "--no-progress", "--out", str(model)]) == 0
    assert any(tmp_path.glob("door_model*.npz"))
