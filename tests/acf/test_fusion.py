"""Fusing an ensemble's detections (``AcfOptions.ensemble_fusion``, workbench.acf.fusion)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.detect import nms
from workbench.acf.fusion import fuse_members
from workbench.errors import WorkbenchError

SMALL = AcfOptions(n_weak=(4, 8), n_neg=100, n_acc_neg=200, n_jitter=1)


def _iou(a, b):
    """IoU of two (x, y, w, h) boxes, written out."""
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def _mean_reference(b, p, member, n, match_iou=0.5, overlap=0.65):
    """The ``mean`` rule box by box: each member's NMS, support, NMS of the means."""
    cand = []
    for m in range(n):
        idx = np.nonzero(member == m)[0]
        cand += [int(idx[i]) for i in nms(b[idx], p[idx], overlap=overlap)]
    fused = []
    for i in cand:
        total = 0.0
        for m in range(n):
            best = [p[j] for j in cand if member[j] == m
                    and (j == i or _iou(b[i], b[j]) >= match_iou)]
            total += max(best, default=0.0)
        fused.append(total / n)
    fused = np.array(fused)
    order = nms(b[cand], fused, overlap=overlap) if cand else np.zeros(0, int)
    return [cand[k] for k in order], fused[order]


boxes = st.lists(st.tuples(st.integers(0, 60), st.integers(0, 60), st.integers(4, 30),
                           st.integers(4, 30), st.floats(0.01, 1.0), st.integers(0, 2)),
                 min_size=0, max_size=25)


@settings(max_examples=60, deadline=None)
@given(boxes)
def test_mean_fusion_matches_a_box_by_box_reference(rows):
    b = np.array([r[:4] for r in rows], float).reshape(-1, 4)
    p = np.array([r[4] for r in rows], float)
    member = np.array([r[5] for r in rows], np.int64)
    keep, fused = fuse_members(b, p, member, 3, fusion="mean")
    ref_keep, ref_fused = _mean_reference(b, p, member, 3)
    assert keep.tolist() == ref_keep
    assert fused == pytest.approx(ref_fused)
    # a mean of confidences: in [0, 1], and no box above the best of its member's
    assert np.all((fused >= 0) & (fused <= 1 + 1e-12))
    assert np.all(fused <= p[keep].max(initial=0) + 1e-12)


@settings(max_examples=40, deadline=None)
@given(boxes)
def test_pooling_and_one_member_are_plain_nms(rows):
    b = np.array([r[:4] for r in rows], float).reshape(-1, 4)
    p = np.array([r[4] for r in rows], float)
    keep, fused = fuse_members(b, p, np.array([r[5] for r in rows], np.int64), 3,
                               fusion="pool", max_keep=10)
    assert keep.tolist() == nms(b, p, max_keep=10).tolist()
    assert fused.tolist() == p[keep].tolist()
    one, fused = fuse_members(b, p, np.zeros(len(b), np.int64), 1, fusion="mean")
    assert one.tolist() == nms(b, p).tolist() and fused.tolist() == p[one].tolist()


def test_agreement_outranks_one_members_higher_box():
    b = np.array([[0, 0, 10, 20], [1, 0, 10, 20], [2, 1, 10, 20], [50, 0, 10, 20]], float)
    p = np.array([0.5, 0.6, 0.4, 0.9])  # three members agree left; member 2 alone right
    keep, fused = fuse_members(b, p, np.array([0, 1, 2, 2]), 3, fusion="mean")
    assert keep.tolist() == [0, 3]  # an agreed box (the tie to member 0's), then the lone one
    assert fused == pytest.approx([0.5, 0.3])  # (0.5 + 0.6 + 0.4) / 3 and 0.9 / 3
    keep, _ = fuse_members(b, p, np.array([0, 1, 2, 2]), 3, fusion="pool")
    assert keep[0] == 3


def test_bad_fusion_input_is_refused():
    b, p = np.zeros((2, 4)) + 5, np.array([0.5, 0.4])
    with pytest.raises(WorkbenchError, match="fusion must be"):
        fuse_members(b, p, np.array([0, 1]), 2, fusion="max")
    with pytest.raises(WorkbenchError, match="one score and member per box"):
        fuse_members(b, p[:1], np.array([0, 1]), 2)
    with pytest.raises(WorkbenchError, match="at least one member"):
        fuse_members(b, p, np.array([0, 0]), 0)
    with pytest.raises(WorkbenchError, match="member indices"):
        fuse_members(b, p, np.array([0, 2]), 2)
    with pytest.raises(WorkbenchError, match="ensemble_fusion"):
        AcfOptions(ensemble_fusion="max")


@pytest.fixture(scope="module")
def ensemble(toy_train):
    return train_detector(toy_train.subset(range(12)), classes=["door"],
                          options=replace(SMALL, n_ensemble=2), progress=False, rng=3,
                          n_jobs=1)


def test_each_model_knows_its_member_and_the_file_keeps_it(ensemble, tmp_path):
    counts = [e["n_models"] for e in ensemble.metadata["ensemble"]]
    assert [m.member for m in ensemble.models] == [0] * counts[0] + [1] * counts[1]
    assert ensemble.n_members == 2
    path = ensemble.save(tmp_path / "ens.npz")
    assert [m.member for m in load_detector(path).models] == [m.member for m in ensemble.models]
    # a file from before the field: the members from the ensemble's model counts
    meta = json.loads(path.with_suffix(".json").read_text())
    for m in meta["models"]:
        del m["member"]
    path.with_suffix(".json").write_text(json.dumps(meta))
    assert [m.member for m in load_detector(path).models] == [m.member for m in ensemble.models]
    for m in meta["models"]:
        m["member"] = -1
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(WorkbenchError, match="member indices must be >= 0") as e:
        load_detector(path)
    assert "ens.json" in str(e.value)  # the file is named


def test_mean_fusion_scores_the_members_agreement(ensemble, toy_train):
    image = toy_train[0].image
    assert ensemble.options.ensemble_fusion == "mean"  # the default
    pooled = ensemble.with_options(ensemble_fusion="pool").detect(image)
    mean = ensemble.detect(image)
    assert pooled and mean
    # each fused confidence is a mean of two members' confidences, so at most the best
    assert max(b.score for b in mean) <= max(b.score for b in pooled) + 1e-9
    assert all(0 <= b.score <= 1 for b in mean)
    # one member alone: the same boxes under either rule
    first = replace(ensemble, models=[m for m in ensemble.models if m.member == 0])
    assert first.n_members == 1
    assert first.detect(image) == first.with_options(ensemble_fusion="pool").detect(image)
