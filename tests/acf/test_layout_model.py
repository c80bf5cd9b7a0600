"""A detector's own layout model: trained with it, kept in its file, used at detection."""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
import pytest

import workbench.layout as layout_pkg
from workbench import WorkbenchError
from workbench.acf import Detector, layout_cache, load_detector, train_detector
from workbench.acf.prior import _CACHE, recover_confidences
from workbench.cli import main
from workbench.layout.model_io import (
    load_model,
    model_arrays,
    model_fingerprint,
    model_from_arrays,
    model_metadata,
    save_model,
)


@pytest.fixture(scope="module")
def own_model():
    """The shipped layout model with its scorer changed: another model, loadable."""
    m = load_model()
    scorer = dataclasses.replace(m.scorer, weights=m.scorer.weights * 0.5)
    return dataclasses.replace(m, scorer=scorer, meta={**m.meta, "data": ["synth:rooms?n=3"]})


@pytest.fixture
def fake_recover(monkeypatch):
    """``workbench.layout.recover`` replaced: records its model, returns a wall label map."""
    calls: list = []

    def recover(image, *, model=None, **kw):
        calls.append(model)
        lm = np.full(image.shape[:2], 3, np.uint8)  # middle wall
        lm[: image.shape[0] // 10] = 5  # a ceiling band
        return lm

    monkeypatch.setattr(layout_pkg, "recover", recover)
    layout_cache.set_directory(None)
    _CACHE.clear()
    yield calls
    _CACHE.clear()


def test_arrays_round_trip_and_fingerprint(own_model):
    shipped = load_model()
    arrays = model_arrays(own_model, "layout_")
    assert all(k.startswith("layout_") for k in arrays)
    back = model_from_arrays(arrays, model_metadata(own_model), prefix="layout_")
    assert model_fingerprint(back) == model_fingerprint(own_model)
    np.testing.assert_array_equal(back.scorer.weights, own_model.scorer.weights)
    assert back.options == own_model.options
    # the arrays and options count, the provenance does not
    assert model_fingerprint(own_model) != model_fingerprint(shipped)
    assert model_fingerprint(dataclasses.replace(shipped, meta={})) == model_fingerprint(shipped)


def test_missing_arrays_and_newer_versions_are_named(own_model, tmp_path):
    arrays = model_arrays(own_model)
    arrays.pop("scorer_weights")
    with pytest.raises(WorkbenchError, match="corrupt layout model") as e:
        model_from_arrays(arrays, model_metadata(own_model), path=tmp_path / "m.npz")
    assert "m.npz" in str(e.value)
    meta = {**model_metadata(own_model), "format_version": 99}
    with pytest.raises(WorkbenchError, match="newer than this workbench"):
        model_from_arrays(model_arrays(own_model), meta)


def test_save_and_load_model_still_round_trip(own_model, tmp_path):
    p = save_model(own_model, tmp_path / "own.npz")
    assert model_fingerprint(load_model(p)) == model_fingerprint(own_model)
    p.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(WorkbenchError, match="corrupt layout model"):
        load_model(p)


def test_cache_keys_follow_the_model(own_model):
    img = np.zeros((12, 16, 3), np.uint8)
    assert layout_cache.key(img) == layout_cache.key(img, None)  # the old keys
    assert layout_cache.key(img, own_model) != layout_cache.key(img)
    same = model_from_arrays(model_arrays(own_model), model_metadata(own_model))
    assert layout_cache.key(img, same) == layout_cache.key(img, own_model)


def test_recover_confidences_uses_the_given_model(fake_recover, own_model, tmp_path):
    img = np.random.default_rng(0).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    layout_cache.set_directory(tmp_path / "layouts")
    try:
        a = recover_confidences(img, model=own_model)
        b = recover_confidences(img)
        assert fake_recover == [own_model, None]  # two models: two recoveries, two entries
        np.testing.assert_array_equal(a, b)  # the fake answers the same for both
        _CACHE.clear()
        recover_confidences(img, model=own_model)  # from the disk cache, under its key
        assert len(fake_recover) == 2
        assert len(list((tmp_path / "layouts").rglob("*.npz"))) == 2
    finally:
        layout_cache.set_directory(None)


def test_training_and_detection_use_the_detectors_layout_model(
        fake_recover, own_model, toy_with_layouts, fast_options, tmp_path):
    det = train_detector(toy_with_layouts, classes=["door"], options=fast_options,
                         prior="prior", progress=False, rng=0, n_jobs=1,
                         layout_model=own_model)
    assert det.layout_model is own_model
    assert fake_recover and all(m is own_model for m in fake_recover)
    prov = det.metadata["layout_model"]
    assert prov["source"] == "own" and prov["data"] == ["synth:rooms?n=3"]
    assert prov["fingerprint"] == model_fingerprint(own_model)

    loaded = load_detector(det.save(tmp_path / "own"))
    assert model_fingerprint(loaded.layout_model) == model_fingerprint(own_model)
    fake_recover.clear()
    _CACHE.clear()
    img = toy_with_layouts.image(0)
    boxes, again = det.detect(img), loaded.detect(img)
    assert [b.xywh for b in boxes] == [b.xywh for b in again]
    assert len(fake_recover) == 1  # the loaded model's layout is the same cache entry
    assert model_fingerprint(fake_recover[0]) == model_fingerprint(own_model)
    # with_options keeps it
    assert det.with_options(casc_thr=-2.0).layout_model is own_model


def test_shipped_layout_model_is_recorded_and_not_saved(fake_recover, toy_with_layouts,
                                                        fast_options, tmp_path):
    det = train_detector(toy_with_layouts, classes=["door"], options=fast_options,
                         prior="overlay", progress=False, rng=0, n_jobs=1)
    assert det.layout_model is None and fake_recover == [None] * len(toy_with_layouts)
    assert det.metadata["layout_model"] == {"source": "shipped",
                                            "fingerprint": layout_cache.model_fingerprint()}
    path = det.save(tmp_path / "shipped")
    with np.load(path) as z:
        assert not any(k.startswith("layout_") for k in z.files)
    assert "layout_model" not in json.loads(path.with_suffix(".json").read_text())
    assert load_detector(path).layout_model is None


def test_a_raw_detector_takes_no_layout_model(own_model, toy_with_layouts, fast_options,
                                              toy_detector):
    with pytest.raises(WorkbenchError, match="prior='raw' sees no layout"):
        train_detector(toy_with_layouts, classes=["door"], options=fast_options,
                       progress=False, layout_model=own_model)
    with pytest.raises(WorkbenchError, match="a raw detector sees no layout"):
        dataclasses.replace(toy_detector, layout_model=own_model)
    with pytest.raises(WorkbenchError, match="must be a LayoutModel"):
        Detector(toy_detector.classes, toy_detector.models, toy_detector.options, "prior",
                 layout_model="model.npz")


def _save_with_layout(detector, own_model, tmp_path):
    """A prior-mode copy of a toy detector holding ``own_model``, saved."""
    det = dataclasses.replace(detector, prior="overlay", layout_model=own_model)
    return det.save(tmp_path / "det")


def test_a_damaged_embedded_layout_model_names_the_file(toy_detector, own_model, tmp_path):
    path = _save_with_layout(toy_detector, own_model, tmp_path)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "layout_scorer_weights"}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    with pytest.raises(WorkbenchError, match="corrupt layout model") as e:
        load_detector(path)
    assert str(path) in str(e.value)

    path = _save_with_layout(toy_detector, own_model, tmp_path)
    jp = path.with_suffix(".json")
    meta = json.loads(jp.read_text())
    del meta["layout_model"]
    jp.write_text(json.dumps(meta))
    with pytest.raises(WorkbenchError, match="no 'layout_model' entry"):
        load_detector(path)


