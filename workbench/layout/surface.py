"""Surface labels (geometric context): floor, left, middle, right, ceiling, object.

Hoiem-style surface layout as used by Hedau et al. (2009): the image is
over-segmented several times with Felzenszwalb's graph method (from coarse to
fine), each region is described by colour, texture, position and perspective
(line and vanishing-point) statistics, and boosted decision trees give each
region a distribution over the six classes. Pixel confidences average the
regions containing the pixel over all segmentations.

References
----------
D. Hoiem, A. Efros, M. Hebert, "Recovering surface layout from an image", IJCV 2007.
P. Felzenszwalb, D. Huttenlocher, "Efficient graph-based image segmentation", IJCV 2004.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from skimage.filters import gaussian
from skimage.util import img_as_float64

from workbench.annotation import FACES

__all__ = ["SurfaceOptions", "SurfaceContext", "prepare_surface_context", "region_features",
           "FEATURE_NAMES"]

FEATURE_NAMES: tuple[str, ...] = (
    "r", "g", "b", "h_cos", "h_sin", "s", "v", "v_std",
    "grad_mag", "grad_o0", "grad_o45", "grad_o90", "grad_o135",
    "x_mean", "y_mean", "x_p10", "x_p90", "y_p10", "y_p90", "area",
    "lines_vert", "lines_lat", "lines_depth", "lines_none",
    "below_horizon", "x_rel_vp3", "y_rel_vp3", "frac_above_horizon",
)


@dataclass(frozen=True)
class SurfaceOptions:
    """Options of the surface-label stage.

    Attributes
    ----------
    work_side_px : int
        Longer side of the working image (pixels). Default 192.
    scales : tuple of float
        Felzenszwalb ``scale`` per segmentation (larger -> fewer, bigger regions).
        Default (40, 120, 400).
    sigma : float
        Felzenszwalb pre-smoothing. Default 0.8.
    min_size_frac : float
        Minimum region size as a fraction of the working image area. Default 0.002.
    """

    work_side_px: int = 192
    scales: tuple[float, ...] = (40.0, 120.0, 400.0)
    sigma: float = 0.8
    min_size_frac: float = 0.002


@dataclass
class SurfaceContext:
    """Per-image quantities at the working resolution.

    Attributes
    ----------
    small : (h, w, 3) uint8 ndarray
        The working image.
    scale : float
        Working pixels per input pixel.
    segmentations : list of (h, w) int ndarray
        Region index maps, one per Felzenszwalb scale.
    line_maps : (h, w, 4) float32 ndarray
        Rasterised segment length per pixel for the vertical, lateral, depth
        vanishing point and unassigned segments.
    pixel_features : (h, w, F0) float32 ndarray
        Per-pixel inputs of the region statistics.
    """

    small: np.ndarray
    scale: float
    segmentations: list
    line_maps: np.ndarray
    pixel_features: np.ndarray
    vp_small: np.ndarray


def _rasterise_lines(shape, segments_small, membership):
    h, w = shape
    maps = np.zeros((4, h, w), np.float32)
    for seg, m in zip(segments_small, membership):
        k = 3 if m < 0 else int(m)
        p0 = (int(round(seg[0])), int(round(seg[1])))
        p1 = (int(round(seg[2])), int(round(seg[3])))
        cv2.line(maps[k], p0, p1, 1.0, 1, lineType=cv2.LINE_8)
    return np.moveaxis(maps, 0, -1)


def felzenszwalb_scales(smooth: np.ndarray, scales, min_size: int) -> list:
    """``skimage.segmentation.felzenszwalb(smooth, scale=s, sigma=0, min_size)`` per scale.

    The edge costs, edges and their order do not depend on ``scale``; they are
    computed once (the same NumPy expressions and ``argsort`` as scikit-image
    0.26) and only the greedy merge (a numba port of its Cython loop) runs per
    scale, so the label maps are identical (tested against scikit-image).

    Parameters
    ----------
    smooth : (h, w, C) float64 ndarray
        The already smoothed image.
    scales : sequence of float
    min_size : int

    Returns
    -------
    list of (h, w) intp ndarray
    """
    from workbench.layout._kernels import felzenszwalb_forest_kernel

    image = np.atleast_3d(np.asarray(smooth, np.float64))
    height, width = image.shape[:2]
    d_down = image[1:, :, :] - image[:height - 1, :, :]
    d_right = image[:, 1:, :] - image[:, :width - 1, :]
    d_dright = image[1:, 1:, :] - image[:height - 1, :width - 1, :]
    d_uright = image[1:, :width - 1, :] - image[:height - 1, 1:, :]
    costs = np.hstack([np.sqrt(np.sum(d * d, axis=-1)).ravel()
                       for d in (d_right, d_down, d_dright, d_uright)]).astype(float)
    idx = np.arange(width * height, dtype=np.intp).reshape(height, width)
    edges = np.vstack([
        np.c_[idx[:, 1:].ravel(), idx[:, :width - 1].ravel()],
        np.c_[idx[1:, :].ravel(), idx[:height - 1, :].ravel()],
        np.c_[idx[1:, 1:].ravel(), idx[:height - 1, :width - 1].ravel()],
        np.c_[idx[:height - 1, 1:].ravel(), idx[1:, :width - 1].ravel()],
    ])
    queue = np.argsort(costs)
    edges = np.ascontiguousarray(edges[queue])
    costs = np.ascontiguousarray(costs[queue])
    out = []
    for s in scales:
        flat = felzenszwalb_forest_kernel(edges, costs, float(s) / 255.0, width * height,
                                          int(min_size))
        old = np.zeros_like(flat)
        while (old != flat).any():
            old = flat
            flat = flat[flat]
        out.append(np.unique(flat, return_inverse=True)[1].reshape(height, width))
    return out


def prepare_surface_context(image: np.ndarray, segments: np.ndarray, membership: np.ndarray,
                            vp_image: np.ndarray, *, options: SurfaceOptions | None = None
                            ) -> SurfaceContext:
    """Segment the image and compute per-pixel inputs for region features.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB ndarray
    segments : (N, 4) ndarray
        Line segments ``(x0, y0, x1, y1)`` in input pixels.
    membership : (N,) int ndarray
        Vanishing point index per segment (-1 none).
    vp_image : (3, 3) ndarray
        Homogeneous vertical, lateral, depth vanishing points in input pixels.
    options : SurfaceOptions, optional

    Returns
    -------
    SurfaceContext
    """
    opts = options or SurfaceOptions()
    h0, w0 = image.shape[:2]
    scale = min(1.0, opts.work_side_px / max(h0, w0))
    w, h = max(8, round(w0 * scale)), max(8, round(h0 * scale))
    small = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    min_size = max(4, int(opts.min_size_frac * h * w))
    # felzenszwalb smooths its float64 input with the same Gaussian at every scale:
    # smooth once and pass sigma=0 (a no-op filter) -- the same segmentations
    smooth = gaussian(img_as_float64(small), sigma=[opts.sigma, opts.sigma, 0],
                      mode="reflect", channel_axis=-1)
    segs = felzenszwalb_scales(smooth, opts.scales, min_size)
    seg_small = np.asarray(segments, float).reshape(-1, 4) * scale
    lines = _rasterise_lines((h, w), seg_small, np.asarray(membership))
    vp_small = np.asarray(vp_image, float).copy()
    vp_small[:, :2] *= scale
    rgb = small.astype(np.float32) / 255.0
    hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV_FULL).astype(np.float32) / 255.0
    gray = cv2.cvtColor(small, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)
    ori = np.mod(np.arctan2(gy, gx), np.pi)
    bins = np.stack([mag * np.clip(1 - np.abs(((ori - a + np.pi / 2) % np.pi) - np.pi / 2)
                                   / (np.pi / 4), 0, 1)
                     for a in (0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)], -1)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    hor = np.cross(vp_small[1], vp_small[2])
    if abs(hor[1]) > 1e-12:
        y_hor = -(hor[0] * xx + hor[2]) / hor[1]
    else:  # vertical horizon line (camera rolled 90 degrees): fall back to the image middle
        y_hor = np.full_like(yy, h / 2.0)
    e = vp_small[2]
    ex, ey = (e[0] / e[2], e[1] / e[2]) if abs(e[2]) > 1e-12 else (w / 2.0, h / 2.0)
    hue = hsv[..., 0] * 2 * np.pi
    pix = np.concatenate([
        rgb, np.cos(hue)[..., None] * hsv[..., 1:2], np.sin(hue)[..., None] * hsv[..., 1:2],
        hsv[..., 1:3], (hsv[..., 2:3] ** 2),
        mag[..., None], bins,
        (xx / w)[..., None], (yy / h)[..., None],
        lines,
        ((yy - y_hor) / h)[..., None], ((xx - ex) / w)[..., None], ((yy - ey) / h)[..., None],
        (yy < y_hor).astype(np.float32)[..., None],
    ], -1).astype(np.float32)
    return SurfaceContext(small, scale, segs, lines, pix, vp_small)


def _group_percentiles(lab: np.ndarray, values: np.ndarray, n: np.ndarray, qs) -> list:
    """``np.percentile(values[lab == i], q)`` for every region ``i`` at once, bit for bit.

    Replicates NumPy's default ``method="linear"`` (virtual index ``(n - 1) q``,
    its two-sided ``_lerp``) on values sorted within each region; empty regions
    give 0.
    """
    srt = values[np.lexsort((values, lab))]
    starts = np.concatenate([[0], np.cumsum(n)[:-1]])
    ok = n > 0
    last = starts + np.maximum(n - 1, 0)
    out = []
    for q in qs:
        virtual = (n - 1).astype(np.float64) * (np.float64(q) / 100)
        prev = np.floor(virtual)
        above = virtual >= n - 1
        prev_i = np.where(above, -1, prev).astype(np.intp)
        gamma = virtual - prev_i
        a = srt[np.where(above, last, starts + np.maximum(prev_i, 0)) * ok]
        b = srt[np.where(above, last, starts + np.maximum(prev_i, 0) + 1) * ok]
        diff = b - a
        res = a + diff * gamma
        hi = gamma >= 0.5
        res[hi] = b[hi] - diff[hi] * (1 - gamma[hi])
        out.append(np.where(ok, res, 0.0))
    return out


def region_features(ctx: SurfaceContext, seg: np.ndarray) -> np.ndarray:
    """Features of every region of one segmentation.

    Parameters
    ----------
    ctx : SurfaceContext
    seg : (h, w) int ndarray
        Region index map (0..R-1).

    Returns
    -------
    (R, len(FEATURE_NAMES)) float64 ndarray
        Columns as :data:`FEATURE_NAMES`.
    """
    lab = seg.ravel()
    r = int(lab.max()) + 1
    from workbench.layout._kernels import region_sums_kernel

    pix32 = np.ascontiguousarray(ctx.pixel_features.reshape(-1, ctx.pixel_features.shape[-1]))
    cnt = np.bincount(lab, minlength=r).astype(np.float64)
    # the per-column np.bincount(lab, pix[:, j]) sums, in one pass (same order, same bits)
    sums = region_sums_kernel(np.ascontiguousarray(lab, np.int64), pix32, r)
    mean = sums / cnt[:, None]
    # columns of pix: 0-2 rgb, 3-4 hue vector, 5-6 s v, 7 v^2, 8 mag, 9-12 bins, 13 x, 14 y,
    # 15-18 lines, 19 below-horizon, 20-21 rel vp3, 22 above-horizon
    v_std = np.sqrt(np.clip(mean[:, 7] - mean[:, 6] ** 2, 0, None))
    n = cnt.astype(np.int64)
    xs, ys = pix32[:, 13].astype(np.float64), pix32[:, 14].astype(np.float64)
    pct = np.column_stack([*_group_percentiles(lab, xs, n, (10, 90)),
                           *_group_percentiles(lab, ys, n, (10, 90))])
    area = cnt / lab.size
    lines = mean[:, 15:19]
    return np.column_stack([
        mean[:, 0:7], v_std, mean[:, 8:13], mean[:, 13:15], pct, area, lines,
        mean[:, 19], mean[:, 20:22], mean[:, 22],
    ])


def region_labels(seg: np.ndarray, label_small: np.ndarray, n_classes: int = len(FACES)
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Majority ground-truth class (1..K, 0 unlabelled) and its purity per region."""
    lab = seg.ravel()
    r = int(lab.max()) + 1
    gt = label_small.ravel().astype(np.int64)
    hist = np.zeros((r, n_classes + 1))
    np.add.at(hist, (lab, gt), 1.0)
    hist[:, 0] = 0.0
    tot = hist.sum(1)
    cls = hist.argmax(1)
    purity = np.where(tot > 0, hist.max(1) / np.maximum(tot, 1), 0.0)
    return np.where(tot > 0, cls, 0), purity


def pixel_confidences(ctx: SurfaceContext, region_proba: list) -> np.ndarray:
    """(h, w, 6) float32 confidences: region probabilities averaged over segmentations."""
    h, w = ctx.segmentations[0].shape
    acc = np.zeros((h, w, len(FACES)), np.float32)
    for seg, proba in zip(ctx.segmentations, region_proba):
        acc += proba[seg].astype(np.float32)
    return acc / len(ctx.segmentations)
