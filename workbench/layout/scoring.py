"""Layout scoring: per-candidate features, Hedau's loss, and a structured-SVM scorer.

Each candidate box labels a coarse grid of image points with faces. For every
face the features sum, over the face's grid points: the area, the six surface
confidences (floor, left, middle, right, ceiling, object), the rasterised length
of line segments of each vanishing point (and of unassigned ones), and the same
line lengths weighted by ``1 - P(object)`` (Hedau's object-weighted perspective
cues). Areas and confidences are divided by the number of grid points, lines by
the image's total line length. A linear score ``w . phi`` ranks candidates; ``w``
is learned by a margin-rescaled structured SVM (subgradient descent) whose loss
is Hedau's: face presence, centroid shift and ``1 - IoU`` summed over faces.

References
----------
V. Hedau, D. Hoiem, D. Forsyth, "Recovering the spatial layout of cluttered
rooms", ICCV 2009, sections 3 and 4.
I. Tsochantaridis et al., "Large margin methods for structured and
interdependent output variables", JMLR 2005.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from workbench.annotation import BOX_FACES, FACE_CODES

__all__ = ["GRID_CHANNELS", "resize_channels", "ScoringOptions", "grid_points", "grid_channels",
           "candidate_features", "hedau_loss", "pixel_error_grid", "train_scorer",
           "n_features", "expand_features", "FEATURE_SETS", "family_channels"]

#: Per-point channels summed within each face.
GRID_CHANNELS: tuple[str, ...] = (
    "area", "c_floor", "c_left", "c_middle", "c_right", "c_ceiling", "c_object",
    "l_vert", "l_lat", "l_depth", "l_none", "lw_vert", "lw_lat", "lw_depth",
)


#: Features of the face boundaries: line length of each vanishing point (and
#: unassigned) on grid points where the candidate's face changes, and the
#: boundary's length.
BOUNDARY_CHANNELS: tuple[str, ...] = ("b_vert", "b_lat", "b_depth", "b_none", "b_area")


def n_features() -> int:
    """Length of a candidate's raw feature vector (5 faces x channels + boundary)."""
    return len(BOX_FACES) * len(GRID_CHANNELS) + len(BOUNDARY_CHANNELS)


#: Feature sets of the scorer: 0 the raw sums (:func:`n_features`), 1 the raw sums
#: plus per-face means, 2 the raw sums plus per-face agreement and line-orientation
#: ratios (:func:`expand_features`).
FEATURE_SETS: tuple[int, ...] = (0, 1, 2)

#: Line channels (of ``l_vert, l_lat, l_depth``) a face of a box contains: walls
#: the vertical and the depth direction, the middle wall the vertical and the
#: lateral one, floor and ceiling the two horizontal ones (Hedau 2009, sec. 4).
FACE_LINE_DIRECTIONS: dict[str, tuple[int, int]] = {
    "floor": (1, 2), "left": (0, 2), "middle": (0, 1), "right": (0, 2), "ceiling": (1, 2)}


