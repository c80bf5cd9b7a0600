import json
import warnings

import numpy as np
import pytest

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.detect import base_channels
from workbench.acf.evaluate import evaluate_detector
from workbench.acf.toy import toy_dataset
from workbench.annotation import Annotation, Box
from workbench.datasets.base import ListDataset
from workbench.errors import WorkbenchError

FAST = AcfOptions(n_weak=(8, 32), n_neg=400, n_acc_neg=800, n_jitter=1)


def test_toy_detector_finds_doors_and_signs(toy_detector):
    test = toy_dataset(20, classes=("door", "sign"), rng=7)
    res = evaluate_detector(toy_detector, test)
    assert res["door"].ap_voc > 0.6
    assert res["sign"].ap_voc > 0.3
    assert res["door"].n_gt > 0


def test_detections_are_boxes_with_calibrated_scores(toy_detector, toy_train):
    boxes = toy_detector.detect(toy_train[0].image)
    assert boxes, "the detector should fire on a training image"
    for b in boxes:
        assert b.label in ("door", "sign")
        assert 0.0 <= b.score <= 1.0
        assert b.w > 0 and b.h > 0
        assert "acf_score" in b.extra


def test_detectors_are_reproducible_with_the_same_seed(toy_train):
    a = train_detector(toy_train, classes=["door"], options=FAST, progress=False, rng=3)
    b = train_detector(toy_train, classes=["door"], options=FAST, progress=False, rng=3)
    for ma, mb in zip(a.models, b.models, strict=True):
        np.testing.assert_array_equal(ma.trees.fids, mb.trees.fids)
        np.testing.assert_array_equal(ma.trees.hs, mb.trees.hs)


def test_save_load_round_trip_detects_the_same(toy_detector, toy_train, tmp_path):
    path = toy_detector.save(tmp_path / "m")
    assert path.suffix == ".npz" and (tmp_path / "m.json").is_file()
    again = load_detector(path)
    img = toy_train[1].image
    a = [(b.label, b.xywh, b.score) for b in toy_detector.detect(img)]
    b = [(b.label, b.xywh, b.score) for b in again.detect(img)]
    assert a == b
    assert again.options == toy_detector.options
    meta = json.loads((tmp_path / "m.json").read_text())
    assert meta["format_version"] == 1 and meta["metadata"]["training_data"] == ["toy:40"]


def test_truncated_model_file_is_an_error(toy_detector, tmp_path):
    path = toy_detector.save(tmp_path / "m")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(WorkbenchError, match="truncated or corrupt"):
        load_detector(path)


def test_newer_model_format_is_refused(toy_detector, tmp_path):
    toy_detector.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m.json").read_text())
    meta["format_version"] = 99
    (tmp_path / "m.json").write_text(json.dumps(meta))
    with pytest.raises(WorkbenchError, match="newer than this workbench"):
        load_detector(tmp_path / "m.npz")


def test_missing_model_file_is_an_error(tmp_path):
    with pytest.raises(WorkbenchError, match="detector file not found"):
        load_detector(tmp_path / "nothing.npz")


def test_class_without_positives_is_an_error(toy_train):
    with pytest.raises(WorkbenchError, match="class 'text' has no positive boxes"):
        train_detector(toy_train, classes=["door", "text"], options=FAST, progress=False)


def test_boxes_under_8_px_are_skipped_with_a_warning():
    ds = toy_dataset(12, classes=("door",), rng=1)
    anns = [Annotation(a.file_name, a.width, a.height, a.boxes + [Box(5, 5, 6, 20, "door")])
            for a in ds.annotations()]
    small = ListDataset(anns, [ds.image(i) for i in range(len(ds))], name="small")
    with pytest.warns(UserWarning, match="skipped 12 boxes smaller than 8 px"):
        det = train_detector(small, classes=["door"], options=FAST, progress=False)
    assert det.metadata["n_skipped_small"] == 12


def test_images_of_mixed_sizes_and_channels_train():
    ds = toy_dataset(16, classes=("door",), rng=2)
    imgs, anns = [], []
    for i in range(len(ds)):
        img, a = ds.image(i), ds.annotation(i)
        if i % 3 == 1:
            img = img.mean(axis=2).astype(np.uint8)  # gray
        elif i % 3 == 2:  # RGBA and larger
            img = np.pad(img, ((0, 40), (0, 30), (0, 0)), mode="edge")
            img = np.concatenate([img, np.full(img.shape[:2] + (1,), 255, np.uint8)], axis=2)
            a = Annotation(a.file_name, img.shape[1], img.shape[0], a.boxes)
        imgs.append(img)
        anns.append(a)
    det = train_detector(ListDataset(anns, imgs, name="mixed"), classes=["door"],
                         options=FAST, progress=False)
    assert det.models and all(m.trees.n_weak > 0 for m in det.models)
    assert isinstance(det.detect(imgs[1]), list)


