"""End to end: the README's main job, ``workbench reproduce --quick``, on generated data."""

import json

import numpy as np

from workbench.annotation import Box
from workbench.cli import main


def test_reproduce_quick_writes_the_report_and_a_second_run_reuses_the_cache(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["reproduce", "--quick", "--out", str(out), "--jobs", "1", "--no-progress",
                 "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    md = (out / "report.md").read_text()
    for heading in ("Feature extractors", "Effect of training size", "Scene analysis + ACF"):
        assert heading in md
    assert "| 900 | 48 |" in md  # the thesis row of 900 images, trained on 48 in quick runs
    assert "0.800" in md  # the thesis's raw door AP (6.2.2) stands beside ours
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3
    rows = first["experiments"]["scene_analysis"]
    assert set(rows) == {f"{c}/{p}" for c in ("doors-full", "doors-partial", "text-sign")
                         for p in ("raw", "overlay", "prior")}
    assert first["cache_misses"] > 0
    # text + sign in prior mode also scans the wall views (TEXT_SIGN_ACF); the others not
    assert "Rows text-sign/prior (text, sign) also scan the wall views" in md
    # every AP row has its bootstrap interval, and the findings judge by the paired one
    assert md.count("AP 95 % interval") >= 2 and "vs raw AP" in md
    assert "95 % interval" in md.split("Findings (computed from the table)")[1]
    # what the prior mode's gate adds: the same detector evaluated without it
    assert md.count("prior's gating (the same detector with vs without its gate) AP") == 3

    assert main(["reproduce", "--quick", "--out", str(out), "--jobs", "1", "--no-progress",
                 "--json"]) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["cache_misses"] == 0
    assert second["cache_hits"] == first["cache_misses"] + first["cache_hits"]
    assert second["experiments"] == first["experiments"]


def test_the_scene_table_says_which_rows_have_thin_object_models():
    from workbench.experiments.reproduce import _thin_note

    thin = {"stretch": 3.0, "n_models": 2}
    rows = {"doors-full/raw": {"thin": thin}, "doors-full/prior": {"thin": thin},
            "doors-partial/raw": {"thin": {"stretch": 3.0, "skipped": "no class has 8 boxes"}},
            "text-sign/raw": {}}
    note = _thin_note(rows)
    assert "doors-full/raw, doors-full/prior also have thin-object models" in note
    assert "stretched 3x" in note and "partial" not in note
    assert _thin_note({"text-sign/raw": {}, "x": "an error"}) == ""


def test_the_scene_table_says_which_rows_scan_the_wall_views():
    from workbench.experiments.reproduce import _views_note

    rows = {"text-sign/raw": {}, "text-sign/prior": {"wall_views": ["text", "sign"]},
            "doors-full/prior": {"wall_views": []}, "x": "an error"}
    note = _views_note(rows)
    assert note.startswith("Rows text-sign/prior (text, sign) also scan the wall views")
    assert "doors" not in note and "AcfOptions.wall_views" in note
    assert _views_note({"text-sign/raw": {}}) == ""


def test_the_scene_table_says_which_rows_train_on_balanced_plate_and_sign_scenes():
    from workbench.experiments.chapter6 import ReproduceOptions, build_tasks
    from workbench.experiments.reproduce import _aim_note

    tasks = dict(build_tasks(ReproduceOptions(experiments=("scene_analysis",)))["scene_analysis"])
    ts = tasks["text-sign/prior"].config
    assert ts["train"].endswith("&aim=balanced") and "aim" not in ts["test"]
    assert "aim" not in tasks["doors-full/raw"].config["train"]
    rows = {n: {"train": t.config["train"]} for n, t in tasks.items()}
    rows["x"] = "an error"
    note = _aim_note(rows)
    assert note.startswith("Rows text-sign/raw, text-sign/overlay, text-sign/prior train on")
    assert "doors" not in note and _aim_note({"doors-full/raw": {}}) == ""


def _result(dts, gts):
    from workbench.experiments.detection import summarise_eval
    from workbench.metrics import evaluate_detections

    return {"per_class": {"door": summarise_eval(evaluate_detections(dts, gts)["door"])}}


def _doors(rng, n):
    gts, dts = [], []
    for _ in range(n):
        x, w = rng.uniform(0, 300), rng.uniform(20, 60)
        gts.append([Box(x, 10, w, 2.5 * w, "door")])
        found = rng.random() < 0.8
        dts.append(([Box(x, 10, w, 2.5 * w, "door", score=float(rng.uniform(0.4, 1)))]
                    if found else [])
                   + [Box(rng.uniform(0, 300), 200, 30, 75, "door",
                          score=float(rng.uniform(0, 0.9)))])
    return dts, gts


def test_findings_call_a_change_a_gain_only_when_its_paired_interval_excludes_zero():
    from workbench.experiments.reproduce import ap_interval_of, scene_findings

    dts, gts = _doors(np.random.default_rng(0), 150)
    # prior: the same detections, its clutter scored under every door (clearly better);
    # overlay: one image's clutter scored a little lower (a change within the noise)
    prior = [[Box(*b.xywh, "door", score=b.score / 10 if b.y == 200 else b.score) for b in d]
             for d in dts]
    overlay = [list(d) for d in dts]
    overlay[0] = [Box(*b.xywh, "door", score=b.score * 0.99 if b.y == 200 else b.score)
                  for b in dts[0]]
    rows = {"doors-full/raw": _result(dts, gts), "doors-full/overlay": _result(overlay, gts),
            "doors-full/prior": _result(prior, gts)}
    text = scene_findings(rows)
    assert "prior vs raw AP +" in text and ": gain)" in text
    assert "overlay vs raw AP" in text and "not resolved by the test set" in text
    lo, hi = ap_interval_of(rows["doors-full/prior"])
    assert lo < rows["doors-full/prior"]["per_class"]["door"]["ap_voc"] <= hi
    assert f"(95 % interval {lo:.3f}–{hi:.3f})" in text
    assert text.endswith("not met (the target AP lies above the interval).")  # 0.99 > hi


def test_rows_without_ranked_matches_fall_back_to_the_tolerance():
    from workbench.experiments.reproduce import ap_interval_of, scene_findings

    rows = {"doors-full/raw": {"per_class": {"door": {"ap_voc": 0.8, "lamr": 0.4}}},
            "doors-full/prior": {"per_class": {"door": {"ap_voc": 0.85, "lamr": 0.3}}}}
    assert "prior vs raw AP +0.050 (gain)" in scene_findings(rows)
    assert ap_interval_of(rows["doors-full/raw"]) is None


def test_findings_and_the_real_table_say_what_the_gate_adds():
    from workbench.experiments.reproduce import _real_section, scene_findings

    dts, gts = _doors(np.random.default_rng(1), 120)
    gated = [[b for b in d if b.y != 200] for d in dts]  # the gate drops the clutter
    prior = {**_result(gated, gts), "ungated": _result(dts, gts)}
    text = scene_findings({"doors-full/raw": _result(dts, gts), "doors-full/prior": prior})
    assert "prior's gating (the same detector with vs without its gate) AP +" in text
    assert text.count(": gain)") == 2  # prior over raw, and the gate alone
    spec = "yolo:doors"
    rows = {f"{spec}/prior/fold{k}": {**prior, "n_test_images": 120} for k in range(2)}
    rows[f"{spec}/raw/fold0"] = {**_result(dts, gts), "n_test_images": 120}
    (table,) = _real_section(rows)
    names = [r[1] for r in table.rows]
    assert names == ["prior", "prior, gate off", "raw"]
    on, off = table.rows[0], table.rows[1]
    assert on[3] > off[3] and on[4] == 0.0 and on[7] == off[7] == 240
    assert "what the gate adds" in table.note
