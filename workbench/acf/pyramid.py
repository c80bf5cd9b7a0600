"""The fast feature pyramid (``chnsPyramid``) and the power-law fit (``chnsScaling``).

Channels are computed exactly at one scale per octave; the ``n_approx`` scales
in between are resampled from the nearest exact scale and corrected by the
power law ``f(I_s) ~ f(I) s^-lambda`` of Dollár et al. [1]_, section 4.

References
----------
.. [1] P. Dollár, R. Appel, S. Belongie, P. Perona, "Fast Feature Pyramids for
   Object Detection", IEEE TPAMI 36(8), 2014.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

from workbench.acf.channels import channel_types, compute_channels, conv_tri
from workbench.acf.options import ChannelOptions, PyramidOptions
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8

__all__ = ["Pyramid", "pyramid_scales", "chns_pyramid", "estimate_lambdas", "DEFAULT_LAMBDAS"]

#: Fallback exponents (colour, magnitude, orientation, prior) when none are fitted;
#: the paper's figures for natural images (colour 0, gradients ~0.1).
DEFAULT_LAMBDAS: tuple[float, float, float, float] = (0.0, 0.11, 0.11, 0.0)


@dataclass
class Pyramid:
    """Channels of an image at many scales.

    Attributes
    ----------
    data : list of (C, h_i, w_i) float32 ndarray
        Channels at each scale, padded by ``pad`` (cells) on each side.
    scales : (S,) ndarray
        Nominal scale factors, largest first.
    scaleshw : (S, 2) ndarray
        Actual (y, x) scale factors of each level (sizes are multiples of shrink).
    exact : (S,) bool ndarray
        True where the channels were computed, False where approximated.
    pad : (2,) int
        Padding (y, x) in cells added on each side of each level.
    shrink : int
    image_size : (2,) int
        (H, W) of the image in pixels.
    """

    data: list[np.ndarray]
    scales: np.ndarray
    scaleshw: np.ndarray
    exact: np.ndarray
    pad: tuple[int, int]
    shrink: int
    image_size: tuple[int, int]


def pyramid_scales(
    image_size: tuple[int, int],
    min_ds: tuple[int, int],
    *,
    shrink: int = 4,
    n_per_oct: int = 8,
    n_oct_up: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Scales at which a ``min_ds`` window still fits the image (``getScales``).

    Parameters
    ----------
    image_size : (H, W) pixels
    min_ds : (h, w) pixels, the smallest model window

    Returns
    -------
    scales : (S,) ndarray, ``2^(-i / n_per_oct + n_oct_up)``
    scaleshw : (S, 2) ndarray, (y, x) scales whose image sizes are multiples of shrink

    Examples
    --------
    >>> s, shw = pyramid_scales((480, 640), (96, 48))
    >>> len(s), float(s[0]), float(s[8])
    (19, 1.0, 0.5)
    """
    h, w = image_size
    n = int(np.floor(n_per_oct * (n_oct_up + np.log2(min(h / min_ds[0], w / min_ds[1])))) + 1)
    if n < 1:
        return np.zeros(0), np.zeros((0, 2))
    scales = 2.0 ** (-np.arange(n) / n_per_oct + n_oct_up)
    sizes = np.maximum(np.round(np.outer(scales, [h, w]) / shrink), 1) * shrink
    keep = np.r_[True, np.any(np.diff(sizes, axis=0) != 0, axis=1)]
    scales, sizes = scales[keep], sizes[keep]
    scaleshw = sizes / np.array([h, w], float)
    return scales, scaleshw