def test_empty_negative_set_is_an_error(toy_train):
    with pytest.raises(WorkbenchError, match="negative set 'none' is empty"):
        train_detector(toy_train, classes=["door"], options=FAST, progress=False,
                       negatives=ListDataset([], [], name="none"))


def test_images_too_small_for_negatives_are_an_error():
    img = np.zeros((40, 20, 3), np.uint8)
    ann = Annotation("a.png", 20, 40, [Box(1, 1, 18, 38, "door")])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(WorkbenchError, match="no negative windows"):
            train_detector(ListDataset([ann], [img], name="tiny"), classes=["door"],
                           options=AcfOptions(n_weak=(4,), model_ds=(64, 32)), progress=False)


def test_unknown_prior_mode_is_an_error(toy_train):
    with pytest.raises(WorkbenchError, match="prior must be one of"):
        train_detector(toy_train, classes=["door"], prior="layout", progress=False)


def test_prior_mode_uses_the_layout_channels_and_gating(toy_with_layouts):
    lds = toy_with_layouts
    det = train_detector(lds, classes=["door"], options=FAST, prior="prior", progress=False,
                         layouts="annotation")
    assert det.prior == "prior"
    n_feat = det.models[0].trees.fids.max()
    # 10 ACF channels, 3 face confidences, 3 line channels (AcfOptions.vp_lines, on by default)
    assert base_channels(det.options, "prior") == 16
    assert n_feat < 16 * np.prod(np.array(det.models[0].spec.model_ds_pad) // 4)
    img = lds.image(0)
    all_ceiling = np.full(img.shape[:2], 5, np.uint8)
    # no door on a ceiling: dropped by the hard gate, a quarter of the confidence by the soft
    assert det.with_options(gate_factor=0.0).detect(img, layout=all_ceiling) == []
    assert all(b.score <= 0.25 for b in det.detect(img, layout=all_ceiling))
    assert isinstance(det.detect(img, layout=lds.annotation(0).layout), list)


def test_matlab_options_map_to_stages():
    o = AcfOptions.from_matlab(num_stages=3, object_training_size=(100, 100),
                               negative_samples_factor=2, max_weak_learners=512, n_pos=50)
    assert o.n_weak == (32, 128, 512) and o.model_ds == (100, 100) and o.n_neg == 100


def test_unknown_option_in_a_model_file_is_an_error(toy_detector, tmp_path):
    toy_detector.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m.json").read_text())
    meta["options"]["casc_thresh"] = -1
    (tmp_path / "m.json").write_text(json.dumps(meta))
    with pytest.raises(WorkbenchError, match="did you mean 'casc_thr'"):
        load_detector(tmp_path / "m")


@pytest.mark.parametrize("name, prior", [("default", "prior"), ("fast", "raw")])
def test_shipped_models_load_detect_and_name_their_data(name, prior):
    from workbench.acf import SHIPPED_MODELS, shipped_model_path

    det = load_detector(name)
    assert name in SHIPPED_MODELS
    assert det.classes == ["door", "text", "sign"] and det.prior == prior
    assert det.options.vp_lines == (prior == "prior")
    assert shipped_model_path(name).stat().st_size < 10 * 2**20
    assert any("doordetect" in d for d in det.metadata["training_data"])
    img = toy_dataset(1, size=(240, 320), rng=9)[0].image
    boxes = det.detect(img)
    assert all(b.label in det.classes and 0 <= b.score <= 1 for b in boxes)


def test_none_loads_the_shipped_default_and_a_local_file_wins_over_a_name(toy_detector,
                                                                          tmp_path, monkeypatch):
    from workbench.acf import default_model_path, shipped_model_path

    assert default_model_path() == shipped_model_path("default")
    assert load_detector(None).prior == load_detector("default").prior == "prior"
    toy_detector.save(tmp_path / "fast")
    monkeypatch.chdir(tmp_path)
    assert load_detector("fast").classes == toy_detector.classes  # ./fast.npz, not shipped
    with pytest.raises(WorkbenchError, match="no shipped detector 'quick'.*default, fast"):
        shipped_model_path("quick")


def test_cross_validation_covers_every_image_once():
    from workbench.acf.evaluate import cross_validate

    ds = toy_dataset(12, classes=("door",), rng=3)
    res = cross_validate(ds, classes=["door"], k=2,
                         options=AcfOptions(n_weak=(4, 8), n_neg=200, n_acc_neg=400, n_jitter=0))
    assert res["door"].n_images == 12
    assert res["door"].n_gt == sum(len(a.boxes) for a in ds.annotations())
    with pytest.raises(WorkbenchError, match="k must be in 2..12"):
        cross_validate(ds, classes=["door"], k=1)
