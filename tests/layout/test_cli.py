import json

import numpy as np
import pytest

from workbench.cli import main
from workbench.imageio import write_image
from workbench.layout.model_io import load_model, save_model


@pytest.fixture
def model_path(room_model, tmp_path):
    return save_model(room_model, tmp_path / "model.npz")


def test_layout_command_writes_json_and_overlay(model_path, room_samples, tmp_path):
    img = tmp_path / "room.png"
    write_image(img, room_samples[6][1])
    out = tmp_path / "out"
    assert main(["layout", str(img), "--model", str(model_path), "--out", str(out)]) == 0
    doc = json.loads((out / "room.layout.json").read_text())
    assert doc["found"] and "middle" in doc["faces"] and len(doc["vp"]) == 3
    assert (out / "room.overlay.png").stat().st_size > 0


def test_layout_command_reports_a_missing_image(model_path, tmp_path, capsys):
    rc = main(["layout", str(tmp_path / "nope.jpg"), "--model", str(model_path), "--out",
               str(tmp_path)])
    assert rc == 2
    assert "nope.jpg" in capsys.readouterr().err


def test_train_layout_on_synthetic_rooms(tmp_path):
    out = tmp_path / "m.npz"
    rc = main(["train-layout", "--data", "synth:rooms?n=3&realism=fast", "--out", str(out)])
    assert rc == 0
    m = load_model(out)
    assert m.meta["data"] == ["synth:rooms?n=3&realism=fast"]
    assert "train-layout" in m.meta["command"]


def test_evaluate_layout_json_on_hedau(model_path, hedau_root, capsys):
    rc = main(["evaluate-layout", "--data", f"hedau:{hedau_root}", "--model", str(model_path),
               "--limit", "2", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_images"] == 2 and len(doc["per_image"]) == 2
    assert 0.0 <= doc["hedau_pixel_error"] <= 1.0
    assert np.isfinite(doc["corner_error"])