def chns_pyramid(
    image: np.ndarray,
    *,
    min_ds: tuple[int, int],
    pad: tuple[int, int] = (0, 0),
    channel_options: ChannelOptions | None = None,
    options: PyramidOptions | None = None,
    extra: np.ndarray | None = None,
) -> Pyramid:
    """Channel pyramid of an image, exact at octaves and approximated between.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    min_ds : (h, w) pixels
        Smallest window; scales where it does not fit are not computed.
    pad : (pad_y, pad_x) pixels
        Padding added around each level (replicate for colour and prior
        channels, zeros for gradients), rounded up to whole cells.
    channel_options, options : ChannelOptions, PyramidOptions
    extra : (H, W, K) float32 ndarray, optional
        Layout-prior pixel channels.

    Returns
    -------
    Pyramid

    Examples
    --------
    >>> img = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    >>> p = chns_pyramid(img, min_ds=(32, 32))
    >>> [d.shape for d in p.data[::8]], p.exact[::8].tolist()
    ([(10, 24, 32), (10, 12, 16)], [True, True])
    """
    copts = channel_options or ChannelOptions()
    popts = options or PyramidOptions()
    image = as_rgb_uint8(image)
    h, w = image.shape[:2]
    shrink = copts.shrink
    n_extra = 0 if extra is None else (1 if np.ndim(extra) == 2 else np.shape(extra)[2])
    types = channel_types(copts, n_extra)
    lambdas = np.asarray(popts.lambdas if popts.lambdas is not None else DEFAULT_LAMBDAS, float)
    if len(lambdas) < 4:
        lambdas = np.r_[lambdas, np.zeros(4 - len(lambdas))]
    lam = lambdas[types]
    scales, scaleshw = pyramid_scales((h, w), min_ds, shrink=shrink, n_per_oct=popts.n_per_oct,
                                      n_oct_up=popts.n_oct_up)
    if len(scales) == 0:
        raise WorkbenchError(f"image {w}x{h} is smaller than the model window "
                             f"{min_ds[1]}x{min_ds[0]}; use a larger image or smaller model_ds")
    n = len(scales)
    step = popts.n_approx + 1
    exact_idx = np.arange(0, n, step)
    if popts.n_oct_up > 0 and popts.n_approx > 0:
        # also compute the original scale exactly (the toolbox's "isR" includes it)
        exact_idx = np.union1d(exact_idx, [popts.n_oct_up * popts.n_per_oct])
        exact_idx = exact_idx[exact_idx < n]
    exact = np.zeros(n, bool)
    exact[exact_idx] = True
    # channels are handled in chunks of up to 3 of one padding kind, (h, w, 3) for OpenCV:
    # 4-5 calls per level instead of one per channel; per channel the arithmetic is that
    # of a single-channel call (tested; where OpenCV's rounding depends on the number of
    # channels, see _generic_area, the resampling stays channel by channel)
    chunks = _chunks(types)
    src: dict[int, list[np.ndarray]] = {}
    for i in exact_idx:
        hs, ws = (int(round(scaleshw[i, 0] * h)), int(round(scaleshw[i, 1] * w)))
        im_s = image if (hs, ws) == (h, w) else cv2.resize(
            image, (ws, hs), interpolation=cv2.INTER_AREA if hs < h else cv2.INTER_LINEAR)
        ex_s = None
        if extra is not None:
            ex_s = np.asarray(extra, np.float32)
            if (hs, ws) != (h, w):
                ex_s = cv2.resize(ex_s, (ws, hs), interpolation=cv2.INTER_LINEAR)
        chw = compute_channels(im_s, options=copts, extra=ex_s)
        src[int(i)] = [np.ascontiguousarray(chw[a:b].transpose(1, 2, 0)) for a, b, _ in chunks]
    pad_c = (int(np.ceil(pad[0] / shrink)), int(np.ceil(pad[1] / shrink)))
    py, px = pad_c
    n_c = len(types)
    out = []
    for i in range(n):
        if exact[i]:
            parts = src[int(i)]
        else:
            ref = int(exact_idx[np.argmin(np.abs(exact_idx - i))])
            ch = int(round(scaleshw[i, 0] * h)) // shrink
            cw = int(round(scaleshw[i, 1] * w)) // shrink
            ratio = ((scales[i] / scales[ref]) ** (-lam)).astype(np.float32)
            interp = cv2.INTER_AREA if ch < src[ref][0].shape[0] else cv2.INTER_LINEAR
            parts = []
            for (a, b, _), part in zip(chunks, src[ref], strict=True):
                if _generic_area(part.shape[:2], (ch, cw)):
                    r = cv2.resize(part, (cw, ch), interpolation=interp).reshape(ch, cw, b - a)
                else:  # OpenCV's linear and integer-factor paths depend on the channels
                    r = np.stack([cv2.resize(np.ascontiguousarray(part[:, :, k]), (cw, ch),
                                             interpolation=interp) for k in range(b - a)], 2)
                parts.append(r * ratio[a:b])
        hh, ww = parts[0].shape[:2]
        d = np.empty((n_c, hh + 2 * py, ww + 2 * px), np.float32)
        for (a, b, replicate), part in zip(chunks, parts, strict=True):
            if popts.smooth > 0:
                part = conv_tri(part, popts.smooth).reshape(hh, ww, b - a)
            _place_padded(np.ascontiguousarray(part), d, a, py, px, replicate)
        out.append(d)
    return Pyramid(out, scales, scaleshw, exact, pad_c, shrink, (h, w))


