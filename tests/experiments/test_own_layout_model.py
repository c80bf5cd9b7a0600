"""``reproduce --layout-model``: the recovered-layout rows with a layout model of one's own."""

import dataclasses

import numpy as np
import pytest

import workbench.layout as layout_pkg
from workbench.acf import layout_cache
from workbench.acf.prior import _CACHE
from workbench.errors import WorkbenchError
from workbench.experiments.chapter6 import (
    TRUE_LAYOUT_ROW,
    ReproduceOptions,
    build_tasks,
    layout_tasks,
    needs_layouts,
)
from workbench.experiments.detection import (
    load_pinned_layout_model,
    pin_layout_model,
    recover_layouts,
    train_and_evaluate,
)
from workbench.layout.model_io import load_model, model_fingerprint, save_model


@pytest.fixture
def own_file(tmp_path):
    m = load_model()
    m = dataclasses.replace(m, scorer=dataclasses.replace(m.scorer, weights=m.scorer.weights * 2),
                            meta={**m.meta, "data": ["synth:rooms?n=5"]})
    return save_model(m, tmp_path / "rooms.npz")


def test_pinned_model_names_its_content_and_refuses_a_changed_file(own_file, tmp_path):
    pin = pin_layout_model(own_file)
    assert pin == {"path": str(own_file.resolve()),
                   "fingerprint": model_fingerprint(load_model(own_file))}
    assert model_fingerprint(load_pinned_layout_model(pin)) == pin["fingerprint"]
    assert load_pinned_layout_model(None) is None
    save_model(load_model(), own_file)  # retrained under the same name
    with pytest.raises(WorkbenchError, match="changed since this run was planned") as e:
        load_pinned_layout_model(pin)
    assert "rooms.npz" in str(e.value)
    with pytest.raises(WorkbenchError, match="layout model not found") as e:
        pin_layout_model(tmp_path / "none.npz")
    assert "none.npz" in str(e.value)


def test_layout_rows_carry_the_model_and_the_others_do_not(own_file, tmp_path):
    def tasks(**kw):
        return build_tasks(ReproduceOptions(quick=True, experiments=("scene_analysis",
                                                                     "real_data"),
                                            real=("synth:doors?n=6&seed=3",), **kw))

    plain, own = tasks(true_layouts=True), tasks(true_layouts=True, layout_model=str(own_file))
    pin = pin_layout_model(own_file)
    for exp in ("scene_analysis", "real_data"):
        p, o = dict(plain[exp]), dict(own[exp])
        assert p.keys() == o.keys()
        for name, task in o.items():
            if needs_layouts(task):  # overlay and prior, recovered layouts
                assert task.config["layout_model"] == pin
                assert {k: v for k, v in task.config.items() if k != "layout_model"} == \
                    p[name].config
            else:  # raw and prior-true: untouched, their cache entries stay valid
                assert task.config == p[name].config and "layout_model" not in task.config
    assert "layout_model" not in dict(own["scene_analysis"])[
        f"doors-full/{TRUE_LAYOUT_ROW}"].config
    # the layout stage recovers with the same model, in chunks of its own
    stage = layout_tasks([t for _, t in own["scene_analysis"]])
    assert stage and all(t.config["layout_model"] == pin for t in stage)
    both = layout_tasks([t for _, t in own["scene_analysis"] + plain["scene_analysis"]])
    assert len(both) == 2 * len(stage)  # one layout per image and model
    assert {t.config.get("layout_model", {}).get("fingerprint") for t in both} == \
        {pin["fingerprint"], None}


@pytest.fixture
def fake_recover(monkeypatch):
    calls = []

    def recover(image, *, model=None, **kw):
        calls.append(model)
        lm = np.full(image.shape[:2], 3, np.uint8)
        lm[-image.shape[0] // 4:] = 4  # a floor band
        return lm

    monkeypatch.setattr(layout_pkg, "recover", recover)
    _CACHE.clear()
    yield calls
    _CACHE.clear()


def test_the_task_trains_and_tests_with_the_pinned_model(fake_recover, own_file, tmp_path,
                                                        tiny_prior_task):
    pin = pin_layout_model(own_file)
    out = train_and_evaluate(**tiny_prior_task, layout_model=pin)
    assert fake_recover and all(m is not None for m in fake_recover)
    assert {model_fingerprint(m) for m in fake_recover} == {pin["fingerprint"]}
    assert out["layout_model"]["source"] == "own"
    assert out["layout_model"]["fingerprint"] == pin["fingerprint"]
    assert "layout_model" not in train_and_evaluate(**{**tiny_prior_task, "prior": "raw"})

    layout_cache.set_directory(tmp_path / "layouts")
    try:
        fake_recover.clear()
        _CACHE.clear()
        res = recover_layouts(spec=tiny_prior_task["test"], indices=[0, 1],
                              layout_model=pin)
        assert res["n_images"] == 2 and len(fake_recover) == 2
        assert all(model_fingerprint(m) == pin["fingerprint"] for m in fake_recover)
    finally:
        layout_cache.set_directory(None)


def test_the_report_says_which_rows_used_the_own_model():
    from workbench.experiments.reproduce import _layout_model_note, _real_section

    own = {"source": "own", "fingerprint": "abc123", "data": ["synth:rooms?n=5"]}
    rows = {"doors-full/raw": {"per_class": {}},
            "doors-full/prior": {"per_class": {}, "layout_model": own},
            "doors-full/overlay": {"per_class": {},
                                   "layout_model": {"source": "shipped", "fingerprint": "x"}}}
    note = _layout_model_note(rows)
    assert note.startswith("Rows doors-full/prior recover their layouts with the run's own "
                           "layout model (reproduce --layout-model; fingerprint abc123, "
                           "trained on synth:rooms?n=5)")
    assert _layout_model_note({"doors-full/raw": {}}) == ""
    real = {"spec/prior/fold0": {"per_class": {}, "n_test_images": 3, "layout_model": own}}
    assert "fingerprint abc123" in _real_section(real)[0].note


def test_the_command_line_names_a_missing_layout_model(tmp_path, capsys):
    from workbench.cli import main

    missing = tmp_path / "none.npz"
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "out"), "--no-progress",
                 "--experiment", "scene_analysis", "--layout-model", str(missing)]) == 2
    assert "none.npz" in capsys.readouterr().err
