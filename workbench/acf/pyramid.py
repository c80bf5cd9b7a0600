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

from workbench.acf.channels import channel_types, compute_channels, conv_tri, tri_kernel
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
    approx_from: str = "nearest",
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
    approx_from : {"nearest", "finer"}
        Exact scale an approximated one is resampled from: the nearest in scale,
        up or down (``chnsPyramid``), or the next finer one (downsampling only).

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
    if approx_from not in ("nearest", "finer"):
        raise WorkbenchError(f"approx_from must be 'nearest' or 'finer', got {approx_from!r}")
    # exact levels are kept as computed, (C, h, w); the approximated ones are resampled
    # from them in chunks of up to 4 channels per OpenCV call (per channel the arithmetic
    # is that of a single-channel call: tested; where OpenCV's rounding depends on the
    # number of channels, see _per_channel, channel by channel) and scaled by the power
    # law into one (C, h, w) buffer; every level is then smoothed and padded by one
    # compiled pass (convTri of radius 1, bit for bit; other radii through OpenCV)
    n_c = len(types)
    chunks = _resize_chunks(n_c)
    src: dict[int, np.ndarray] = {}
    src_parts: dict[int, list[np.ndarray]] = {}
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
        src[int(i)] = chw
        if popts.n_approx > 0:
            src_parts[int(i)] = [np.ascontiguousarray(chw[a:b].transpose(1, 2, 0))
                                 for a, b in chunks]
    pad_c = (int(np.ceil(pad[0] / shrink)), int(np.ceil(pad[1] / shrink)))
    py, px = pad_c
    replicate = np.isin(types, (0, 3))
    tri1 = popts.smooth > 0 and _is_tri1(popts.smooth)
    out = []
    for i in range(n):
        if exact[i]:
            level = src[int(i)]
        else:
            if approx_from == "nearest":
                ref = int(exact_idx[np.argmin(np.abs(exact_idx - i))])
            else:
                ref = int(exact_idx[exact_idx < i].max())
            ch = int(round(scaleshw[i, 0] * h)) // shrink
            cw = int(round(scaleshw[i, 1] * w)) // shrink
            ratio = ((scales[i] / scales[ref]) ** (-lam)).astype(np.float32)
            src_hw = src[ref].shape[1:]
            interp = cv2.INTER_AREA if ch < src_hw[0] else cv2.INTER_LINEAR
            level = np.empty((n_c, ch, cw), np.float32)
            for (a, b), part in zip(chunks, src_parts[ref], strict=True):
                if _per_channel(src_hw, (ch, cw), b - a):
                    for k in range(a, b):
                        r = cv2.resize(np.ascontiguousarray(part[:, :, k - a]), (cw, ch),
                                       interpolation=interp)
                        _scale_into(r.reshape(ch, cw, 1), ratio, level, k)
                else:
                    r = cv2.resize(part, (cw, ch), interpolation=interp)
                    _scale_into(r.reshape(ch, cw, b - a), ratio, level, a)
        hh, ww = level.shape[1:]
        d = np.empty((n_c, hh + 2 * py, ww + 2 * px), np.float32)
        if tri1:
            _smooth_pad(level, d, py, px, replicate)
        else:
            part = np.ascontiguousarray(level.transpose(1, 2, 0))
            if popts.smooth > 0:
                part = conv_tri(part, popts.smooth).reshape(hh, ww, n_c)
            _place_padded(part, d, py, px, replicate)
        out.append(d)
    return Pyramid(out, scales, scaleshw, exact, pad_c, shrink, (h, w))


@njit(cache=True, nogil=True)
def _place_padded(level, d, py, px, replicate):  # pragma: no cover - compiled
    """Write (h, w, C) channels into ``d`` (C, h + 2 py, w + 2 px), padded.

    Where ``replicate[c]`` the border repeats the edge values (``BORDER_REPLICATE``),
    else it is zero.
    """
    hh, ww, n_c = level.shape
    for c in range(n_c):
        rep = replicate[c]
        for y in range(hh + 2 * py):
            if not rep and (y < py or y >= py + hh):
                d[c, y, :] = 0.0
                continue
            sy = min(max(y - py, 0), hh - 1)
            left = level[sy, 0, c] if rep else np.float32(0.0)
            right = level[sy, ww - 1, c] if rep else np.float32(0.0)
            for x in range(px):
                d[c, y, x] = left
                d[c, y, px + ww + x] = right
            for x in range(ww):
                d[c, y, px + x] = level[sy, x, c]


