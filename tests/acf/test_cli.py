import json

import numpy as np
import pytest

from workbench.acf.toy import toy_dataset
from workbench.cli import main
from workbench.datasets import save_dataset
from workbench.imageio import write_image


@pytest.fixture(scope="module")
def coco_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    save_dataset(toy_dataset(24, classes=("door",), rng=0), root / "train", image_format="png",
                 progress=False)
    save_dataset(toy_dataset(8, classes=("door",), rng=1), root / "test", image_format="png",
                 progress=False)
    return root


def test_train_detect_evaluate_from_the_command_line(coco_dir, tmp_path, capsys):
    model = tmp_path / "door"
    assert main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", "--n-weak", "8,16", "--n-neg", "300", "--no-progress",
                 "--out", str(model)]) == 0
    assert "wrote" in capsys.readouterr().out
    meta = json.loads((tmp_path / "door.json").read_text())
    assert meta["metadata"]["command"].startswith("workbench train-detector --data coco:")
    from workbench.acf import load_detector

    # by default box regressors are fitted (and kept on this toy set), see the next test
    assert any(m.regressor is not None for m in load_detector(str(model) + ".npz").models)

    img = toy_dataset(1, classes=("door",), rng=5)[0].image
    write_image(tmp_path / "a.png", img)
    out = tmp_path / "det"
    assert main(["detect", "--model", str(model) + ".npz", str(tmp_path / "a.png"),
                 "--out", str(out), "--min-confidence", "0"]) == 0
    result = json.loads((out / "a.json").read_text())
    assert result["width"] == 160 and isinstance(result["detections"], list)
    assert (out / "a.png").is_file()

    capsys.readouterr()
    assert main(["evaluate-detector", "--model", str(model), "--data",
                 f"coco:{coco_dir / 'test' / 'annotations.json'}", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    door = rep["classes"]["door"]
    assert rep["n_images"] == 8 and door["n_boxes"] > 0
    assert 0 <= door["ap_voc"] <= 1 and set(door) >= {"ap_coco", "ap_matlab", "lamr"}

    # a detector against itself: the same AP and a zero difference on every draw
    capsys.readouterr()
    assert main(["evaluate-detector", "--model", str(model) + ".npz", "--against",
                 str(model) + ".npz", "--data", f"coco:{coco_dir / 'test' / 'annotations.json'}",
                 "--json"]) == 0
    cmp = json.loads(capsys.readouterr().out)["against"]["classes"]
    assert cmp["door"]["ap_a"] == cmp["door"]["ap_b"] == pytest.approx(door["ap_voc"])
    assert cmp["door"]["difference_95"] == [0.0, 0.0]
    assert main(["evaluate-detector", "--model", str(model) + ".npz", "--against",
                 str(tmp_path / "none.npz"), "--data",
                 f"coco:{coco_dir / 'test' / 'annotations.json'}"]) == 2
    assert "none.npz" in capsys.readouterr().err


@pytest.mark.parametrize("flag, value, message", [
    ("--stages", "9", "--stages must be in 1..4"),
    ("--photometric", "2", "photometric"),
    ("--jitter-rotate", "-10", "jitter_rotate must be in [0, 180] degrees"),
    ("--n-jitter", "-1", "n_jitter must be >= 0"),
    ("--tree-depth", "9", "tree_depth must be in 1..6"),
    ("--n-ensemble", "0", "n_ensemble must be an integer in 1..16"),
    ("--casc-recall", "0", "--casc-recall must be in (0, 1]"),
    ("--casc-recall", "most", "--casc-recall must be in (0, 1] or none"),
    ("--photometric-classes", "door", "--photometric-classes needs --photometric"),
])
def test_out_of_range_training_option_is_a_user_error(coco_dir, tmp_path, capsys,
                                                      flag, value, message):
    code = main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", flag, value, "--out", str(tmp_path / "m")])
    assert code == 2
    assert message in capsys.readouterr().err


def test_photometric_classes_must_be_trained_classes(coco_dir, tmp_path, capsys):
    code = main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", "--photometric", "0.3", "--photometric-classes", "sign",
                 "--out", str(tmp_path / "m")])
    assert code == 2
    assert "--photometric-classes must name classes of --classes door" in capsys.readouterr().err


