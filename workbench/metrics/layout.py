"""Room-layout errors: Hedau's and LSUN's pixel error, corner error.

Face maps are ``(H, W)`` integer arrays with
:data:`~workbench.annotation.FACE_CODES` (1 floor, 2 left, 3 middle, 4 right,
5 ceiling; 0 = no face). Ground-truth pixels with code 0 (or 6, ``object``) are
not scored.

Hedau pixel error
    For each face, the ground-truth pixels of that face that the prediction does
    not give the same face, summed over faces and divided by the image area
    ``H * W`` (Hedau et al. 2009, Sec. 5).
LSUN pixel error
    Face identities are matched one-to-one to maximise the agreeing pixels
    (Hungarian assignment on the overlap table), so a prediction that calls the
    left wall "middle" is not penalised for the name; error = scored pixels that
    disagree after the matching, over the image area ``H * W`` (the LSUN
    room-layout challenge's measure; LSUN maps label every pixel, and the same
    denominator as Hedau's keeps ``lsun <= hedau``).
Corner error
    Predicted and ground-truth key points are matched one-to-one by least total
    distance (Hungarian); the error is the mean matched distance over the image
    diagonal. Ground-truth corners left unmatched (the prediction has fewer)
    count a full diagonal each, unless ``unmatched="ignore"``. With
    ``ordered=True`` and equal counts (both in one LSUN type's order), corners
    are paired by index, as the LSUN toolkit does.

References
----------
V. Hedau, D. Hoiem, D. Forsyth, "Recovering the Spatial Layout of Cluttered
Rooms", ICCV 2009. Y. Zhang et al., LSUN room layout challenge, 2015.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from workbench.annotation import BOX_FACES, FACE_CODES
from workbench.errors import WorkbenchError

__all__ = ["PixelError", "CornerError", "hedau_pixel_error", "lsun_pixel_error",
           "corner_error"]

_CODES = tuple(FACE_CODES[f] for f in BOX_FACES)


@dataclass
class PixelError:
    """A layout pixel error.

    Attributes
    ----------
    error : float
        Fraction in [0, 1].
    per_face : dict[str, float]
        Each face's contribution (wrong pixels of that ground-truth face over the
        same denominator); they sum to ``error``.
    mapping : dict[str, str]
        Predicted face -> ground-truth face used (identity for Hedau's error).
    """

    error: float
    per_face: dict[str, float] = field(default_factory=dict)
    mapping: dict[str, str] = field(default_factory=dict)


def _maps(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p, g = np.asarray(pred), np.asarray(gt)
    if p.ndim != 2 or p.shape != g.shape:
        raise WorkbenchError(f"face maps must be equal-sized 2D arrays, got {p.shape} and "
                             f"{g.shape}")
    if not (np.issubdtype(p.dtype, np.integer) and np.issubdtype(g.dtype, np.integer)):
        raise WorkbenchError(f"face maps must be integer arrays of FACE_CODES, got {p.dtype} "
                             f"and {g.dtype}")
    return p, g


def hedau_pixel_error(pred: np.ndarray, gt: np.ndarray) -> PixelError:
    """Hedau's layout pixel error.

    Parameters
    ----------
    pred, gt : (H, W) integer ndarray
        Face maps (:data:`~workbench.annotation.FACE_CODES`).

    Returns
    -------
    PixelError

    Examples
    --------
    >>> gt = np.array([[3, 3, 1, 1]]); pred = np.array([[3, 1, 1, 1]])
    >>> hedau_pixel_error(pred, gt).error
    0.25
    """
    p, g = _maps(pred, gt)
    area = g.size
    per = {}
    for name, c in zip(BOX_FACES, _CODES):
        per[name] = float(np.count_nonzero((g == c) & (p != c)) / area)
    return PixelError(float(sum(per.values())), per, {f: f for f in BOX_FACES})


def lsun_pixel_error(pred: np.ndarray, gt: np.ndarray) -> PixelError:
    """LSUN's pixel error: best one-to-one face matching, then disagreeing pixels.

    Examples
    --------
    >>> gt = np.array([[2, 2, 3, 3]]); pred = np.array([[3, 3, 4, 4]])
    >>> r = lsun_pixel_error(pred, gt); r.error, r.mapping["middle"]
    (0.0, 'left')
    """
    p, g = _maps(pred, gt)
    scored = np.isin(g, _CODES)
    n = g.size
    if not scored.any():
        return PixelError(0.0, {f: 0.0 for f in BOX_FACES}, {})
    k = len(_CODES)
    gi = np.searchsorted(_CODES, g[scored])  # codes are 1..5 -> 0..4
    pv = p[scored]
    pi = np.where(np.isin(pv, _CODES), np.searchsorted(_CODES, pv), k)
    table = np.zeros((k + 1, k), np.int64)  # rows: predicted face (k = none), cols: gt
    np.add.at(table, (pi, gi), 1)
    rows, cols = linear_sum_assignment(-table[:k])
    agree = np.zeros(k, np.int64)
    agree[cols] = table[rows, cols]
    gt_count = table.sum(axis=0)
    per = {BOX_FACES[j]: float((gt_count[j] - agree[j]) / n) for j in range(k)}
    mapping = {BOX_FACES[r]: BOX_FACES[c] for r, c in zip(rows, cols)}
    return PixelError(float(sum(per.values())), per, mapping)


@dataclass
class CornerError:
    """Corner (key point) error of a layout.

    Attributes
    ----------
    error : float
        Mean normalised distance (see the module docstring).
    distances_px : (M,) ndarray
        Matched distances in pixels.
    pairs : (M, 2) int ndarray
        ``(pred index, gt index)`` of each match.
    n_unmatched_gt, n_unmatched_pred : int
    """

    error: float
    distances_px: np.ndarray
    pairs: np.ndarray
    n_unmatched_gt: int
    n_unmatched_pred: int


def corner_error(pred: np.ndarray, gt: np.ndarray, width: int, height: int, *,
                 ordered: bool = False, unmatched: str = "diagonal") -> CornerError:
    """Mean distance between matched corners over the image diagonal.

    Parameters
    ----------
    pred, gt : (N, 2), (M, 2) ndarray
        Corner points ``(x, y)`` in pixels.
    width, height : int
        Image size in pixels.
    ordered : bool
        Pair corners by index (requires equal counts), as for LSUN key points of
        the same type.
    unmatched : {"diagonal", "ignore"}
        Cost of a ground-truth corner without a partner.

    Returns
    -------
    CornerError

    Examples
    --------
    >>> corner_error(np.array([[3.0, 4.0]]), np.array([[0.0, 0.0]]), 6, 8).error
    0.5
    """
    P = np.asarray(pred, float).reshape(-1, 2)
    G = np.asarray(gt, float).reshape(-1, 2)
    if width <= 0 or height <= 0:
        raise WorkbenchError(f"width and height must be > 0, got {width}x{height}")
    if unmatched not in ("diagonal", "ignore"):
        raise WorkbenchError(f"`unmatched` must be 'diagonal' or 'ignore', got {unmatched!r}")
    diag = float(np.hypot(width, height))
    if ordered:
        if len(P) != len(G):
            raise WorkbenchError(f"ordered corner error needs equal counts, got {len(P)} "
                                 f"predicted and {len(G)} ground-truth corners")
        rows = cols = np.arange(len(G))
    elif len(P) and len(G):
        cost = np.hypot(P[:, None, 0] - G[None, :, 0], P[:, None, 1] - G[None, :, 1])
        rows, cols = linear_sum_assignment(cost)
    else:
        rows = cols = np.zeros(0, int)
    d = np.hypot(*(P[rows] - G[cols]).T) if len(rows) else np.zeros(0)
    n_un_gt = len(G) - len(cols)
    total = d.sum() / diag
    count = len(d)
    if unmatched == "diagonal":
        total += n_un_gt
        count += n_un_gt
    err = float(total / count) if count else 0.0
    return CornerError(err, d, np.stack([rows, cols], axis=1).astype(int), n_un_gt,
                       len(P) - len(rows))
