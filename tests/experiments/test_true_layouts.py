"""The ``prior-true`` rows: prior mode on the renderer's exact layouts (``--true-layouts``)."""

import numpy as np
import pytest

from workbench.annotation import Annotation, LayoutAnnotation
from workbench.errors import WorkbenchError
from workbench.experiments.chapter6 import (
    TRUE_LAYOUT_ROW,
    ReproduceOptions,
    build_tasks,
    needs_layouts,
    share_training,
)


def _scene_tasks(**kw):
    return dict(build_tasks(ReproduceOptions(experiments=("scene_analysis",), **kw))
                ["scene_analysis"])


def test_true_layouts_add_one_prior_row_per_case_on_the_same_scenes():
    plain, true = _scene_tasks(), _scene_tasks(true_layouts=True)
    added = sorted(set(true) - set(plain))
    assert added == [f"{c}/{TRUE_LAYOUT_ROW}" for c in ("doors-full", "doors-partial",
                                                        "text-sign")]
    for name in added:
        case = name.split("/")[0]
        c, prior = true[name].config, true[f"{case}/prior"].config
        assert c["layouts"] == "annotation" and c["prior"] == "prior"
        assert {k: v for k, v in c.items() if k != "layouts"} == prior
        assert not needs_layouts(true[name]) and needs_layouts(true[f"{case}/prior"])
    # the other rows' tasks are untouched (their cache entries stay valid)
    assert all(true[n].config == plain[n].config for n in plain)
    # a true-layout row never shares the prior row's training
    unique, _ = share_training(list(true.values()))
    assert len(unique) == len(true)


def test_annotated_layout_is_none_without_a_label_map_fields_or_polygons():
    from workbench.acf.prior import annotated_layout

    lm = np.full((4, 4), 3, np.uint8)
    ann = Annotation("a.png", 4, 4, layout=LayoutAnnotation(label_map=lm))
    assert annotated_layout(ann) is ann.layout
    assert annotated_layout(Annotation("b.png", 4, 4)) is None
    assert annotated_layout(Annotation("c.png", 4, 4, layout=LayoutAnnotation())) is None


def test_a_true_layout_task_recovers_no_layout_in_training_or_test(monkeypatch,
                                                                  tiny_prior_task):
    import workbench.acf.detect as detect
    import workbench.acf.train as train
    from workbench.experiments.detection import train_and_evaluate

    def refuse(image, **kw):
        raise AssertionError("a layout was recovered")

    monkeypatch.setattr(train, "recover_confidences", refuse)
    monkeypatch.setattr(detect, "recover_confidences", refuse)
    out = train_and_evaluate(**tiny_prior_task, layouts="annotation")
    assert out["layouts"] == "annotation" and out["n_test_images"] == 3
    assert out["per_class"]["door"]["n_images"] == 3
    # prior mode also evaluates the same detector without its gate (the report's finding)
    ungated = out["ungated"]["per_class"]["door"]
    assert ungated["n_images"] == 3 and "matches" in ungated
    assert ungated["n_det"] >= out["per_class"]["door"]["n_det"]  # the gate only removes
    acf = {**tiny_prior_task["acf"], "gate": False}
    off = train_and_evaluate(**{**tiny_prior_task, "acf": acf},
                             layouts="annotation")
    assert "ungated" not in off
    with pytest.raises(AssertionError, match="recovered"):  # the default does recover
        train_and_evaluate(**tiny_prior_task)


def test_an_unknown_layout_source_is_refused(tiny_prior_task):
    from workbench.experiments.detection import train_and_evaluate

    with pytest.raises(WorkbenchError, match="layouts must be 'recover' or 'annotation'"):
        train_and_evaluate(**tiny_prior_task, layouts="truth")
    from workbench.datasets import load
    from workbench.experiments.detection import evaluate_detector_on

    with pytest.raises(WorkbenchError, match="got 'exact'"):
        evaluate_detector_on(None, load(tiny_prior_task["test"]), ["door"], layouts="exact")


def test_findings_say_what_true_layouts_gain_and_never_call_them_the_best_mode():
    from workbench.experiments.reproduce import _true_note, scene_findings

    def row(ap):
        return {"per_class": {"door": {"ap_voc": ap, "lamr": 0.1}}}

    rows = {"doors-full/raw": row(0.90), "doors-full/prior": row(0.88),
            f"doors-full/{TRUE_LAYOUT_ROW}": row(0.97)}
    text = scene_findings(rows)
    assert "prior on true layouts vs raw AP +0.070 (gain)" in text
    assert ("true vs recovered layouts in prior mode (what the recovery's errors cost) "
            "AP +0.090 (gain)") in text
    assert "best mode raw AP 0.900" in text  # 0.97 is not a mode a photo can have
    note = _true_note({**rows, "text-sign/raw": row(0.5)})
    assert note.startswith(f"Rows doors-full/{TRUE_LAYOUT_ROW} are prior mode trained and "
                           "tested on the renderer's exact layouts")
    assert _true_note({"doors-full/raw": row(0.9)}) == ""


def test_the_command_line_passes_true_layouts_on(monkeypatch, tmp_path):
    import workbench.experiments as experiments
    from workbench.cli import main

    seen = {}

    class Done(Exception):
        pass

    def fake(options, out, **kw):
        seen["options"] = options
        raise Done

    monkeypatch.setattr(experiments, "reproduce", fake)
    for argv, want in ((["--true-layouts"], True), ([], False)):
        with pytest.raises(Done):
            main(["reproduce", "--quick", "--out", str(tmp_path), "--no-progress", *argv])
        assert seen["options"].true_layouts is want
