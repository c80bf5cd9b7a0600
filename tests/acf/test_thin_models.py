"""Thin-object models (``AcfOptions.thin_stretch``): windows on the horizontally stretched image."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.detect import Detector
from workbench.acf.options import options_from_dict
from workbench.acf.thin import StretchedDataset, add_thin_models, stretch_image, thin_image_indices
from workbench.acf.toy import toy_dataset
from workbench.acf.train import calibrate_cascade
from workbench.annotation import Annotation, Box, LayoutAnnotation
from workbench.datasets.base import ListDataset
from workbench.errors import WorkbenchError

FAST = AcfOptions(n_weak=(8, 32), n_neg=400, n_acc_neg=800, n_jitter=1)


def _key(b: Box) -> tuple:
    return tuple(np.round([b.x, b.y, b.w, b.h, b.score], 6))


def test_stretch_image_stretches_images_and_channel_stacks_horizontally():
    img = np.random.default_rng(0).integers(0, 255, (30, 40, 3), np.uint8)
    assert stretch_image(img, 3.0).shape == (30, 120, 3)
    stack = np.random.default_rng(1).random((30, 40, 6)).astype(np.float32)
    out = stretch_image(stack, 2.5)
    assert out.shape == (30, 100, 6)
    np.testing.assert_allclose(out[..., 4:], stretch_image(stack[..., 4:], 2.5), atol=1e-6)
    # a column of the stretched image at the centre of an original one is that column
    np.testing.assert_allclose(stretch_image(stack, 3.0)[:, 3 * 10 + 1], stack[:, 10], atol=1e-6)


def test_a_stretched_data_set_keeps_the_thin_boxes_and_ignores_the_others():
    a = Annotation("a.png", 100, 80, [Box(10, 5, 8, 60, label="door"),
                                      Box(40, 5, 30, 60, label="door"),
                                      Box(80, 5, 5, 40, label="door", ignore=True)],
                   labelled=["door"], layout=LayoutAnnotation(label_map=np.zeros((80, 100),
                                                                                np.uint8)))
    ds = ListDataset([a], [np.zeros((80, 100, 3), np.uint8)], name="one")
    st = StretchedDataset(ds, 3.0, 0.2)
    b = st.annotation(0)
    assert (b.width, b.height, b.labelled, b.layout) == (300, 80, ["door"], None)
    assert [(x.x, x.w, x.ignore) for x in b.boxes] == [(30, 24, False), (120, 90, True),
                                                      (240, 15, True)]
    assert st.image(0).shape == (80, 300, 3) and st.name == "one stretched x3"
    assert len(st) == 1


@pytest.fixture(scope="module")
def thin_toy():
    """Toy doors from edge-on (w/h 0.1) to frontal (0.5), and a detector with thin models."""
    ds = toy_dataset(40, classes=("door",), size=(160, 200), door_aspects=(0.1, 0.5), rng=3)
    det = train_detector(ds, classes=["door"], options=replace(FAST, thin_stretch=3.0),
                         progress=False, rng=0, n_jobs=1)
    return ds, det


def test_training_with_thin_stretch_adds_models_trained_on_the_stretched_thin_boxes(thin_toy):
    ds, det = thin_toy
    thin = [m for m in det.models if m.spec.stretch == 3.0]
    assert thin and det.stretches == [3.0]
    info = det.metadata["thin"]
    assert info["stretch"] == 3.0 and info["n_models"] == len(thin) <= 2  # thin_shapes 2
    n_thin = sum(1 for a in ds.annotations() for b in a.boxes if b.w / b.h < 0.2)
    assert info["boxes"]["door"] == n_thin > 8
    # the windows are in stretched pixels: three times the aspect of the thin boxes
    assert all(0.15 < m.spec.aspect < 0.75 for m in thin)
    # by default only the images holding a thin box are stretched and mined
    holding = [i for i, a in enumerate(ds.annotations()) if any(b.w / b.h < 0.2 for b in a.boxes)]
    assert info["n_images"] == len(holding) < len(ds)
    # the image's own pyramid is that of the other models
    plain = replace(det, models=[m for m in det.models if m.spec.stretch == 1.0])
    assert det.min_ds == plain.min_ds and det.pad == plain.pad


def test_thin_models_scan_the_stretched_image_and_their_boxes_come_back_divided(thin_toy):
    ds, det = thin_toy
    # no NMS (an overlap above 1 suppresses nothing): every window of both groups is returned
    every = det.with_options(nms_overlap=1.0, max_detections=10**6)
    main = replace(every, models=[m for m in det.models if m.spec.stretch == 1.0])
    thin_alone = replace(every, models=[replace(m, spec=replace(m.spec, stretch=1.0))
                                        for m in det.models if m.spec.stretch == 3.0])
    img = ds.image(1)
    got = sorted(_key(b) for b in every.detect(img))
    want = [b for b in main.detect(img)]
    want += [Box(b.x / 3, b.y, b.w / 3, b.h, label=b.label, score=b.score)
             for b in thin_alone.detect(stretch_image(img, 3.0))]
    assert got == sorted(_key(b) for b in want)
    assert all(0 <= b.x and b.x + b.w <= img.shape[1] + 1e-6 for b in every.detect(img))


def test_a_model_with_thin_models_saves_and_loads_with_their_stretch(thin_toy, tmp_path):
    ds, det = thin_toy
    det.save(tmp_path / "m")
    back = load_detector(tmp_path / "m.npz")
    assert [m.spec for m in back.models] == [m.spec for m in det.models]
    img = ds.image(2)
    assert [_key(b) for b in back.detect(img)] == [_key(b) for b in det.detect(img)]
    # model files from before thin models: every window on the image itself
    assert all(m.spec.stretch == 1.0 for m in load_detector().models)


def test_prior_mode_thin_models_see_the_layout_stretched_with_the_image():
    base = toy_dataset(24, classes=("door",), size=(160, 200), door_aspects=(0.1, 0.3), rng=5)
    anns = []
    for a in base.annotations():
        lm = np.full((a.height, a.width), 3, np.uint8)
        lm[: a.height // 10] = 5
        anns.append(replace(a, layout=LayoutAnnotation(label_map=lm)))
    ds = ListDataset(anns, [base.image(i) for i in range(len(base))], name="thin-layout")
    det = train_detector(ds, classes=["door"], options=replace(FAST, thin_stretch=2.0,
                                                               vp_lines=False),
                         prior="prior", layouts="annotation", progress=False, rng=0, n_jobs=1)
    assert det.stretches == [2.0] and det.prior == "prior"
    conf = np.zeros((160, 200, 6), np.float32)
    conf[..., 3] = 1
    boxes = det.detect(ds.image(0), layout=conf)
    assert all(0 <= b.x and b.x + b.w <= 200 + 1e-6 for b in boxes)


def test_no_thin_boxes_leave_the_detector_as_it_is_and_bad_values_are_refused(toy_detector,
                                                                              toy_train):
    same = add_thin_models(toy_detector, toy_train, stretch=3.0, max_aspect=0.05)
    assert same.models == toy_detector.models and "skipped" in same.metadata["thin"]
    with pytest.raises(WorkbenchError, match="stretch must be a number > 1"):
        add_thin_models(toy_detector, toy_train, stretch=1.0)
    with pytest.raises(WorkbenchError, match="thin_stretch must be None or a number"):
        AcfOptions(thin_stretch=0.5)
    with pytest.raises(WorkbenchError, match="thin_aspect must be in"):
        AcfOptions(thin_aspect=0)
    data = AcfOptions().to_dict()
    for k in ("thin_stretch", "thin_aspect"):
        data.pop(k)
    assert options_from_dict(data).thin_stretch is None


def test_thin_images_picks_the_images_with_a_thin_box_of_the_classes():
    boxes = [[Box(0, 0, 5, 50, label="door")], [Box(0, 0, 30, 50, label="door")],
             [Box(0, 0, 5, 50, label="sign")], [Box(0, 0, 5, 50, label="door", ignore=True),
                                               Box(9, 0, 40, 50, label="door")], []]
    anns = [Annotation(f"{i}.png", 60, 60, b, labelled=["door", "sign"])
            for i, b in enumerate(boxes)]
    ds = ListDataset(anns, [np.zeros((60, 60, 3), np.uint8)] * len(anns), name="five")
    assert thin_image_indices(ds, ["door"], 0.2) == [0, 3]
    assert thin_image_indices(ds, ["door", "sign"], 0.2) == [0, 2, 3]
    assert thin_image_indices(ds, ["door"], 0.05) == []


def test_thin_images_all_trains_on_every_image_and_bad_choices_are_refused(thin_toy):
    ds, det = thin_toy
    main = replace(det, models=[m for m in det.models if m.spec.stretch == 1.0])
    every = add_thin_models(main, ds, stretch=3.0, images="all", rng=0, n_jobs=1)
    assert every.metadata["thin"]["n_images"] == len(ds) and every.stretches == [3.0]
    with pytest.raises(WorkbenchError, match="images must be 'thin' or 'all'"):
        add_thin_models(main, ds, images="some")
    with pytest.raises(WorkbenchError, match="thin_images must be 'thin' or 'all'"):
        AcfOptions(thin_images="some")
    with pytest.raises(WorkbenchError, match="thin_shapes must be None or an integer"):
        AcfOptions(thin_shapes=0)
    # model files from before the options: thin models on every image, n_shapes's rule
    data = AcfOptions(thin_stretch=3.0).to_dict()
    data.pop("thin_images")
    data.pop("thin_shapes")
    back = options_from_dict(data)
    assert (back.thin_images, back.thin_shapes) == ("all", None)


def test_calibrate_cascade_refuses_a_detector_with_thin_models(thin_toy):
    ds, det = thin_toy
    with pytest.raises(WorkbenchError, match="thin-object models"):
        calibrate_cascade(det, ds)
    assert isinstance(det, Detector)


def test_fit_box_regression_refits_thin_models_on_the_stretched_images(thin_toy):
    from workbench.acf import fit_box_regression
    from workbench.acf.regression import RegressionOptions

    ds, det = thin_toy
    again = fit_box_regression(det, ds, options=RegressionOptions(criterion="mean_iou"),
                               n_jobs=1)
    assert [m.spec for m in again.models] == [m.spec for m in det.models]  # order, stretch
    reports = again.metadata["box_regression"]["models"]
    assert len(reports) == len(det.models)
    thin = [k for k, m in enumerate(again.models) if m.spec.stretch != 1]
    assert thin and any(again.models[k].regressor is not None for k in thin)
    for k in thin:  # features of the stretched pyramid: a plain one would not fit
        if again.models[k].regressor is not None:
            assert reports[k]["kept"] and again.models[k].regressor.n_train > 0
    img = ds.image(0)
    assert isinstance(again.detect(img), list)  # a regressor of the wrong pyramid raises