def test_train_detector_cli_layout_model(fake_recover, own_model, tmp_path, capsys):
    lm = save_model(own_model, tmp_path / "rooms.npz")
    data = "synth:doors?n=3&seed=0&width=160&height=120&visibility=full"
    out = tmp_path / "det"
    assert main(["train-detector", "--data", data, "--classes", "door", "--prior", "prior",
                 "--layout-model", str(lm), "--n-weak", "8,16", "--n-neg", "200",
                 "--n-jitter", "0", "--casc-recall", "none", "--no-box-regression",
                 "--no-progress", "--out", str(out)]) == 0
    det = load_detector(str(out) + ".npz")
    assert model_fingerprint(det.layout_model) == model_fingerprint(own_model)
    assert f" --layout-model {lm}" in det.metadata["command"]
    assert fake_recover and all(m is not None for m in fake_recover)
    capsys.readouterr()
    assert main(["evaluate-detector", "--model", str(out) + ".npz", "--data",
                 "synth:doors?n=2&seed=1000&width=160&height=120&visibility=full",
                 "--json"]) == 0
    said = json.loads(capsys.readouterr().out)["layout_model"]
    assert said["source"] == "own" and said["fingerprint"] == model_fingerprint(own_model)
    assert main(["train-detector", "--data", data, "--classes", "door", "--layout-model",
                 str(lm), "--out", str(tmp_path / "raw")]) == 2
    assert "--layout-model needs --prior overlay or prior" in capsys.readouterr().err
    missing = tmp_path / "none.npz"
    assert main(["train-detector", "--data", data, "--classes", "door", "--prior", "prior",
                 "--layout-model", str(missing), "--out", str(tmp_path / "x")]) == 2
    assert "none.npz" in capsys.readouterr().err and not (tmp_path / "x.npz").exists()


def test_an_ensemble_shares_one_layout_model(fake_recover, own_model, toy_with_layouts,
                                             fast_options):
    from workbench.acf.train import pooled_detector

    det = train_detector(toy_with_layouts, classes=["door"],
                         options=dataclasses.replace(fast_options, n_ensemble=2),
                         prior="prior", progress=False, rng=0, n_jobs=1,
                         layout_model=own_model)
    assert det.layout_model is own_model and len(det.metadata["ensemble"]) == 2
    # members with equal models (loaded apart) pool; with another model they do not
    copy = model_from_arrays(model_arrays(own_model), model_metadata(own_model))
    same = dataclasses.replace(det, layout_model=copy)
    assert pooled_detector([det, same]).layout_model is own_model
    with pytest.raises(WorkbenchError, match="layout model"):
        pooled_detector([det, dataclasses.replace(det, layout_model=None)])