def test_detect_with_a_missing_model_is_a_user_error(tmp_path, capsys):
    write_image(tmp_path / "a.png", np.zeros((40, 40, 3), np.uint8))
    code = main(["detect", "--model", str(tmp_path / "none.npz"), str(tmp_path / "a.png"),
                 "--out", str(tmp_path / "o")])
    assert code == 2
    assert "detector file not found" in capsys.readouterr().err


def test_training_flags_reach_the_model(coco_dir, tmp_path, capsys):
    from workbench.acf import load_detector

    model = tmp_path / "door"
    assert main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", "--n-weak", "8,16", "--n-neg", "300", "--no-progress",
                 "--photometric", "0.2", "--photometric-classes", "door",
                 "--no-box-regression", "--casc-recall", "0.9",
                 "--jitter-rotate", "30", "--n-jitter", "2", "--tree-depth", "3",
                 "--n-ensemble", "2",
                 "--thin-stretch", "3", "--thin-images", "all", "--out", str(model)]) == 0
    det = load_detector(str(model) + ".npz")
    assert det.options.photometric == 0.2 and det.options.casc_recall == 0.9
    assert det.options.jitter_rotate == 30.0 and "--jitter-rotate 30" in det.metadata["command"]
    assert det.options.n_jitter == 2 and det.options.tree_depth == 3
    assert det.options.n_ensemble == 2 and len(det.metadata["ensemble"]) == 2
    assert all(m.trees.fids.shape[1] == 7 for m in det.models)
    assert all(getattr(m, "regressor", None) is None for m in det.models)
    assert all(m.rejection is not None for m in det.models)
    command = det.metadata["command"]
    assert "--photometric 0.2" in command and "--no-box-regression" in command
    assert det.options.photometric_classes == ("door",)
    assert "--photometric-classes door" in command
    assert "--casc-recall 0.9" in command and "--n-jitter 2" in command
    assert "--tree-depth 3" in command and "--n-ensemble 2" in command
    # the toy doors (w/h 0.3-0.6) have no thin boxes: the option is kept, no thin models
    assert det.options.thin_stretch == 3.0 and "--thin-stretch 3" in command
    assert det.options.thin_images == "all" and "--thin-images all" in command
    assert "skipped" in det.metadata["thin"] and det.stretches == []


def test_casc_recall_none_trains_the_toolbox_constant_cascade(coco_dir, tmp_path):
    from workbench.acf import load_detector

    model = tmp_path / "door"
    assert main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", "--n-weak", "8,16", "--n-neg", "300", "--no-progress",
                 "--no-box-regression", "--casc-recall", "none", "--out", str(model)]) == 0
    det = load_detector(str(model) + ".npz")
    assert det.options.casc_recall is None and all(m.rejection is None for m in det.models)
    assert "--casc-recall none" in det.metadata["command"]


def test_casc_thr_flag_sets_the_operating_point_of_detect(tmp_path, capsys):
    from workbench.acf import load_detector
    from workbench.datasets import load

    img = load("synth:doors?n=1&seed=3&width=320&height=240")[0].image
    write_image(tmp_path / "a.png", img)
    counts = {}
    for thr in ("-1", "-6"):
        out = tmp_path / f"det{thr}"
        assert main(["detect", str(tmp_path / "a.png"), "--out", str(out),
                     "--min-confidence", "0", "--casc-thr", thr]) == 0
        got = json.loads((out / "a.json").read_text())["detections"]
        want = load_detector().with_options(casc_thr=float(thr)).detect(img)
        assert [d["bbox"] for d in got] == [[round(v, 2) for v in b.xywh] for b in want]
        counts[thr] = len(got)
    # a laxer soft cascade lets more windows through to NMS
    assert counts["-6"] >= counts["-1"]
    capsys.readouterr()
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "x"),
                 "--casc-thr", "nan"]) == 2
    assert "--casc-thr must be a finite number" in capsys.readouterr().err


def _plain_door_model(coco_dir, tmp_path) -> tuple:
    """A small door model trained by the CLI without box regressors, and its data spec."""
    model = tmp_path / "door"
    data = f"coco:{coco_dir / 'train' / 'annotations.json'}"
    assert main(["train-detector", "--data", data, "--classes", "door", "--n-weak", "8,16",
                 "--n-neg", "300", "--no-progress", "--no-box-regression",
                 "--out", str(model)]) == 0
    return model, data