@njit(cache=True, nogil=True)
def _place_padded(part, d, a, py, px, replicate):  # pragma: no cover - compiled
    """Write (h, w, k) channels into ``d[a:a + k]`` (C, h + 2 py, w + 2 px), padded.

    ``replicate``: the border repeats the edge values (``BORDER_REPLICATE``),
    else zeros.
    """
    hh, ww, k = part.shape
    for c in range(k):
        for y in range(hh + 2 * py):
            sy = min(max(y - py, 0), hh - 1)
            inside_y = py <= y < py + hh
            for x in range(ww + 2 * px):
                sx = min(max(x - px, 0), ww - 1)
                if replicate or (inside_y and px <= x < px + ww):
                    d[a + c, y, x] = part[sy, sx, c]
                else:
                    d[a + c, y, x] = 0.0


def _generic_area(src_hw: tuple[int, ...], dst_hw: tuple[int, int]) -> bool:
    """True when OpenCV's INTER_AREA takes its generic path (per-channel arithmetic).

    That is a strict shrink in both directions by a non-integer factor in at least
    one: an integer factor in both takes the "area fast" path and any enlargement
    the linear one, whose rounding depends on the number of channels.
    """
    (sh, sw), (dh, dw) = src_hw, dst_hw
    if dh >= sh or dw >= sw:
        return False
    return not (sh % dh == 0 and sw % dw == 0)


def _chunks(types: np.ndarray) -> list[tuple[int, int, bool]]:
    """Runs of at most 3 channels of one type: (start, stop, replicate padding).

    Colour and prior channels (types 0, 3) are padded by replication, gradient
    channels (types 1, 2) by zeros; magnitude and orientations share runs.
    """
    kind = np.where(np.isin(types, (1, 2)), 1, types)
    out = []
    a = 0
    while a < len(types):
        b = a + 1
        while b < len(types) and b - a < 3 and kind[b] == kind[a]:
            b += 1
        out.append((a, b, bool(kind[a] != 1)))
        a = b
    return out


def estimate_lambdas(
    images: Sequence[np.ndarray],
    *,
    channel_options: ChannelOptions | None = None,
    n_per_oct: int = 8,
    n_octaves: int = 1,
    extra: Sequence[np.ndarray] | None = None,
) -> tuple[float, float, float, float]:
    """Fit the power-law exponents of each channel type (``chnsScaling``).

    For each image the mean of each channel type is measured at scale 1 and at
    ``s = 2^(-k / n_per_oct)``, k = 1..``n_per_oct * n_octaves``; lambda is the
    least-squares slope of ``-log2(f_s / f_1)`` against ``log2(s)`` over all
    images (through the origin).

    Parameters
    ----------
    images : sequence of (H, W, 3) uint8 ndarray
    extra : sequence of (H, W, K) float32 ndarray, optional (prior channels)

    Returns
    -------
    (lambda_colour, lambda_magnitude, lambda_orientation, lambda_prior)

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> imgs = [cv2.resize(rng.integers(0, 255, (40, 40, 3), dtype=np.uint8), (160, 160))]
    >>> lam = estimate_lambdas(imgs)
    >>> abs(lam[0]) < 0.05 and lam[1] > 0
    True
    """
    copts = channel_options or ChannelOptions()
    if len(images) == 0:
        raise WorkbenchError("estimate_lambdas needs at least one image")
    ks = np.arange(1, n_per_oct * n_octaves + 1)
    scales = 2.0 ** (-ks / n_per_oct)
    logs, logr = [], []
    for j, img in enumerate(images):
        img = as_rgb_uint8(img)
        ex = None if extra is None else extra[j]
        base = _type_means(compute_channels(img, options=copts, extra=ex), copts)
        h, w = img.shape[:2]
        for s in scales:
            hs, ws = int(round(h * s)), int(round(w * s))
            if min(hs, ws) < 4 * copts.shrink:
                continue
            ex_s = None if ex is None else cv2.resize(np.asarray(ex, np.float32), (ws, hs))
            im_s = cv2.resize(img, (ws, hs), interpolation=cv2.INTER_AREA)
            f = _type_means(compute_channels(im_s, options=copts, extra=ex_s), copts)
            logs.append(np.log2(s))
            logr.append(np.log2(np.maximum(f, 1e-12) / np.maximum(base, 1e-12)))
    if not logs:
        raise WorkbenchError("images are too small to fit lambdas; use images of >= 64 pixels")
    x = np.asarray(logs)
    y = np.asarray(logr)
    lam = -(x @ y) / (x @ x)
    out = [float(lam[0]), float(lam[1]), float(lam[2]), float(lam[3]) if extra else 0.0]
    return (out[0], out[1], out[2], out[3])


def _type_means(chns: np.ndarray, copts: ChannelOptions) -> np.ndarray:
    n_extra = chns.shape[0] - copts.n_channels
    types = channel_types(copts, n_extra)
    m = chns.reshape(chns.shape[0], -1).mean(axis=1)
    return np.array([m[types == t].mean() if np.any(types == t) else 1.0 for t in range(4)])
