"""The line channels of ``prior`` mode (``AcfOptions.vp_lines``): segments per direction."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.detect import base_channels
from workbench.acf.prior import (
    N_LINE_CHANNELS,
    N_PRIOR_CHANNELS,
    line_channels,
    prior_stack,
    recover_line_channels,
)
from workbench.acf.toy import toy_dataset
from workbench.datasets import load
from workbench.errors import WorkbenchError

FAST = AcfOptions(n_weak=(8, 32), n_neg=400, n_acc_neg=800, n_jitter=1, vp_lines=True)


def test_each_segment_is_drawn_into_the_channel_of_its_vanishing_direction():
    segs = np.array([[5, 2, 5, 30], [2, 10, 30, 12], [3, 3, 20, 25], [0, 35, 39, 35]])
    ch = line_channels(segs, np.array([0, 1, 2, -1]), (40, 40), width=1)
    assert ch.shape == (40, 40, N_LINE_CHANNELS) and ch.dtype == np.float32
    assert set(np.unique(ch)) == {0.0, 1.0}
    assert ch[2:31, 5, 0].all() and ch[..., 0].sum() == 29  # the vertical segment only
    assert ch[10:13, 2:31, 1].sum() >= 28 and ch[..., 1][:, :2].sum() == 0
    assert ch[3, 3, 2] == 1 and ch[25, 20, 2] == 1
    assert ch[35].sum() == 0  # a segment of no vanishing direction is not drawn
    wide = line_channels(segs[:1], np.array([0]), (40, 40), width=3)
    assert wide[..., 0].sum() > 2.5 * ch[..., 0].sum()


def test_a_rendered_corridor_has_vertical_and_horizontal_line_channels(monkeypatch):
    import workbench.layout.lines as lines

    img = load("synth:doors?n=1&seed=3&width=320&height=240")[0].image
    ch = recover_line_channels(img)
    assert ch.shape == img.shape[:2] + (N_LINE_CHANNELS,)
    assert ch[..., 0].mean() > 0.005  # door frames, wall corners
    assert ch[..., 1:].sum() > 0
    # the segments are kept per image: a second call draws them without finding them again
    monkeypatch.setattr(lines, "detect_lines", lambda *a, **k: pytest.fail("lines found again"))
    np.testing.assert_array_equal(recover_line_channels(img), ch)


def test_an_image_without_lines_has_empty_line_channels():
    flat = np.full((120, 160, 3), 128, np.uint8)
    assert not recover_line_channels(flat).any()


def test_prior_stack_appends_the_line_channels_after_the_face_confidences():
    img = load("synth:doors?n=1&seed=3&width=320&height=240")[0].image
    conf = np.zeros(img.shape[:2] + (6,), np.float32)
    conf[..., 2] = 1.0
    base = prior_stack(img, conf)
    both = prior_stack(img, conf, vp_lines=True)
    assert base.shape[2] == N_PRIOR_CHANNELS
    assert both.shape[2] == N_PRIOR_CHANNELS + N_LINE_CHANNELS
    np.testing.assert_array_equal(both[..., :N_PRIOR_CHANNELS], base)
    np.testing.assert_array_equal(both[..., N_PRIOR_CHANNELS:], recover_line_channels(img))
    assert base_channels(FAST, "prior") == 16 and base_channels(FAST, "raw") == 10


def test_a_prior_detector_with_line_channels_trains_detects_and_round_trips(toy_with_layouts,
                                                                            tmp_path):
    lds = toy_with_layouts
    det = train_detector(lds, classes=["door"], options=FAST, prior="prior", progress=False,
                         layouts="annotation")
    img, layout = lds.image(0), lds.annotation(0).layout
    prepared, extra, _ = det.prepare(img, layout)
    assert extra.shape[2] == 6
    assert det.pyramid(prepared, extra).data[0].shape[0] == 16
    cells = np.prod(np.array(det.models[0].spec.model_ds_pad) // 4)
    assert det.models[0].trees.fids.max() < 16 * cells
    again = load_detector(det.save(tmp_path / "lines"))
    assert again.options.vp_lines
    assert ([(b.xywh, b.score) for b in det.detect(img, layout=layout)]
            == [(b.xywh, b.score) for b in again.detect(img, layout=layout)])


def test_the_raw_mode_ignores_line_channels_and_saves_that():
    det = train_detector(toy_dataset(12, classes=("door",), rng=0), classes=["door"],
                         options=FAST, prior="raw", progress=False)
    assert not det.options.vp_lines
    assert base_channels(det.options, "raw") == 10


def test_vp_lines_must_be_a_boolean():
    with pytest.raises(WorkbenchError, match="vp_lines must be true or false"):
        AcfOptions(vp_lines=1)


def test_line_channels_are_the_prior_modes_default_and_old_files_load_without(tmp_path,
                                                                             toy_with_layouts):
    import json

    assert AcfOptions().vp_lines
    det = train_detector(toy_with_layouts, classes=["door"], options=replace(FAST, vp_lines=False),
                         prior="prior", progress=False, layouts="annotation")
    path = det.save(tmp_path / "old")
    meta = json.loads((tmp_path / "old.json").read_text())
    del meta["options"]["vp_lines"]  # a prior-mode file written before the option existed
    (tmp_path / "old.json").write_text(json.dumps(meta))
    old = load_detector(path)
    assert not old.options.vp_lines and base_channels(old.options, "prior") == 13
    img, layout = toy_with_layouts.image(1), toy_with_layouts.annotation(1).layout
    assert ([(b.xywh, b.score) for b in old.detect(img, layout=layout)]
            == [(b.xywh, b.score) for b in det.detect(img, layout=layout)])



def test_a_prior_training_recovers_each_layout_once_without_a_cache_folder(monkeypatch):
    import workbench.acf.train as train
    import workbench.layout as layout
    from workbench.acf import layout_cache

    monkeypatch.delenv(layout_cache.ENV, raising=False)
    layout_cache.set_directory(None)
    calls = []
    real = layout.recover
    monkeypatch.setattr(layout, "recover", lambda image, **k: calls.append(1) or real(image, **k))
    small = train._Images.__init__
    # memory budgets too small for any image, as for 900 images of 640 x 480: every
    # stage prepares every image again and finds no layout in memory
    monkeypatch.setattr(train._Images, "__init__",
                        lambda self, *a, **k: small(self, *a, **{**k, "cache_mb": 0.01,
                                                                 "prepared_mb": 0.01}))
    conf = train.recover_confidences
    monkeypatch.setattr(train, "recover_confidences",
                        lambda img, **k: conf(img, **k, cache_size=0))
    ds = toy_dataset(8, classes=("door",), size=(120, 160), rng=2)
    imgs = [ds.image(i) for i in range(len(ds))]
    train_detector(ds, classes=["door"], options=replace(FAST, n_weak=(4, 8)), prior="prior",
                   progress=False)
    assert len(calls) == len({img.tobytes() for img in imgs})  # once per image, not per stage
    assert layout_cache.directory() is None  # the temporary folder is gone again