def test_calibrate_cascade_writes_a_model_with_traces(coco_dir, tmp_path, capsys):
    from workbench.acf import load_detector

    model, data = _plain_door_model(coco_dir, tmp_path)
    assert main(["calibrate-cascade", "--model", str(model) + ".npz", "--data", data,
                 "--recall", "0.9", "--out", str(tmp_path / "cal")]) == 0
    assert "lowest threshold per aspect model" in capsys.readouterr().out
    det = load_detector(tmp_path / "cal.npz")
    assert det.options.casc_recall == 0.9 and all(m.rejection is not None for m in det.models)
    assert "--recall 0.9" in det.metadata["rejection"]["command"]
    assert main(["calibrate-cascade", "--model", str(model) + ".npz", "--data", data,
                 "--recall", "2", "--out", str(tmp_path / "bad")]) == 2
    assert "--recall must be in (0, 1]" in capsys.readouterr().err


def test_fit_regression_refits_the_regressors_and_keeps_the_trees(coco_dir, tmp_path, capsys):
    from workbench.acf import load_detector

    model, data = _plain_door_model(coco_dir, tmp_path)
    assert main(["fit-regression", "--model", str(model) + ".npz", "--data", data,
                 "--criterion", "mean_iou", "--out", str(tmp_path / "reg")]) == 0
    assert "aspect models with a regressor: door" in capsys.readouterr().out
    before, after = load_detector(str(model) + ".npz"), load_detector(tmp_path / "reg.npz")
    for a, b in zip(before.models, after.models, strict=True):
        np.testing.assert_array_equal(a.trees.fids, b.trees.fids)
    reg = after.metadata["box_regression"]
    assert "--criterion mean_iou" in reg["command"] and reg["data"].startswith("coco:")
    assert all(m["criterion"] == "mean_iou" for m in reg["models"] if "alpha" in m)
    with pytest.raises(SystemExit):
        main(["fit-regression", "--model", str(model) + ".npz", "--data", data,
              "--criterion", "ap", "--out", str(tmp_path / "bad")])
    assert "invalid choice: 'ap'" in capsys.readouterr().err
    assert main(["fit-regression", "--model", str(tmp_path / "none.npz"), "--data", data,
                 "--out", str(tmp_path / "bad")]) == 2
    assert "none" in capsys.readouterr().err


def test_casc_margin_flag_lowers_the_trace_of_detect_and_evaluate(coco_dir, tmp_path, capsys):
    from workbench.acf import load_detector

    model = tmp_path / "door"
    assert main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", "--n-weak", "8,16", "--n-neg", "300", "--no-progress",
                 "--out", str(model)]) == 0  # the default casc_recall fits a trace
    det = load_detector(str(model) + ".npz")
    assert all(m.rejection is not None for m in det.models)
    img = toy_dataset(1, classes=("door",), rng=5)[0].image
    write_image(tmp_path / "a.png", img)
    counts = {}
    for margin in ("0", "8"):
        out = tmp_path / f"det{margin}"
        assert main(["detect", str(tmp_path / "a.png"), "--model", str(model) + ".npz",
                     "--out", str(out), "--min-confidence", "0", "--casc-margin", margin]) == 0
        got = json.loads((out / "a.json").read_text())["detections"]
        want = det.with_options(casc_margin=float(margin)).detect(img)
        assert [d["bbox"] for d in got] == [[round(v, 2) for v in b.xywh] for b in want]
        counts[margin] = len(got)
    assert counts["8"] >= counts["0"]  # a lower trace lets at least as many windows through
    from workbench.acf.evaluate import evaluate_detector
    from workbench.datasets import load

    test = f"coco:{coco_dir / 'test' / 'annotations.json'}"
    capsys.readouterr()
    assert main(["evaluate-detector", "--model", str(model) + ".npz", "--data", test,
                 "--casc-margin", "8", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["classes"]["door"]
    want = evaluate_detector(det.with_options(casc_margin=8.0), load(test))["door"].summary()
    assert got["ap_voc"] == pytest.approx(want["ap_voc"])
    assert got["n_det"] == want["n_det"]
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "x"),
                 "--casc-margin", "-1"]) == 2
    assert "--casc-margin must be a finite number >= 0" in capsys.readouterr().err