def expand_features(features: np.ndarray, feature_set: int = 1) -> np.ndarray:
    """Append per-face *mean* surface confidences and line densities to raw features.

    The raw features sum each channel over a face, so they grow with the face's
    area; a linear score of them cannot express "the floor face is, on average,
    confidently floor" — Hedau's strongest cue (the agreement of the box with the
    geometric-context labels). Feature set 1 appends, for every face, its six
    mean confidences and its four mean line densities (sum / area, 0 for an
    absent face) and the face's presence indicator. Feature set 2 appends, for
    every face, Hedau's agreement cues: the mean confidence of the face's own
    label inside the face and outside it (over its complement), and the share
    of the face's line length that points at the two vanishing points its plane
    contains (:data:`FACE_LINE_DIRECTIONS`), each 0 for an absent face (15
    columns).

    Parameters
    ----------
    features : (C, n_features()) ndarray
        Raw candidate features.
    feature_set : int
        0 returns ``features`` unchanged; 1 appends ``5 x 11`` columns, 2 ``5 x 3``.

    Returns
    -------
    (C, D) float64 ndarray

    Examples
    --------
    >>> f = np.zeros((1, n_features()))
    >>> f[0, 0], f[0, 1] = 0.5, 0.4          # floor face: half the grid, floor sum 0.4
    >>> e = expand_features(f)
    >>> e.shape[1] - n_features(), round(float(e[0, n_features()]), 3)
    (55, 0.8)
    >>> f[0, 14] = 0.5                        # the other half is the left face, no floor
    >>> e2 = expand_features(f, 2)
    >>> e2.shape[1] - n_features(), e2[0, n_features():n_features() + 2].round(3).tolist()
    (15, [0.8, 0.0])
    """
    f = np.asarray(features, np.float64)
    if feature_set == 0:
        return f
    if feature_set not in FEATURE_SETS:
        raise ValueError(f"unknown scorer feature set {feature_set}; known: {FEATURE_SETS}")
    k = len(GRID_CHANNELS)
    out = [f]
    if feature_set == 2:
        total = sum(f[:, j * k + 1:j * k + 6] for j in range(len(BOX_FACES)))
        for j, face in enumerate(BOX_FACES):
            area = f[:, j * k]
            present = area > 0
            own = f[:, j * k + 1 + j]  # the face's own label, summed over the face
            inside = np.where(present, own / np.maximum(area, 1e-12), 0.0)
            rest = 1.0 - area
            outside = np.where(present & (rest > 1e-9),
                               (total[:, j] - own) / np.maximum(rest, 1e-12), 0.0)
            lines = f[:, j * k + 7:j * k + 11]
            a, b = FACE_LINE_DIRECTIONS[face]
            tot = lines.sum(1)
            ratio = np.where(present & (tot > 1e-9),
                             (lines[:, a] + lines[:, b]) / np.maximum(tot, 1e-12), 0.0)
            out.append(np.column_stack([inside, outside, ratio]))
        return np.concatenate(out, axis=1)
    for j in range(len(BOX_FACES)):
        area = f[:, j * k]
        present = area > 0
        inv = np.where(present, 1.0 / np.maximum(area, 1e-12), 0.0)[:, None]
        out.append(f[:, j * k + 1:j * k + 7] * inv)
        # line sums are normalised by the image's total line length: density per area
        out.append(f[:, j * k + 7:j * k + 11] * inv * 0.1)
        out.append(present[:, None].astype(np.float64))
    return np.concatenate(out, axis=1)


@dataclass(frozen=True)
class ScoringOptions:
    """Options of the scoring stage.

    Attributes
    ----------
    grid_w, grid_h : int
        Grid of points at which candidates are compared (and the loss computed).
        Default 64 x 48.
    chunk : int
        Candidates per vectorised block (bounds memory). Default 1024.
    coarse_factor : int
        At recovery, all candidates are first scored on a grid this many times
        coarser (boundary features rescaled to the fine grid's band width), and
        only the best ``n_fine`` are re-scored on the full grid. 1 disables it.
        Default 4 (16 x 12 points; 2 measured the same pixel error, 3-fold CV
        fold of 70 Hedau images: 17.92 % at 2 / 96, 17.94 % at 4 / 128).
    n_fine : int
        Candidates re-scored on the full grid (and by the re-estimation pass).
        Default 128.
    """

    grid_w: int = 64
    grid_h: int = 48
    chunk: int = 1024
    coarse_factor: int = 4
    n_fine: int = 128


def resize_channels(arr: np.ndarray, size: tuple[int, int], interpolation: int) -> np.ndarray:
    """``cv2.resize`` of an (h, w, K) array with any K (OpenCV handles at most 4 at once).

    ``size`` is ``(width, height)``.
    """
    a = np.ascontiguousarray(arr, np.float32)
    parts = [cv2.resize(np.ascontiguousarray(a[..., i:i + 4]), size, interpolation=interpolation)
             for i in range(0, a.shape[-1], 4)]
    parts = [q[..., None] if q.ndim == 2 else q for q in parts]
    return np.concatenate(parts, axis=-1)


def grid_points(width: int, height: int, options: ScoringOptions) -> np.ndarray:
    """(P, 2) cell centres ``(x, y)`` in image pixels, row-major."""
    xs = (np.arange(options.grid_w) + 0.5) * width / options.grid_w - 0.5
    ys = (np.arange(options.grid_h) + 0.5) * height / options.grid_h - 0.5
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def grid_channels(confidences: np.ndarray, line_maps: np.ndarray, options: ScoringOptions
                  ) -> np.ndarray:
    """Per-grid-point channels ``(P, len(GRID_CHANNELS))``.

    Parameters
    ----------
    confidences : (h, w, 6) ndarray
        Surface confidences in FACES order at any resolution.
    line_maps : (h', w', 4) ndarray
        Line-length maps (vertical, lateral, depth, none) at any resolution.
    options : ScoringOptions
    """
    size = (options.grid_w, options.grid_h)
    conf = resize_channels(confidences, size, cv2.INTER_AREA).reshape(-1, confidences.shape[-1])
    lm = np.ascontiguousarray(line_maps, np.float32)
    area_ratio = lm.shape[0] * lm.shape[1] / (size[0] * size[1])
    lines = resize_channels(lm, size, cv2.INTER_AREA).reshape(-1, 4) * area_ratio
    total = max(float(lines.sum()), 1e-6)
    lines = lines / total
    p = conf.shape[0]
    weighted = lines[:, :3] * (1.0 - conf[:, 5:6])
    return np.column_stack([np.full(p, 1.0 / p), conf / p, lines, weighted]).astype(np.float32)


