"""How sure a test set makes an AP or LAMR: the bootstrap over test images.

A detection benchmark measures a detector on one sample of images. Drawing the
test images again with replacement (Efron's bootstrap, the image as the unit,
as the detections and boxes of one image are not independent) and measuring each
draw gives the spread the choice of test images alone would cause; its 2.5 and
97.5 percentiles are a 95 % percentile interval. Two detectors measured on the
*same* images are compared on the same draws (a paired bootstrap), so the
interval of their difference leaves out what the two share (easy and hard
images alike).

A draw needs no new matching: every detection keeps its match and its rank, and
an image drawn ``w`` times weighs its detections and ground-truth boxes ``w``
times. The weighted curves give exactly the AP and LAMR of the data set with that
image repeated ``w`` times (each copy's detections rank next to each other; the
envelope and the FPPI samples are the same) -- a test checks this against
:func:`workbench.metrics.evaluate_class` on repeated images.

What the interval does not hold: the spread of *training* (another seed of the
same recipe, other training scenes). On rendered text plates and signs that
spread is of the same order (docs/acf.md, "Recall of signs and text plates").

Examples
--------
>>> from workbench.annotation import Box
>>> from workbench.metrics import evaluate_class
>>> gt = [[Box(0, 0, 10, 10, "door")] for _ in range(20)]
>>> dt = [[Box(0, 0, 10, 10, "door", score=1.0 - i / 40)] for i in range(20)]
>>> dt[3] = [Box(50, 50, 9, 9, "door", score=0.99)]
>>> ev = evaluate_class(dt, gt, "door")
>>> round(ev.ap_voc, 3)  # one false positive ranked second, among 20 images
0.905
>>> lo, hi = ap_interval([RankedMatches.of(ev)])
>>> round(lo, 2), round(hi, 2)  # 20 test images: the AP could as well be 0.72 or 1
(0.72, 1.0)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.errors import WorkbenchError
from workbench.metrics.boxes import ap_voc, log_average_miss_rate

__all__ = ["RankedMatches", "resample_weights", "resampled_metrics", "ap_interval",
           "paired_ap_difference", "verdict", "compare_evaluations", "N_BOOT", "LEVEL"]

#: Draws of the test images (1000: for a roughly normal spread, the Monte Carlo error of
#: each percentile of a 95 % interval is about 0.09 of the AP's standard deviation).
N_BOOT = 1000
#: Coverage of the percentile intervals.
LEVEL = 0.95


@dataclass(frozen=True)
class RankedMatches:
    """What resampling needs of one class's evaluation.

    Attributes
    ----------
    image : (K,) int ndarray, the image of each ranked (non-ignored) detection
    tp : (K,) bool ndarray, whether it is a true positive
    gt_per_image : (N,) int ndarray, non-ignore ground-truth boxes per image
    counted : (N,) bool ndarray, whether the image counts in the false positives per image
    """

    image: np.ndarray
    tp: np.ndarray
    gt_per_image: np.ndarray
    counted: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.gt_per_image)
        if len(self.image) != len(self.tp) or len(self.counted) != n:
            raise WorkbenchError(
                f"ranked matches: {len(self.image)} image indices for {len(self.tp)} "
                f"detections, {len(self.counted)} counted flags for {n} images")
        if len(self.image) and (self.image.min() < 0 or self.image.max() >= n):
            raise WorkbenchError(f"ranked matches: an image index lies outside 0..{n - 1}")

    @property
    def n_images(self) -> int:
        return len(self.gt_per_image)

    @classmethod
    def of(cls, ev: Any) -> RankedMatches:
        """From a :class:`workbench.metrics.DetectionEval`."""
        return cls(np.asarray(ev.image, int), np.asarray(ev.tp, bool),
                   np.asarray(ev.gt_per_image, int), np.asarray(ev.counted, bool))

    def to_json(self) -> dict[str, list[int]]:
        """Compact lists for a JSON result (tp and counted as 0 / 1)."""
        return {"image": self.image.astype(int).tolist(), "tp": self.tp.astype(int).tolist(),
                "gt_per_image": self.gt_per_image.astype(int).tolist(),
                "counted": self.counted.astype(int).tolist()}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> RankedMatches:
        """The inverse of :meth:`to_json`; a missing or malformed field is a WorkbenchError."""
        try:
            return cls(np.asarray(d["image"], int).reshape(-1),
                       np.asarray(d["tp"], bool).reshape(-1),
                       np.asarray(d["gt_per_image"], int).reshape(-1),
                       np.asarray(d["counted"], bool).reshape(-1))
        except (KeyError, TypeError, ValueError) as e:
            raise WorkbenchError(f"ranked matches: malformed record ({e})") from e


def resample_weights(n_images: int, n_boot: int = N_BOOT, *, seed: int = 0) -> np.ndarray:
    """``(n_boot, n_images)`` int counts: how often each image is drawn in each draw.

    Each row is one draw of ``n_images`` images with replacement (multinomial with
    equal probabilities), so every row sums to ``n_images``.
    """
    if n_images < 1 or n_boot < 1:
        raise WorkbenchError(f"bootstrap needs >= 1 image and draw, got {n_images} images, "
                             f"{n_boot} draws")
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_images, np.full(n_images, 1.0 / n_images), size=n_boot)


def resampled_metrics(matches: RankedMatches, weights: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """AP (VOC) and LAMR (bbGt) of one class under each row of ``weights``.

    Returns ``(ap, lamr)``, each ``(n_boot,)``; NaN for a draw without ground truth.
    """
    weights = np.atleast_2d(weights)
    if weights.shape[1] != matches.n_images:
        raise WorkbenchError(f"weights for {weights.shape[1]} images, matches of "
                             f"{matches.n_images}")
    ap = np.full(len(weights), np.nan)
    lamr = np.full(len(weights), np.nan)
    tp = matches.tp.astype(float)
    for b, w in enumerate(weights):
        n_gt = float(w @ matches.gt_per_image)
        if n_gt <= 0:
            continue
        wd = w[matches.image].astype(float)
        keep = wd > 0
        wd, t = wd[keep], tp[keep]
        ctp = np.cumsum(wd * t)
        cfp = np.cumsum(wd * (1.0 - t))
        precision = ctp / np.maximum(ctp + cfp, 1e-12)
        recall = ctp / n_gt
        ap[b] = ap_voc(precision, recall)
        lamr[b] = log_average_miss_rate(cfp / max(float(w @ matches.counted), 1.0), recall)
    return ap, lamr


def _mean_ap(classes: Sequence[RankedMatches], weights: np.ndarray) -> np.ndarray:
    if not classes:
        raise WorkbenchError("bootstrap needs the ranked matches of at least one class")
    n = {m.n_images for m in classes}
    if len(n) != 1:
        raise WorkbenchError(f"the classes were evaluated on different numbers of images: "
                             f"{sorted(n)}")
    ap = np.stack([resampled_metrics(m, weights)[0] for m in classes])
    seen = np.isfinite(ap)  # a class drawn without ground truth sits that draw out
    n_seen = seen.sum(axis=0)
    total = np.where(seen, ap, 0.0).sum(axis=0)
    return np.where(n_seen > 0, total / np.maximum(n_seen, 1), np.nan)


def _percentiles(x: np.ndarray, level: float) -> tuple[float, float]:
    if not 0 < level < 1:
        raise WorkbenchError(f"level must be in (0, 1), got {level}")
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), float("nan")
    a = (1 - level) / 2
    lo, hi = np.quantile(x, [a, 1 - a])
    return float(lo), float(hi)


def ap_interval(classes: Sequence[RankedMatches], *, n_boot: int = N_BOOT,
                level: float = LEVEL, seed: int = 0) -> tuple[float, float]:
    """Percentile interval of the mean AP (VOC) over ``classes`` (one evaluation's classes,
    all on the same test images, drawn together)."""
    w = resample_weights(classes[0].n_images if classes else 0, n_boot, seed=seed)
    return _percentiles(_mean_ap(classes, w), level)


def paired_ap_difference(a: Sequence[RankedMatches], b: Sequence[RankedMatches], *,
                         n_boot: int = N_BOOT, level: float = LEVEL, seed: int = 0
                         ) -> tuple[float, float]:
    """Percentile interval of ``mean AP(b) - mean AP(a)`` over the same draws of the images.

    ``a`` and ``b`` are two evaluations on the same test images in the same order
    (for example two prior modes of one experiment); a different number of images
    is a WorkbenchError.
    """
    if not a or not b or a[0].n_images != b[0].n_images:
        raise WorkbenchError("a paired bootstrap needs two evaluations on the same images; got "
                             f"{a[0].n_images if a else 0} and {b[0].n_images if b else 0} images")
    w = resample_weights(a[0].n_images, n_boot, seed=seed)
    return _percentiles(_mean_ap(b, w) - _mean_ap(a, w), level)


def verdict(lo: float, hi: float) -> str:
    """What a paired interval of ``b - a`` says: ``gain`` (it lies above 0), ``loss``
    (below 0) or ``not resolved by the test set`` (it holds 0)."""
    return "gain" if lo > 0 else "loss" if hi < 0 else "not resolved by the test set"


def compare_evaluations(a: Mapping[str, Any], b: Mapping[str, Any], *, n_boot: int = N_BOOT,
                        level: float = LEVEL, seed: int = 0) -> dict[str, Any]:
    """Two detectors' per-class evaluations on the same test images, compared pairwise.

    ``a`` and ``b`` map class names to :class:`workbench.metrics.DetectionEval` (as
    :func:`workbench.metrics.evaluate_detections` and
    :func:`workbench.acf.evaluate.evaluate_detector` return them). Every class that
    both evaluated and that has ground truth gets, under ``"classes"``, ``ap_a``,
    ``ap_b``, ``difference`` (``ap_b - ap_a``), its paired interval ``difference_95``
    and the :func:`verdict`; ``"mean"`` holds the same for the mean AP over those
    classes (all drawn together, as :func:`paired_ap_difference` does).

    Raises
    ------
    WorkbenchError
        When no class is in both with ground truth, or the two were evaluated on
        different numbers of images.

    Examples
    --------
    >>> from workbench.annotation import Box
    >>> from workbench.metrics import evaluate_class
    >>> gt = [[Box(0, 0, 10, 10, "door")] for _ in range(30)]
    >>> good = [[Box(0, 0, 10, 10, "door", score=1.0)] for _ in range(30)]
    >>> bad = [[Box(40, 40, 9, 9, "door", score=2.0), *g] for g in good[:15]] + good[15:]
    >>> # 15 false positives above every door: AP 30 / 45
    >>> out = compare_evaluations({"door": evaluate_class(bad, gt, "door")},
    ...                           {"door": evaluate_class(good, gt, "door")})
    >>> door = out["classes"]["door"]
    >>> round(door["difference"], 3), door["verdict"]
    (0.333, 'gain')
    """
    classes = [c for c in a if c in b and a[c].n_gt > 0 and b[c].n_gt > 0]
    if not classes:
        raise WorkbenchError(f"no class with ground truth in both evaluations (first: "
                             f"{sorted(a)}, second: {sorted(b)})")
    ma = {c: RankedMatches.of(a[c]) for c in classes}
    mb = {c: RankedMatches.of(b[c]) for c in classes}

    def row(names: list[str], ap_a: float, ap_b: float) -> dict[str, Any]:
        lo, hi = paired_ap_difference([ma[c] for c in names], [mb[c] for c in names],
                                      n_boot=n_boot, level=level, seed=seed)
        return {"ap_a": ap_a, "ap_b": ap_b, "difference": ap_b - ap_a,
                "difference_95": [lo, hi], "verdict": verdict(lo, hi)}

    return {"classes": {c: row([c], float(a[c].ap_voc), float(b[c].ap_voc)) for c in classes},
            "mean": row(classes, float(np.mean([a[c].ap_voc for c in classes])),
                        float(np.mean([b[c].ap_voc for c in classes])))}