@njit(cache=True, nogil=True)
def _scale_into(part, ratio, level, a):  # pragma: no cover - compiled
    """``level[a + k] = part[:, :, k] * ratio[a + k]`` in float32 (the power law).

    ``part`` (h, w, K) interleaved as OpenCV returns it, ``level`` (C, h, w) planar.
    """
    hh, ww, k_n = part.shape
    for k in range(k_n):
        r = ratio[a + k]
        dst = level[a + k]
        for y in range(hh):
            for x in range(ww):
                dst[y, x] = part[y, x, k] * r


def _is_tri1(radius: float) -> bool:
    """True when ``convTri(radius)`` is the [1 2 1] / 4 filter of :func:`_smooth_pad`."""
    if not 0 < radius <= 1:
        return False
    k = tri_kernel(radius)
    return bool(k[0] == np.float32(0.25) and k[1] == np.float32(0.5))


@njit(cache=True, nogil=True)
def _smooth_pad(level, d, py, px, replicate):  # pragma: no cover - compiled
    """``convTri`` of radius 1 of each channel of ``level`` (C, h, w), written padded into
    ``d`` (C, h + 2 py, w + 2 px).

    The [1 2 1] / 4 filter along rows, then along columns, with OpenCV's
    ``BORDER_REFLECT`` (the edge value repeated), each output summed as
    ``(left / 4 + right / 4) + centre / 2`` in float32: the bytes of
    :func:`~workbench.acf.channels.conv_tri` (``cv2.sepFilter2D``; tested). The
    border is the edge values repeated where ``replicate[c]``, else zeros.
    """
    n_c, hh, ww = level.shape
    q = np.float32(0.25)
    hf = np.float32(0.5)
    tmp = np.empty((hh, ww), np.float32)
    for c in range(n_c):
        pl = level[c]
        for y in range(hh):
            s = pl[y]
            t = tmp[y]
            if ww == 1:
                t[0] = (s[0] * q + s[0] * q) + s[0] * hf
                continue
            t[0] = (s[0] * q + s[1] * q) + s[0] * hf
            for x in range(1, ww - 1):
                t[x] = (s[x - 1] * q + s[x + 1] * q) + s[x] * hf
            t[ww - 1] = (s[ww - 2] * q + s[ww - 1] * q) + s[ww - 1] * hf
        rep = replicate[c]
        dc = d[c]
        for y in range(hh):
            ra = tmp[max(y - 1, 0)]
            rb = tmp[y]
            rc = tmp[min(y + 1, hh - 1)]
            drow = dc[py + y]
            for x in range(ww):
                drow[px + x] = (ra[x] * q + rc[x] * q) + rb[x] * hf
            left = drow[px] if rep else np.float32(0.0)
            right = drow[px + ww - 1] if rep else np.float32(0.0)
            for x in range(px):
                drow[x] = left
                drow[px + ww + x] = right
        for y in range(py):
            for x in range(ww + 2 * px):
                dc[y, x] = dc[py, x] if rep else np.float32(0.0)
                dc[py + hh + y, x] = dc[py + hh - 1, x] if rep else np.float32(0.0)


def _per_channel(src_hw: tuple[int, ...], dst_hw: tuple[int, int], n_channels: int) -> bool:
    """True when a multi-channel ``cv2.resize`` would round unlike single-channel calls.

    Measured for float32 (OpenCV 5): 3 and 4 channels give the bytes of single-channel
    calls in the linear (enlargement) and generic area (non-integer shrink) paths;
    2 channels differ in the linear path and the integer-factor area path differs for
    2 and 3 channels. Those cases are resampled channel by channel.
    """
    if n_channels == 1:
        return False
    (sh, sw), (dh, dw) = src_hw, dst_hw
    integer_shrink = dh < sh and dw < sw and sh % dh == 0 and sw % dw == 0
    return n_channels == 2 or integer_shrink


def _resize_chunks(n_channels: int) -> list[tuple[int, int]]:
    """Channel runs resampled together: colour (3), then runs of at most 4."""
    out = [(0, min(3, n_channels))]
    while out[-1][1] < n_channels:
        a = out[-1][1]
        out.append((a, min(a + 4, n_channels)))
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
