"""``workbench evaluate-boxes`` on files written here."""

from __future__ import annotations

import json

import pytest

from workbench.annotation import Annotation, Box
from workbench.datasets.coco import write_coco, write_detections


def _run(argv, capsys):
    from workbench.cli import main

    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def _files(tmp_path):
    gt = [Annotation("a.jpg", 100, 100, boxes=[Box(0, 0, 10, 10, "door"),
                                               Box(50, 50, 10, 10, "sign")]),
          Annotation("b.jpg", 100, 100, boxes=[Box(0, 0, 10, 10, "door")])]
    g = write_coco(gt, tmp_path / "gt.json")
    preds = [[Box(0, 0, 10, 10, "door", score=0.9), Box(70, 70, 5, 5, "door", score=0.95)],
             [Box(1, 0, 10, 10, "door", score=0.5)]]
    d = write_detections(preds, tmp_path / "det.json", ground_truth=g)
    return g, d


def test_evaluate_boxes_prints_all_three_aps_and_lamr_as_json(tmp_path, capsys):
    g, d = _files(tmp_path)
    rc, out, _ = _run(["evaluate-boxes", "--pred", str(d), "--gt", str(g), "--json",
                       "--plots", str(tmp_path / "plots")], capsys)
    r = json.loads(out)
    door = r["classes"]["door"]
    assert rc == 0 and door["n_gt"] == 2 and door["n_det"] == 3
    # ranks: FP (0.95), TP, TP -> precision 0, 1/2, 2/3
    assert abs(door["ap_matlab"] - (0.5 + 2 / 3) / 2) < 1e-6
    assert abs(door["ap_voc"] - 2 / 3) < 1e-6
    lo, hi = door["ap_voc_95"]  # bootstrap over the two images: the AP of a or b drawn twice
    assert 0 <= lo <= door["ap_voc"] <= hi <= 1 and hi - lo > 0.1
    assert r["classes"]["sign"]["ap_voc"] == 0.0 and r["classes"]["sign"]["lamr"] == 1.0
    assert (tmp_path / "plots" / "PR_door.png").is_file()
    assert (tmp_path / "plots" / "MR_door.png").is_file()


def test_evaluate_boxes_table_and_iou_option(tmp_path, capsys):
    g, d = _files(tmp_path)
    rc, out, _ = _run(["evaluate-boxes", "--pred", str(d), "--gt", str(g), "--iou", "0.95"],
                      capsys)
    assert rc == 0 and "AP voc" in out and "door" in out and "95 % interval" in out


def test_evaluate_boxes_bad_prediction_file_exits_2(tmp_path, capsys):
    g, _ = _files(tmp_path)
    (tmp_path / "bad.json").write_text('[{"image_id": 1}]')
    rc, _, err = _run(["evaluate-boxes", "--pred", str(tmp_path / "bad.json"), "--gt", str(g)],
                      capsys)
    assert rc == 2 and "bad.json: detection [0] lacks required key(s)" in err
    assert "Traceback" not in err


def test_evaluate_boxes_unknown_class_suggests(tmp_path, capsys):
    g, d = _files(tmp_path)
    rc, _, err = _run(["evaluate-boxes", "--pred", str(d), "--gt", str(g), "--classes", "dor"],
                      capsys)
    assert rc == 2 and "did you mean 'door'" in err


def test_evaluate_boxes_against_a_second_detector_gives_the_paired_difference(tmp_path,
                                                                              capsys):
    g, d = _files(tmp_path)
    # the second detector lacks the false positive that outranks both doors
    better = [[Box(0, 0, 10, 10, "door", score=0.9)], [Box(1, 0, 10, 10, "door", score=0.5)]]
    d2 = write_detections(better, tmp_path / "det2.json", ground_truth=g)
    rc, out, _ = _run(["evaluate-boxes", "--pred", str(d), "--gt", str(g), "--against",
                       str(d2), "--json"], capsys)
    cmp = json.loads(out)["against"]
    door = cmp["classes"]["door"]
    assert rc == 0 and cmp["a"] == str(d) and cmp["b"] == str(d2)
    assert door["ap_a"] == pytest.approx(2 / 3) and door["ap_b"] == pytest.approx(1.0)
    assert door["difference"] == pytest.approx(1 / 3)
    lo, hi = door["difference_95"]  # two images: the false positive's image drawn 0-2 times
    assert 0 <= lo <= 1 / 3 <= hi and hi > 0
    assert "sign" in cmp["classes"] and set(cmp["mean"]) >= {"difference_95", "verdict"}
    rc, out, _ = _run(["evaluate-boxes", "--pred", str(d), "--gt", str(g), "--against",
                       str(d2)], capsys)
    assert rc == 0 and "B - A" in out and "verdict" in out and "(mean)" in out


def test_evaluate_boxes_against_a_bad_file_names_it(tmp_path, capsys):
    g, d = _files(tmp_path)
    rc, _, err = _run(["evaluate-boxes", "--pred", str(d), "--gt", str(g), "--against",
                       str(tmp_path / "missing.json")], capsys)
    assert rc == 2 and "missing.json" in err and "Traceback" not in err