def test_train_detector_switches_the_line_channels_off_on_request(coco_dir, tmp_path):
    from workbench.acf import load_detector

    out = tmp_path / "m"
    assert main(["train-detector", "--data", f"coco:{coco_dir / 'train' / 'annotations.json'}",
                 "--classes", "door", "--n-weak", "4,8", "--n-neg", "200", "--n-jitter", "0",
                 "--prior", "prior", "--no-vp-lines", "--no-box-regression", "--casc-recall",
                 "none", "--no-progress", "--out", str(out)]) == 0
    det = load_detector(str(out) + ".npz")
    assert det.prior == "prior" and not det.options.vp_lines
    assert "--no-vp-lines" in det.metadata["command"]


def test_train_detector_can_take_the_annotated_layouts(tmp_path, capsys, monkeypatch):
    import workbench.acf.detect as detect
    import workbench.acf.train as train
    from workbench.acf import load_detector

    def refuse(image, **kw):
        raise AssertionError("a layout was recovered")

    # rendered scenes carry their exact label maps: no layout is recovered, in training
    # nor in evaluate-detector, which follows the model's metadata
    monkeypatch.setattr(train, "recover_confidences", refuse)
    monkeypatch.setattr(detect, "recover_confidences", refuse)
    data = "synth:doors?n=4&seed=0&width=160&height=120&visibility=full"
    model = tmp_path / "true"
    assert main(["train-detector", "--data", data, "--classes", "door", "--prior", "prior",
                 "--layouts", "annotation", "--n-weak", "8,16", "--n-neg", "200",
                 "--n-jitter", "0", "--casc-recall", "none", "--no-box-regression",
                 "--no-progress", "--out", str(model)]) == 0
    det = load_detector(str(model) + ".npz")
    assert det.metadata["layouts"] == "annotation"
    assert " --layouts annotation" in det.metadata["command"]
    capsys.readouterr()
    assert main(["evaluate-detector", "--model", str(model) + ".npz", "--data",
                 "synth:doors?n=2&seed=1000&width=160&height=120&visibility=full",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_images"] == 2
    assert main(["train-detector", "--data", data, "--classes", "door", "--layouts",
                 "annotation", "--out", str(tmp_path / "raw")]) == 2
    assert "--layouts annotation needs --prior overlay or prior" in capsys.readouterr().err


def test_gate_factor_and_fusion_flags_reach_detect(coco_dir, tmp_path, capsys):
    from workbench.acf import load_detector
    from workbench.datasets import load

    img = load("synth:doors?n=1&seed=3&width=320&height=240")[0].image
    write_image(tmp_path / "a.png", img)
    shipped = load_detector()  # prior mode, three members
    for flags, change in ((["--gate-factor", "0", "--fusion", "pool"],
                           {"gate_factor": 0.0, "ensemble_fusion": "pool"}),
                          (["--gate-factor", "1"], {"gate_factor": 1.0})):
        out = tmp_path / f"det{len(flags)}"
        assert main(["detect", str(tmp_path / "a.png"), "--out", str(out),
                     "--min-confidence", "0", *flags]) == 0
        got = json.loads((out / "a.json").read_text())["detections"]
        want = shipped.with_options(**change).detect(img)
        assert [d["bbox"] for d in got] == [[round(v, 2) for v in b.xywh] for b in want]
        assert [d["confidence"] for d in got] == [round(b.score, 4) for b in want]
    capsys.readouterr()
    assert main(["detect", str(tmp_path / "a.png"), "--out", str(tmp_path / "x"),
                 "--gate-factor", "2"]) == 2
    assert "--gate-factor must be a number in [0, 1]" in capsys.readouterr().err
    raw, _ = _plain_door_model(coco_dir, tmp_path)
    assert main(["evaluate-detector", "--model", str(raw) + ".npz", "--data",
                 f"coco:{coco_dir / 'test' / 'annotations.json'}", "--gate-factor", "0.5"]) == 2
    assert "--gate-factor needs a model of the prior mode" in capsys.readouterr().err
