"""Bounding-box regression for ACF windows: ridge regression to (dx, dy, dw, dh).

An ACF window has the fixed aspect of its model, but real doors span w/h from
about 0.1 to 0.8: a 0.35 window on a 0.15 door overlaps it with IoU under 0.5
however well it is placed. Dollár's toolbox places the model window and stops;
Felzenszwalb et al.'s DPM [1]_ (section 4.3, "bounding box prediction") and
R-CNN [2]_ (appendix C) learn a linear map from the window to the object box.
We do the same from the window's aggregated channel features: for each aspect
model, ridge regression from the window's channels, summed over
``pool x pool`` cells, to the R-CNN targets

    dx = (x_g - x_w) / w_w,  dy = (y_g - y_h) / h_w,
    dw = log(w_g / w_w),     dh = log(h_g / h_w)

(centres x, y; sizes w, h; ``g`` the ground truth, ``w`` the window). The
training windows are the pyramid windows of the trained model around each
training box (IoU >= ``min_iou``), read from the same (approximated, padded)
pyramid the detector scans, so that training and test features agree.
Predicted offsets are clipped to the range seen in training.

A regressor is kept only where it helps on images it was not fit on: the ridge
penalty is chosen by cross-validation over the training images (or their
groups, e.g. the walks of a video), and by default judged the way PASCAL's AP
sees a box, by its best-scoring windows: the fraction of held-out boxes whose
``n_top`` highest-scoring windows overlap them by at least ``hit_iou``
(``criterion="top_hits"``). The mean IoU of all windows near a box
(``criterion="mean_iou"``, the criterion before the twenty-second session)
rose on exit signs while the top windows, already on the sign, were moved off
it: over new walks the regressors it kept lowered AP from 0.831 to 0.757
(docs/acf.md, "Twenty-second session").

References
----------
.. [1] P. Felzenszwalb, R. Girshick, D. McAllester, D. Ramanan, "Object Detection
   with Discriminatively Trained Part-Based Models", IEEE TPAMI 32(9), 2010.
.. [2] R. Girshick, J. Donahue, T. Darrell, J. Malik, "Rich feature hierarchies
   for accurate object detection and semantic segmentation", CVPR 2014.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from workbench.acf.pyramid import Pyramid
from workbench.acf.shapes import ShapeSpec
from workbench.errors import WorkbenchError

__all__ = [
    "RegressionOptions",
    "BoxRegressor",
    "encode_boxes",
    "decode_boxes",
    "window_features",
    "windows_near",
    "detections_near",
    "fit_regressor",
    "clip_boxes",
    "fit_detector_regressors",
    "select_regressor",
    "top_hits",
    "CRITERIA",
]

#: Held-out criteria of :func:`select_regressor` (see :class:`RegressionOptions`).
CRITERIA = ("top_hits", "mean_iou")
#: Box ids of training windows are ``image * _MAX_BOXES + box``.
_MAX_BOXES = 1 << 20


@dataclass(frozen=True)
class RegressionOptions:
    """Options of the box regressor.

    Attributes
    ----------
    alpha : float
        Ridge penalty on the standardised features (100; large: the features are
        hundreds of correlated cell sums and real sets have a few hundred boxes).
    pool : int
        Cells summed per feature along each axis (2): a 25x12-cell window of 10
        channels gives 10x13x6 = 780 features.
    min_iou : float
        Detections on the training images that overlap a training box by at least
        this are training windows (0.3), as in DPM's bounding-box prediction.
    near_iou : float
        Also every pyramid window overlapping a training box by at least this,
        so that boxes the detector misses on its training images contribute too
        (1 = detections only, the default: on held-out toy doors, detections
        only gave AP 0.81 at IoU 0.8 against 0.68 with ``near_iou`` 0.5 and 0.69
        without regression).
    n_per_box : int
        At most this many training windows per box, aspect model and source (24).
    alphas : tuple of float or None
        Ridge penalties tried by :func:`select_regressor` with cross-validation
        grouped by training image (None: use ``alpha`` without selection).
    min_gain : float
        Keep a regressor only if it raises the held-out criterion by at least
        this (0.01); otherwise the model keeps its window (on real doors with ~100
        training images the plain ridge map lowered the held-out IoU, see
        docs/acf.md "Real doors").
    criterion : str
        What the cross-validation measures on the held-out windows: ``"top_hits"``
        (the default) the fraction of boxes whose ``n_top`` best-scoring windows
        reach IoU ``hit_iou`` after regression (a box counts the fraction of its top
        windows that do), ties broken by their mean IoU; a regressor is kept if it
        raises that fraction by ``min_gain``, or keeps it and raises the top
        windows' mean IoU by ``min_gain``. ``"mean_iou"``: the mean
        IoU of all training windows (the criterion of models trained before the
        twenty-second session; their sampling of windows is unchanged with it).
    hit_iou : float
        IoU at which a top window is a hit (0.5: PASCAL's match of a detection).
    n_top : int
        Best-scoring windows per box that ``"top_hits"`` judges (3); they are
        always among the box's training windows.
    """

    alpha: float = 100.0
    alphas: tuple[float, ...] | None = (10.0, 100.0, 1000.0, 10000.0)
    min_gain: float = 0.01
    pool: int = 2
    min_iou: float = 0.3
    near_iou: float = 1.0
    n_per_box: int = 24
    criterion: str = "top_hits"
    hit_iou: float = 0.5
    n_top: int = 3

    def __post_init__(self) -> None:
        if not self.alpha > 0:
            raise WorkbenchError(f"RegressionOptions.alpha must be > 0, got {self.alpha!r}")
        if not (isinstance(self.pool, int) and self.pool >= 1):
            raise WorkbenchError(f"RegressionOptions.pool must be an int >= 1, got {self.pool!r}")
        if not 0 < self.min_iou < 1:
            raise WorkbenchError(f"RegressionOptions.min_iou must be in (0, 1), "
                                 f"got {self.min_iou!r}")
        if self.alphas is not None:
            object.__setattr__(self, "alphas", tuple(float(a) for a in self.alphas))
            if not self.alphas or min(self.alphas) <= 0:
                raise WorkbenchError(f"RegressionOptions.alphas must be positive penalties, "
                                     f"got {self.alphas!r}")
        if not 0 < self.near_iou <= 1:
            raise WorkbenchError(f"RegressionOptions.near_iou must be in (0, 1], "
                                 f"got {self.near_iou!r}")
        if not self.n_per_box >= 1:
            raise WorkbenchError(f"RegressionOptions.n_per_box must be >= 1, "
                                 f"got {self.n_per_box!r}")
        if self.criterion not in CRITERIA:
            raise WorkbenchError(f"RegressionOptions.criterion must be one of {CRITERIA}, "
                                 f"got {self.criterion!r}")
        if not 0 < self.hit_iou < 1:
            raise WorkbenchError(f"RegressionOptions.hit_iou must be in (0, 1), "
                                 f"got {self.hit_iou!r}")
        if not (isinstance(self.n_top, int) and 1 <= self.n_top <= self.n_per_box):
            raise WorkbenchError(f"RegressionOptions.n_top must be an int in [1, n_per_box], "
                                 f"got {self.n_top!r}")


def encode_boxes(windows: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """R-CNN offsets from windows to target boxes (both (n, 4) x, y, w, h) -> (n, 4).

    Examples
    --------
    >>> encode_boxes(np.array([[0, 0, 10, 20.0]]), np.array([[2, 0, 5, 20.0]])).round(3)
    array([[-0.05 ,  0.   , -0.693,  0.   ]])
    """
    w = np.asarray(windows, float).reshape(-1, 4)
    g = np.asarray(targets, float).reshape(-1, 4)
    if len(w) != len(g):
        raise WorkbenchError(f"encode_boxes needs as many windows as targets, got {len(w)} "
                             f"and {len(g)}")
    if np.any(w[:, 2:] <= 0) or np.any(g[:, 2:] <= 0):
        raise WorkbenchError("encode_boxes needs boxes of positive width and height")
    dx = (g[:, 0] + g[:, 2] / 2 - w[:, 0] - w[:, 2] / 2) / w[:, 2]
    dy = (g[:, 1] + g[:, 3] / 2 - w[:, 1] - w[:, 3] / 2) / w[:, 3]
    return np.stack([dx, dy, np.log(g[:, 2] / w[:, 2]), np.log(g[:, 3] / w[:, 3])], axis=1)


def paired_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of each box of ``a (n, 4)`` with the box of ``b (n, 4)`` in the same row -> (n,).

    ``np.diag(box_iou(a, b))`` without the (n, n) matrix: the regressor's training
    windows number tens of thousands at the thesis's 900 images, and the full matrix
    (with its temporaries) ran a 24 GB machine out of memory.

    Examples
    --------
    >>> paired_iou(np.array([[0, 0, 2, 2], [0, 0, 1, 1]]), np.array([[1, 0, 2, 2], [5, 5, 1, 1]]))
    array([0.33333333, 0.        ])
    """
    a = np.asarray(a, float).reshape(-1, 4)
    b = np.asarray(b, float).reshape(-1, 4)
    if len(a) != len(b):
        raise WorkbenchError(f"paired_iou needs as many boxes in a as in b ({len(a)} vs {len(b)})")
    iw = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    return inter / np.maximum(union, 1e-12)


def decode_boxes(windows: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Boxes (n, 4) x, y, w, h from windows and R-CNN offsets (the inverse of :func:`encode_boxes`).

    Examples
    --------
    >>> decode_boxes(np.array([[0, 0, 10, 20.0]]), np.array([[-0.05, 0, np.log(0.5), 0]]))
    array([[ 2.,  0.,  5., 20.]])
    """
    w = np.asarray(windows, float).reshape(-1, 4)
    d = np.asarray(deltas, float).reshape(-1, 4)
    cx = w[:, 0] + w[:, 2] / 2 + d[:, 0] * w[:, 2]
    cy = w[:, 1] + w[:, 3] / 2 + d[:, 1] * w[:, 3]
    bw = w[:, 2] * np.exp(d[:, 2])
    bh = w[:, 3] * np.exp(d[:, 3])
    return np.stack([cx - bw / 2, cy - bh / 2, bw, bh], axis=1)


def clip_boxes(boxes: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """Boxes (n, 4) x, y, w, h cut to the image ``(H, W)`` (annotated boxes stop at the border).

    Examples
    --------
    >>> clip_boxes(np.array([[-5, 10, 20, 100.0]]), (50, 40))
    array([[ 0., 10., 15., 40.]])
    """
    b = np.asarray(boxes, float).reshape(-1, 4)
    h, w = image_size
    x0, y0 = np.clip(b[:, 0], 0, w), np.clip(b[:, 1], 0, h)
    x1, y1 = np.clip(b[:, 0] + b[:, 2], 0, w), np.clip(b[:, 1] + b[:, 3], 0, h)
    return np.stack([x0, y0, np.maximum(x1 - x0, 1e-3), np.maximum(y1 - y0, 1e-3)], axis=1)


def window_features(pyr: Pyramid, spec: ShapeSpec, where: np.ndarray, *, pool: int = 2
                    ) -> np.ndarray:
    """Channels of pyramid windows summed over ``pool x pool`` cells -> (n, C * ph * pw) float32.

    Parameters
    ----------
    pyr : Pyramid the windows come from
    spec : ShapeSpec of the model (its ``model_ds_pad`` is the window)
    where : (n, 3) int ndarray, (level, row, col) in cells, as returned by
        :func:`~workbench.acf.detect.scan_pyramid`
    pool : cells summed per feature along each axis
    """
    sh = pyr.shrink
    mh, mw = spec.model_ds_pad[0] // sh, spec.model_ds_pad[1] // sh
    where = np.asarray(where, np.int64).reshape(-1, 3)
    n_c = pyr.data[0].shape[0]
    ph, pw = -(-mh // pool), -(-mw // pool)
    out = np.zeros((len(where), n_c, ph * pool, pw * pool), np.float32)
    for lev in np.unique(where[:, 0]):
        sel = np.nonzero(where[:, 0] == lev)[0]
        view = sliding_window_view(pyr.data[lev], (mh, mw), axis=(1, 2))  # (C, R, Q, mh, mw)
        out[sel, :, :mh, :mw] = view[:, where[sel, 1], where[sel, 2]].transpose(1, 0, 2, 3)
    out = out.reshape(len(where), n_c, ph, pool, pw, pool).sum(axis=(3, 5))
    return out.reshape(len(where), -1)


def windows_near(pyr: Pyramid, spec: ShapeSpec, boxes: np.ndarray, *, min_iou: float,
                 n_per_box: int, rng: np.random.Generator | int | None = 0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pyramid window of a model overlapping a box by ``min_iou``, sampled per box.

    Parameters
    ----------
    pyr : Pyramid
    spec : ShapeSpec
    boxes : (m, 4) ndarray, x, y, w, h in image pixels
    min_iou : float
    n_per_box : int, at most this many windows per box (uniformly sampled)
    rng : seed or Generator

    Returns
    -------
    windows : (n, 4) float ndarray, the object windows in image pixels
    where : (n, 3) int ndarray, (level, row, col) in cells
    box_index : (n,) int ndarray, the box each window belongs to
    """
    from workbench.acf.train import box_iou

    gen = np.random.default_rng(rng)
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    sh = pyr.shrink
    mh, mw = spec.model_ds_pad[0] // sh, spec.model_ds_pad[1] // sh
    off_y = (spec.model_ds_pad[0] - spec.model_ds[0]) / 2
    off_x = (spec.model_ds_pad[1] - spec.model_ds[1]) / 2
    cand_w, cand_i, cand_b = [], [], []
    for lev, chns in enumerate(pyr.data):
        n_r, n_c = chns.shape[1] - mh + 1, chns.shape[2] - mw + 1
        if n_r <= 0 or n_c <= 0:
            continue
        sy, sx = pyr.scaleshw[lev]
        rows, cols = np.mgrid[0:n_r, 0:n_c]
        rows, cols = rows.ravel(), cols.ravel()
        x = (cols * sh - pyr.pad[1] * sh + off_x) / sx
        y = (rows * sh - pyr.pad[0] * sh + off_y) / sy
        win = np.stack([x, y, np.full(len(x), spec.model_ds[1] / sx),
                        np.full(len(x), spec.model_ds[0] / sy)], axis=1)
        iou = box_iou(win, boxes)
        hit_w, hit_b = np.nonzero(iou >= min_iou)
        if len(hit_w):
            cand_w.append(win[hit_w])
            cand_i.append(np.stack([np.full(len(hit_w), lev), rows[hit_w], cols[hit_w]], axis=1))
            cand_b.append(hit_b)
    if not cand_w:
        return np.zeros((0, 4)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    win, where, bi = np.concatenate(cand_w), np.concatenate(cand_i), np.concatenate(cand_b)
    keep = []
    for j in np.unique(bi):
        idx = np.nonzero(bi == j)[0]
        if len(idx) > n_per_box:
            idx = gen.choice(idx, n_per_box, replace=False)
        keep.append(idx)
    k = np.sort(np.concatenate(keep))
    return win[k], where[k].astype(np.int64), bi[k].astype(np.int64)


def detections_near(pyr: Pyramid, model, boxes: np.ndarray, *, min_iou: float, n_per_box: int,
                    stride: int = 4, casc_thr: float = -1.0,
                    rng: np.random.Generator | int | None = 0, n_top: int = 0,
                    with_scores: bool = False) -> tuple[np.ndarray, ...]:
    """Windows where a model fires (soft cascade passed) overlapping a box by ``min_iou``.

    Same returns as :func:`windows_near`; each window belongs to the box it
    overlaps most. The ``n_top`` best-scoring windows of each box are always in
    its sample (0: a uniform sample, as before the twenty-second session), the
    rest drawn uniformly up to ``n_per_box``. ``with_scores`` appends the windows'
    boosted scores ``(n,)`` to the returns.
    """
    from workbench.acf.detect import scan_pyramid
    from workbench.acf.train import box_iou

    gen = np.random.default_rng(rng)
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    win, score, where = scan_pyramid(pyr, model, stride=stride, casc_thr=casc_thr)
    empty = (np.zeros((0, 4)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64))
    if len(win) == 0 or len(boxes) == 0:
        return (*empty, np.zeros(0, np.float32)) if with_scores else empty
    iou = box_iou(win, boxes)
    bi = iou.argmax(axis=1)
    ok = np.nonzero(iou.max(axis=1) >= min_iou)[0]
    keep = []
    for j in np.unique(bi[ok]):
        idx = ok[bi[ok] == j]
        if len(idx) > n_per_box and n_top == 0:
            idx = gen.choice(idx, n_per_box, replace=False)
        elif len(idx) > n_per_box:
            top = idx[np.argsort(-score[idx], kind="stable")[:n_top]]
            rest = np.setdiff1d(idx, top)
            idx = np.concatenate([top, gen.choice(rest, n_per_box - len(top), replace=False)])
        keep.append(idx)
    if not keep:
        return (*empty, np.zeros(0, np.float32)) if with_scores else empty
    k = np.sort(np.concatenate(keep))
    out = (win[k], where[k].astype(np.int64), bi[k].astype(np.int64))
    return (*out, score[k]) if with_scores else out


@dataclass
class BoxRegressor:
    """A linear map from a window's pooled channels to R-CNN box offsets.

    Attributes
    ----------
    weights : (F, 4) float32, on the pooled features (standardisation folded in)
    bias : (4,) float64
    lo, hi : (4,) float64, clip range of the offsets (the training targets' 1st and
        99th percentiles)
    pool : int, cells summed per feature (see :func:`window_features`)
    n_train : int, training windows
    """

    weights: np.ndarray
    bias: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    pool: int = 2
    n_train: int = 0

    def predict(self, features: np.ndarray) -> np.ndarray:
        """Offsets (n, 4) dx, dy, dw, dh of pooled window features ``(n, F)``."""
        x = np.asarray(features, np.float64)
        if x.ndim != 2 or x.shape[1] != self.weights.shape[0]:
            raise WorkbenchError(f"box regressor expects (n, {self.weights.shape[0]}) features, "
                                 f"got {x.shape}; the regressor belongs to another model")
        return np.clip(x @ self.weights.astype(np.float64) + self.bias, self.lo, self.hi)

    def refine(self, pyr: Pyramid, spec: ShapeSpec, boxes: np.ndarray, where: np.ndarray
               ) -> np.ndarray:
        """Regressed boxes (n, 4) of the windows ``boxes`` found at ``where`` on ``pyr``."""
        if len(boxes) == 0:
            return np.asarray(boxes, float).reshape(0, 4)
        d = self.predict(window_features(pyr, spec, where, pool=self.pool))
        return decode_boxes(boxes, d)


def fit_regressor(features: np.ndarray, windows: np.ndarray, targets: np.ndarray, *,
                  options: RegressionOptions | None = None) -> BoxRegressor:
    """Ridge regression from pooled window features to the offsets window -> target.

    Parameters
    ----------
    features : (n, F) ndarray, :func:`window_features` of the windows
    windows : (n, 4) ndarray, x, y, w, h of the windows
    targets : (n, 4) ndarray, x, y, w, h of the boxes they should become
    options : RegressionOptions

    Returns
    -------
    BoxRegressor

    Raises
    ------
    WorkbenchError
        Fewer than 8 windows, or mismatched lengths.
    """
    o = options or RegressionOptions()
    x = np.asarray(features, np.float64)
    y = encode_boxes(windows, targets)
    if x.ndim != 2 or len(x) != len(y):
        raise WorkbenchError(f"fit_regressor needs (n, F) features for n windows, got "
                             f"{x.shape} for {len(y)}")
    if len(x) < 8:
        raise WorkbenchError(f"fit_regressor needs at least 8 training windows, got {len(x)}; "
                             f"label more boxes or lower RegressionOptions.min_iou")
    (w, b), = _ridge_path(x, y, (o.alpha,))
    lo, hi = np.percentile(y, 1, axis=0), np.percentile(y, 99, axis=0)
    return BoxRegressor(w.astype(np.float32), b.astype(np.float64), lo, hi, o.pool, len(x))


def _ridge_path(x: np.ndarray, y: np.ndarray, alphas) -> list[tuple[np.ndarray, np.ndarray]]:
    """Ridge solutions on standardised features for several penalties, one eigh of the Gram.

    Same minimiser as ``sklearn.linear_model.Ridge(alpha).fit((x - mu) / sd, y)``,
    returned as raw-feature weights ``(F, T)`` and intercepts ``(T,)``.
    """
    mu, sd = x.mean(axis=0), x.std(axis=0)
    sd = np.where(sd > 1e-6, sd, 1.0)
    xs = (x - mu) / sd
    ym = y.mean(axis=0)
    lam, v = np.linalg.eigh(xs.T @ xs)
    z = v.T @ (xs.T @ (y - ym))
    out = []
    for a in alphas:
        w = (v @ (z / (np.maximum(lam, 0) + a)[:, None])) / sd[:, None]
        out.append((w, ym - mu @ w))
    return out


def top_hits(boxes: np.ndarray, targets: np.ndarray, scores: np.ndarray,
             box_ids: np.ndarray, *, n_top: int = 3, hit_iou: float = 0.5
             ) -> tuple[float, float]:
    """How the best-scoring windows of each box overlap it: (hit rate, mean IoU).

    For each box (windows sharing a ``box_ids`` value), its ``n_top`` windows of
    highest score; a window is a hit when its IoU with its target is at least
    ``hit_iou``. The hit rate is the mean over boxes of the fraction of their top
    windows that hit, so each box weighs the same however many windows it has;
    the mean IoU is that of the same windows, likewise per box.

    Parameters
    ----------
    boxes, targets : (n, 4) ndarray, x, y, w, h of the windows (regressed or not)
        and of the boxes they belong to
    scores : (n,) ndarray, the windows' detector scores
    box_ids : (n,) int ndarray, which box each window belongs to
    n_top : int
    hit_iou : float

    Examples
    --------
    >>> t = np.array([[0, 0, 10, 10.0]] * 3)
    >>> w = np.array([[0, 0, 10, 10], [5, 5, 10, 10], [0, 0, 10, 11.0]])
    >>> hit, iou = top_hits(w, t, np.array([3, 2, 1.0]), np.zeros(3, int), n_top=2)
    >>> float(hit), round(float(iou), 3)
    (0.5, 0.571)
    """
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    ids = np.asarray(box_ids).reshape(-1)
    if len(ids) == 0:
        return 0.0, 0.0
    order = np.lexsort((-np.asarray(scores, float).reshape(-1), ids))
    sid = ids[order]
    first = np.r_[0, np.nonzero(sid[1:] != sid[:-1])[0] + 1]
    rank = np.arange(len(sid)) - np.repeat(first, np.diff(np.r_[first, len(sid)]))
    top = order[rank < n_top]
    iou = paired_iou(boxes[top], np.asarray(targets, float).reshape(-1, 4)[top])
    _, box_of = np.unique(ids[top], return_inverse=True)
    n_each = np.bincount(box_of)
    hit = np.bincount(box_of, weights=(iou >= hit_iou)) / n_each
    mean = np.bincount(box_of, weights=iou) / n_each
    return float(hit.mean()), float(mean.mean())


def select_regressor(features: np.ndarray, windows: np.ndarray, targets: np.ndarray,
                     groups: np.ndarray, *, options: RegressionOptions | None = None,
                     scores: np.ndarray | None = None, box_ids: np.ndarray | None = None
                     ) -> tuple[BoxRegressor | None, dict]:
    """Choose the ridge penalty by cross-validation grouped by image; refuse useless maps.

    Parameters
    ----------
    features, windows, targets : as for :func:`fit_regressor`
    groups : (n,) int ndarray, the training image of each window, or its image's
        group (folds never split one)
    options : RegressionOptions (``alphas``, ``min_gain``, ``criterion``)
    scores, box_ids : (n,) ndarray, the windows' detector scores and the box each
        belongs to; needed by ``criterion="top_hits"`` (:func:`top_hits`)

    Returns
    -------
    regressor : BoxRegressor fitted on all windows with the best penalty, or None
        when the held-out gain of the criterion is under ``min_gain`` (or too few
        images)
    report : dict with ``criterion``, ``alpha``, ``kept``, ``iou_before`` and
        ``iou_after`` (held-out mean IoU of all windows, best penalty) and, for
        ``"top_hits"``, ``hits_before`` / ``hits_after`` and ``top_iou_before`` /
        ``top_iou_after``
    """
    from sklearn.model_selection import GroupKFold

    o = options or RegressionOptions()
    groups = np.asarray(groups).reshape(-1)
    windows = np.asarray(windows, float).reshape(-1, 4)
    targets = np.asarray(targets, float).reshape(-1, 4)
    n_groups = len(np.unique(groups))
    if o.alphas is None:
        reg = fit_regressor(features, windows, targets, options=o)
        return reg, {"alpha": o.alpha, "kept": True}
    by_hits = o.criterion == "top_hits"
    if by_hits and (scores is None or box_ids is None):
        raise WorkbenchError("RegressionOptions.criterion 'top_hits' needs the windows' scores "
                             "and box_ids; pass them or use criterion='mean_iou'")
    if by_hits:
        scores = np.asarray(scores, float).reshape(-1)
        box_ids = np.asarray(box_ids).reshape(-1)
        if len(scores) != len(windows) or len(box_ids) != len(windows):
            raise WorkbenchError(f"select_regressor needs a score and a box id per window, got "
                                 f"{len(scores)} and {len(box_ids)} for {len(windows)}")
    if n_groups < 3 or len(windows) < 16:
        return None, {"criterion": o.criterion, "kept": False,
                      "reason": f"{n_groups} images or image groups, {len(windows)} windows"}
    x = np.asarray(features, np.float64)
    before = float(np.mean(paired_iou(windows, targets)))
    splits = list(GroupKFold(n_splits=min(3, n_groups)).split(x, groups=groups))
    y = encode_boxes(windows, targets)
    pred = np.zeros((len(o.alphas), len(windows), 4))
    for tr, te in splits:
        lo, hi = np.percentile(y[tr], 1, axis=0), np.percentile(y[tr], 99, axis=0)
        for j, (w, b) in enumerate(_ridge_path(x[tr], y[tr], o.alphas)):
            pred[j, te] = decode_boxes(windows[te], np.clip(x[te] @ w + b, lo, hi))
    mean_iou = {a: float(np.mean(paired_iou(pred[j], targets))) for j, a in enumerate(o.alphas)}
    report: dict = {"criterion": o.criterion}
    if by_hits:
        hits = {a: top_hits(pred[j], targets, scores, box_ids, n_top=o.n_top, hit_iou=o.hit_iou)
                for j, a in enumerate(o.alphas)}
        best = max(o.alphas, key=lambda a: hits[a])
        h0 = top_hits(windows, targets, scores, box_ids, n_top=o.n_top, hit_iou=o.hit_iou)
        report.update(hits_before=round(h0[0], 4), hits_after=round(hits[best][0], 4),
                      top_iou_before=round(h0[1], 4), top_iou_after=round(hits[best][1], 4))
        # more top windows on their box, or as many and closer to it
        kept = (hits[best][0] >= h0[0] + o.min_gain
                or (hits[best][0] >= h0[0] and hits[best][1] >= h0[1] + o.min_gain))
    else:
        best = max(o.alphas, key=lambda a: mean_iou[a])
        kept = mean_iou[best] >= before + o.min_gain
    report.update(alpha=best, iou_before=round(before, 4), iou_after=round(mean_iou[best], 4),
                  kept=bool(kept))
    if not kept:
        return None, report
    return fit_regressor(x, windows, targets, options=replace(o, alpha=best, alphas=None)), report


def fit_detector_regressors(detector, images, gts, indices, *,
                            options: RegressionOptions | None = None,
                            rng: np.random.Generator | int | None = 0,
                            image_groups: Sequence[str] | None = None):
    """Fit a :class:`BoxRegressor` for every aspect model of a trained detector.

    Parameters
    ----------
    detector : Detector, trained (its pyramid settings are used)
    images : object with ``map(fn, indices)`` calling ``fn(i, image, extra)`` (the
        training images of :func:`~workbench.acf.train.train_detector`)
    gts : sequence whose item ``i`` has ``pos[label]``, (m, 4) training boxes
    indices : images to use (those with positives)
    options : RegressionOptions
    rng : seed or Generator
    image_groups : sequence of str, optional
        The group of each training image (a data set's ``groups=`` rule,
        :func:`workbench.datasets.folds.dataset_groups`): the penalty's
        cross-validation then never splits a group, so a regressor is kept only where
        it gains on groups it was not fit on (frames of other walks), not on other
        frames of the same walks. None: grouped by image.

    Returns
    -------
    Detector whose models carry ``regressor`` (None where fewer than 8 windows)
    """
    o = options or RegressionOptions()
    group_of = (None if image_groups is None
                else {key: j for j, key in enumerate(dict.fromkeys(image_groups))})
    gen = np.random.default_rng(rng)
    seeds = {int(i): int(s) for i, s in zip(indices, gen.integers(0, 2**31, len(indices)),
                                             strict=True)}
    models = detector.models

    def job(i, img, ex):
        pyr = detector.pyramid(img, ex)
        r = np.random.default_rng(seeds[int(i)])
        out = []
        for m in models:
            gt = np.asarray(gts[i].pos.get(m.spec.label, np.zeros((0, 4))), float).reshape(-1, 4)
            if len(gt) == 0:
                out.append(None)
                continue
            win, where, bi, score = detections_near(
                pyr, m, gt, min_iou=o.min_iou, n_per_box=o.n_per_box,
                stride=detector.options.stride, casc_thr=detector.options.casc_thr, rng=r,
                n_top=o.n_top if o.criterion == "top_hits" else 0, with_scores=True)
            if o.near_iou < 1:  # windows the model did not fire on: never a top window
                w2, where2, bi2 = windows_near(pyr, m.spec, gt, min_iou=o.near_iou,
                                               n_per_box=o.n_per_box, rng=r)
                win, where, bi = (np.concatenate([win, w2]), np.concatenate([where, where2]),
                                  np.concatenate([bi, bi2]))
                score = np.concatenate([score, np.full(len(w2), -np.inf, np.float32)])
            if len(win) == 0:
                out.append(None)
                continue
            group = int(i) if group_of is None else group_of[image_groups[int(i)]]
            out.append((window_features(pyr, m.spec, where, pool=o.pool), win, gt[bi],
                        np.full(len(win), group), score, int(i) * _MAX_BOXES + bi))
        return out

    parts: list[list[tuple[np.ndarray, ...]]] = [[] for _ in models]
    for res in images.map(job, list(indices)):
        for k, item in enumerate(res):
            if item is not None:
                parts[k].append(item)
    new, reports = [], []
    for k, m in enumerate(models):
        if sum(len(p[1]) for p in parts[k]) < 8:
            new.append(replace(m, regressor=None))
            reports.append({"kept": False, "reason": "fewer than 8 windows"})
            continue
        x, w, g, grp, score, box = (np.concatenate([p[j] for p in parts[k]]) for j in range(6))
        reg, rep = select_regressor(x, w, g, grp, options=o, scores=score, box_ids=box)
        new.append(replace(m, regressor=reg))
        reports.append({**rep, "n_windows": int(len(w))})
    out = replace(detector, models=new)
    out.metadata["box_regression"] = {"options": asdict(o), "models": reports, "n_train": [
        0 if m.regressor is None else int(m.regressor.n_train) for m in new],
        "folds_by": "image" if group_of is None else "group"}
    return out