def family_channels(channels: np.ndarray, family: int) -> np.ndarray:
    """:func:`grid_channels` output for a candidate family's roles of the vanishing points.

    Family 1 (lateral and depth vanishing points swapped,
    :func:`~workbench.layout.candidates.family_vp`) swaps the lateral and depth
    line channels (``l_lat``/``l_depth``, ``lw_lat``/``lw_depth``); family 0 is
    returned as is.

    Examples
    --------
    >>> ch = np.arange(len(GRID_CHANNELS), dtype=float)[None]
    >>> family_channels(ch, 1)[0, [8, 9, 12, 13]].tolist()
    [9.0, 8.0, 13.0, 12.0]
    """
    if not family:
        return channels
    perm = list(range(len(GRID_CHANNELS)))
    for a, b in (("l_lat", "l_depth"), ("lw_lat", "lw_depth")):
        i, j = GRID_CHANNELS.index(a), GRID_CHANNELS.index(b)
        perm[i], perm[j] = j, i
    return np.ascontiguousarray(channels[:, perm])


def candidate_features(labels: np.ndarray, channels: np.ndarray, grid_shape: tuple[int, int]
                       ) -> np.ndarray:
    """Candidate feature vectors.

    Parameters
    ----------
    labels : (C, P) uint8 ndarray
        Face codes at the grid points (row-major grid of ``grid_shape``).
    channels : (P, K) ndarray
        :func:`grid_channels` output.
    grid_shape : (int, int)
        ``(grid_h, grid_w)``.

    Returns
    -------
    (C, n_features()) float32 ndarray
        Per face the channel sums, then the boundary features.
    """
    feats = [(labels == FACE_CODES[f]).astype(np.float32) @ channels for f in BOX_FACES]
    gh, gw = grid_shape
    lab = labels.reshape(-1, gh, gw)
    bnd = np.zeros(lab.shape, bool)
    dx = lab[:, :, 1:] != lab[:, :, :-1]
    dy = lab[:, 1:, :] != lab[:, :-1, :]
    bnd[:, :, 1:] |= dx
    bnd[:, :, :-1] |= dx
    bnd[:, 1:, :] |= dy
    bnd[:, :-1, :] |= dy
    b = bnd.reshape(len(labels), -1).astype(np.float32)
    feats.append(b @ channels[:, 7:11])
    feats.append(b.mean(axis=1, keepdims=True))
    return np.concatenate(feats, axis=1)


def _face_stats(labels: np.ndarray, xy: np.ndarray):
    out = {}
    for f in BOX_FACES:
        m = (labels == FACE_CODES[f]).astype(np.float64)
        area = m.sum(-1)
        cen = (m @ xy) / np.maximum(area, 1)[..., None]
        out[f] = (m, area, cen)
    return out


def hedau_loss(labels: np.ndarray, gt: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Hedau's layout loss of candidates against a ground-truth grid.

    Parameters
    ----------
    labels : (C, P) uint8 ndarray
        Candidate face codes at the grid points.
    gt : (P,) uint8 ndarray
        Ground-truth face codes (0 or other codes = ignored).
    xy : (P, 2) ndarray
        Grid points in pixels (centroids are normalised by the grid diagonal).

    Returns
    -------
    (C,) ndarray
        Sum over the five faces of presence mismatch + centroid shift + (1 - IoU).

    Examples
    --------
    >>> xy = np.array([[0., 0.], [1., 0.]])
    >>> hedau_loss(np.array([[1, 3], [1, 1]], np.uint8), np.array([1, 3], np.uint8), xy)
    array([0., 3.])
    """
    valid = (gt >= 1) & (gt <= 5)
    diag = float(np.hypot(*(xy.max(0) - xy.min(0)))) or 1.0
    loss = np.zeros(labels.shape[0])
    for f in BOX_FACES:
        code = FACE_CODES[f]
        m = (labels == code) & valid
        g = (gt == code) & valid
        area = m.sum(-1)
        ga = g.sum()
        inter = (m & g).sum(-1)
        union = area + ga - inter
        iou = np.where(union > 0, inter / np.maximum(union, 1), 1.0)
        present, g_present = area > 0, ga > 0
        loss += (present != g_present).astype(float)
        both = present & g_present
        if ga > 0:
            gc = xy[g].mean(0)
            cen = (m.astype(float) @ xy) / np.maximum(area, 1)[:, None]
            loss += np.where(both, np.linalg.norm(cen - gc, axis=1) / diag, 0.0)
        loss += 1.0 - iou
    return loss


def pixel_error_grid(labels: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Fraction of valid grid points whose face differs from the ground truth, ``(C,)``."""
    valid = (gt >= 1) & (gt <= 5)
    n = max(int(valid.sum()), 1)
    return ((labels != gt[None, :]) & valid[None, :]).sum(-1) / n


@dataclass
class ScorerFit:
    """A trained linear scorer.

    Attributes
    ----------
    weights : (D,) float64 ndarray
        On standardised features.
    mean, std : (D,) float64 ndarray
        Standardisation of the features.
    history : list of float
        Mean training loss of the argmax candidate per epoch.
    feature_set : int
        :data:`FEATURE_SETS` member: how raw features are expanded before the
        standardisation (0 for models from before the per-face means).
    """

    weights: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    history: list
    feature_set: int = 0

    def score(self, features: np.ndarray) -> np.ndarray:
        """Scores ``(C,)`` of raw features ``(C, n_features())``."""
        x = expand_features(features, self.feature_set)
        return ((x - self.mean) / self.std) @ self.weights


def train_scorer(features: list, losses: list, *, c: float = 1.0, epochs: int = 300,
                 lr: float = 0.05, rng: int | np.random.Generator | None = 0,
                 feature_set: int = 0) -> ScorerFit:
    """Margin-rescaled structured SVM by full-batch subgradient descent (Adam steps).

    Minimises ``|w|^2 / 2 + c / N sum_i [max_y (loss_iy + w.phi_iy) - w.phi_i*]`` where
    ``i*`` is the lowest-loss candidate of image ``i`` (the ground truth itself is
    usually not among the candidates).

    Parameters
    ----------
    features : list of (C_i, D) ndarrays
        Candidate features per training image.
    losses : list of (C_i,) ndarrays
        Hedau loss per candidate.
    c : float
        Loss weight against the regulariser.
    epochs : int
    lr : float
        Adam step size.
    rng : int or Generator, optional
        Seed for the initial weights.
    feature_set : int
        Expansion of the raw features (:func:`expand_features`).

    Returns
    -------
    ScorerFit
    """
    gen = np.random.default_rng(rng)
    if len(features) == 0 or len(features) != len(losses):
        raise ValueError(f"need one loss array per feature array and at least one image, got "
                         f"{len(features)} feature and {len(losses)} loss arrays")
    features = [expand_features(f, feature_set) for f in features]
    allf = np.concatenate(features, 0).astype(np.float64)
    mean = allf.mean(0)
    # a floor on the scale: a feature nearly constant in training must not explode at test
    std = np.maximum(allf.std(0), 0.02)
    del allf
    feats = [((f - mean) / std).astype(np.float64) for f in features]
    del features
    d = len(mean)
    w = gen.normal(scale=1e-3, size=d)
    m1 = np.zeros(d)
    m2 = np.zeros(d)
    history = []
    best_w, best_loss = w.copy(), np.inf
    for t in range(1, epochs + 1):
        grad = w / max(c, 1e-12) / len(feats)
        tot = 0.0
        for f, lo in zip(feats, losses):
            s = f @ w
            y_hat = int(np.argmax(s + lo))
            y_star = int(np.argmin(lo))
            grad += (f[y_hat] - f[y_star]) / len(feats)
            tot += lo[int(np.argmax(s))]
        history.append(tot / len(feats))
        if history[-1] < best_loss:
            best_loss, best_w = history[-1], w.copy()
        m1 = 0.9 * m1 + 0.1 * grad
        m2 = 0.999 * m2 + 0.001 * grad**2
        w = w - lr * (m1 / (1 - 0.9**t)) / (np.sqrt(m2 / (1 - 0.999**t)) + 1e-8)
    return ScorerFit(best_w, mean, std, history, feature_set)
