"""Aggregated channel features: LUV, normalised gradient magnitude, orientations.

The ten channels of Dollár's ``chnsCompute`` with its defaults: the image in LUV
(3), the gradient magnitude normalised by its local average (1) and the
magnitude split into 6 hard orientation bins over [0, pi) (6), each aggregated
as the mean over ``shrink x shrink`` blocks. Layout-prior channels (surface
confidences) are aggregated the same way and appended.

References
----------
.. [1] P. Dollár, R. Appel, S. Belongie, P. Perona, "Fast Feature Pyramids for
   Object Detection", IEEE TPAMI 36(8), 2014, section 3 and appendix.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit

from workbench.acf.options import ChannelOptions
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8

__all__ = [
    "conv_tri",
    "tri_kernel",
    "rgb_to_luv",
    "gradient_magnitude",
    "gradient_histogram",
    "aggregate",
    "compute_channels",
    "channel_names",
    "channel_types",
]


def conv_tri(image: np.ndarray, radius: float) -> np.ndarray:
    """Separable triangle filter (``convTri``) with symmetric borders.

    Parameters
    ----------
    image : (H, W) or (H, W, C) float32 ndarray
    radius : float
        ``r <= 1``: the 3-tap filter ``[1 p 1] / (2 + p)`` with
        ``p = 12 / r / (r + 2) - 2``; ``r > 1``: the triangle of ``2 r + 1`` taps
        (r rounded); 0 returns the input.

    Returns
    -------
    (H, W) or (H, W, C) float32 ndarray

    Examples
    --------
    >>> x = np.zeros((5, 5), np.float32); x[2, 2] = 1
    >>> float(conv_tri(x, 2)[2, 2])  # centre tap (3/9)**2
    0.1111111...
    """
    if radius <= 0:
        return np.asarray(image, np.float32)
    k = tri_kernel(radius)
    return cv2.sepFilter2D(np.asarray(image, np.float32), -1, k, k,
                           borderType=cv2.BORDER_REFLECT)


def tri_kernel(radius: float) -> np.ndarray:
    """The 1D float32 taps of ``convTri(radius)`` (``radius > 0``), see :func:`conv_tri`.

    Examples
    --------
    >>> tri_kernel(1).tolist()
    [0.25, 0.5, 0.25]
    """
    if radius <= 1:
        p = 12.0 / radius / (radius + 2) - 2
        kernel = np.array([1.0, p, 1.0]) / (2 + p)
    else:
        r = int(round(radius))
        kernel = np.concatenate([np.arange(1, r + 2), np.arange(r, 0, -1)]).astype(float)
        kernel /= kernel.sum()
    return kernel.astype(np.float32)


def rgb_to_luv(image: np.ndarray) -> np.ndarray:
    """CIE LUV scaled as the toolbox does: ``L/270``, ``(u+88)/270``, ``(v+134)/270``.

    Uses OpenCV's 8-bit conversion and maps its codes back to LUV units with a
    lookup table (L, u, v quantised to 1/255 of their ranges).

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB

    Returns
    -------
    (H, W, 3) float32 ndarray, each channel roughly in [0, 1]

    Examples
    --------
    >>> luv = rgb_to_luv(np.full((1, 1, 3), 255, np.uint8))
    >>> [round(float(v), 3) for v in luv[0, 0]]  # white: L=100, u=v=0
    [0.37, 0.323, 0.495]
    """
    luv8 = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2Luv)
    return cv2.LUT(luv8, _LUV_LUT)


def _luv_lut() -> np.ndarray:
    code = np.arange(256, dtype=np.float64)
    lum = code * 100 / 255
    u = code * 354 / 255 - 134
    v = code * 262 / 255 - 140
    lut = np.stack([lum, u + 88, v + 134], axis=-1) / 270
    return np.ascontiguousarray(lut.reshape(1, 256, 3), dtype=np.float32)


_LUV_LUT = _luv_lut()


@njit(cache=True, nogil=True)
def _bin_boundaries(n_orients):  # pragma: no cover - compiled
    """Orientation bin boundaries ``k pi / n`` as (cos, sin) float32 arrays."""
    cs = np.empty(n_orients, np.float32)
    sn = np.empty(n_orients, np.float32)
    for k in range(n_orients):
        cs[k] = np.cos(k * np.pi / n_orients)
        sn[k] = np.sin(k * np.pi / n_orients)
    return cs, sn


@njit(cache=True, nogil=True)
def _grad_kernel(luv, n_orients):  # pragma: no cover - compiled
    """Magnitude, (gx, gy) of the strongest colour channel and its orientation bin."""
    h, w, _ = luv.shape
    mag = np.empty((h, w), np.float32)
    gxs = np.empty((h, w), np.float32)
    gys = np.empty((h, w), np.float32)
    bins = np.empty((h, w), np.int8)
    # bin boundaries k pi / n (k = 1..n-1) as unit vectors; theta >= phi <=> cross >= 0
    cs, sn = _bin_boundaries(n_orients)
    for y in range(h):
        y0 = max(y - 1, 0)
        y1 = min(y + 1, h - 1)
        for x in range(w):
            x0 = max(x - 1, 0)
            x1 = min(x + 1, w - 1)
            best = np.float32(-1.0)
            bx = np.float32(0.0)
            by = np.float32(0.0)
            for c in range(3):
                gx = (luv[y, x1, c] - luv[y, x0, c]) * np.float32(0.5)
                gy = (luv[y1, x, c] - luv[y0, x, c]) * np.float32(0.5)
                m = gx * gx + gy * gy
                if m > best:
                    best = m
                    bx = gx
                    by = gy
            mag[y, x] = np.sqrt(best)
            gxs[y, x] = bx
            gys[y, x] = by
            if by < 0 or (by == 0 and bx < 0):
                bx = -bx
                by = -by
            k = 0
            while k + 1 < n_orients and cs[k + 1] * by - sn[k + 1] * bx >= 0:
                k += 1
            bins[y, x] = k
    return mag, gxs, gys, bins


def gradient_magnitude(
    luv: np.ndarray, *, norm_rad: int = 5, norm_const: float = 0.005
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised gradient magnitude and orientation (``gradientMag``).

    Central differences (one-sided at the border, halved as at the centre) on
    each colour channel; at each pixel the channel of largest magnitude is kept.
    The magnitude is divided by its ``convTri`` average of radius ``norm_rad``
    plus ``norm_const``.

    Parameters
    ----------
    luv : (H, W, 3) float32 ndarray
    norm_rad, norm_const : normalisation radius (pixels) and constant

    Returns
    -------
    M : (H, W) float32 ndarray, normalised magnitude
    O : (H, W) float32 ndarray, orientation in [0, pi) radians

    Examples
    --------
    >>> ramp = np.tile(np.arange(4, dtype=np.float32), (3, 1))[..., None].repeat(3, 2)
    >>> m, o = gradient_magnitude(ramp, norm_rad=0)
    >>> float(m[1, 1]), float(o[1, 1])
    (1.0, 0.0)
    """
    mag, gx, gy, _ = _grad_kernel(np.ascontiguousarray(luv, dtype=np.float32), 6)
    orient = np.arctan2(gy, gx)
    orient[orient < 0] += np.float32(np.pi)
    orient[orient >= np.pi] = 0
    if norm_rad > 0:
        mag = mag / (conv_tri(mag, norm_rad) + np.float32(norm_const))
    return mag.astype(np.float32), orient


def gradient_histogram(mag: np.ndarray, orient: np.ndarray, *, n_orients: int = 6) -> np.ndarray:
    """Magnitude split into ``n_orients`` hard orientation bins (``gradientHist``).

    Returns
    -------
    (H, W, n_orients) float32 ndarray; channel k holds the magnitude where the
    orientation falls in ``[k pi / n, (k + 1) pi / n)`` and 0 elsewhere.
    """
    bins = np.minimum((orient * np.float32(n_orients / np.pi)).astype(np.int32), n_orients - 1)
    out = np.zeros(mag.shape + (n_orients,), np.float32)
    np.put_along_axis(out, bins[..., None], mag[..., None], axis=2)
    return out


def aggregate(channels: np.ndarray, shrink: int) -> np.ndarray:
    """Block means over ``shrink x shrink`` pixels.

    Parameters
    ----------
    channels : (H, W, C) float32 ndarray; H and W are cropped to multiples of shrink

    Returns
    -------
    (H // shrink, W // shrink, C) float32 ndarray
    """
    if shrink == 1:
        return channels
    h, w = (channels.shape[0] // shrink), (channels.shape[1] // shrink)
    c = channels[: h * shrink, : w * shrink]
    return cv2.resize(c, (w, h), interpolation=cv2.INTER_AREA).reshape(h, w, -1)


@njit(cache=True, nogil=True, inline="always")
def _strongest(rc, ra, rb, x0, x, x1):  # pragma: no cover - compiled
    """Magnitude and (gx, gy) (flipped to the upper half plane) of the strongest channel.

    ``rc, ra, rb``: rows y, y - 1 and y + 1 (clamped) of an (H, W, 3) image; ``x0, x1``:
    the columns x - 1 and x + 1 (clamped). The float32 expressions of
    :func:`_grad_kernel`, the strongest channel chosen by selects.
    """
    half = np.float32(0.5)
    gx0 = (rc[x1, 0] - rc[x0, 0]) * half
    gy0 = (rb[x, 0] - ra[x, 0]) * half
    gx1 = (rc[x1, 1] - rc[x0, 1]) * half
    gy1 = (rb[x, 1] - ra[x, 1]) * half
    gx2 = (rc[x1, 2] - rc[x0, 2]) * half
    gy2 = (rb[x, 2] - ra[x, 2]) * half
    m0 = gx0 * gx0 + gy0 * gy0
    m1 = gx1 * gx1 + gy1 * gy1
    m2 = gx2 * gx2 + gy2 * gy2
    best = m0
    bx = gx0
    by = gy0
    c1 = m1 > best
    best = m1 if c1 else best
    bx = gx1 if c1 else bx
    by = gy1 if c1 else by
    c2 = m2 > best
    best = m2 if c2 else best
    bx = gx2 if c2 else bx
    by = gy2 if c2 else by
    flip = (by < 0) | ((by == 0) & (bx < 0))
    return np.sqrt(best), (-bx if flip else bx), (-by if flip else by)


@njit(cache=True, nogil=True)
def _mag_bins_kernel(luv, n_orients):  # pragma: no cover - compiled
    """Magnitude and orientation bin of :func:`_grad_kernel` without (gx, gy).

    The same float32 expressions (:func:`_strongest`), and the bins counted as the
    boundaries passed (the first failing test of the while loop of
    :func:`_grad_kernel`), so that the bytes are equal (tested). Written to
    vectorise: the interior columns without clamping, the bins one boundary at a
    time over a whole row.
    """
    h, w, _ = luv.shape
    mag = np.empty((h, w), np.float32)
    bins = np.empty((h, w), np.int8)
    cs, sn = _bin_boundaries(n_orients)
    bxs = np.empty(w, np.float32)
    bys = np.empty(w, np.float32)
    alive = np.empty(w, np.int8)
    count = np.empty(w, np.int8)
    for y in range(h):
        ra = luv[max(y - 1, 0)]
        rb = luv[min(y + 1, h - 1)]
        rc = luv[y]
        mrow = mag[y]
        for x in range(1, w - 1):
            m, bx, by = _strongest(rc, ra, rb, x - 1, x, x + 1)
            mrow[x] = m
            bxs[x] = bx
            bys[x] = by
        for x in (0, w - 1):
            m, bx, by = _strongest(rc, ra, rb, max(x - 1, 0), x, min(x + 1, w - 1))
            mrow[x] = m
            bxs[x] = bx
            bys[x] = by
        for x in range(w):
            alive[x] = 1
            count[x] = 0
        for kk in range(1, n_orients):  # leading boundaries passed
            c = cs[kk]
            s = sn[kk]
            for x in range(w):
                a = alive[x] & np.int8(c * bys[x] - s * bxs[x] >= 0)
                alive[x] = a
                count[x] += a
        brow = bins[y]
        for x in range(w):
            brow[x] = count[x]
    return mag, bins


@njit(cache=True, nogil=True)
def _aggregate_gradients(mag, norm, norm_const, bins, shrink, n_orients,
                         out):  # pragma: no cover - compiled
    """Sum the normalised magnitude, whole and split by orientation bin, over
    ``shrink x shrink`` blocks into ``out (1 + n_orients, h, w)``.

    The magnitude is normalised on the fly, ``mag / (norm + norm_const)`` in float32
    as numpy computes it; an empty ``norm`` (``norm_rad`` 0) leaves it as is.

    Each block is summed row by row (each row left to right, then the rows top to
    bottom) and scaled by ``1 / shrink^2`` in float32: the arithmetic of OpenCV's
    integer-factor ``INTER_AREA`` resize for shrink 4, so the result equals
    aggregating the full-resolution channels with :func:`aggregate` bit for bit
    (tested). A whole row of blocks is accumulated at once (cache-friendly).
    """
    _, h, w = out.shape
    scale = np.float32(1.0 / (shrink * shrink))
    normalise = norm.shape[0] > 0
    n_k = n_orients + 1
    acc = np.zeros((w, n_k), np.float32)
    row = np.zeros((w, n_k), np.float32)
    for i in range(h):
        acc[:] = 0
        for sy in range(shrink):
            y = i * shrink + sy
            row[:] = 0
            for j in range(w):
                for sx in range(shrink):
                    x = j * shrink + sx
                    v = mag[y, x] / (norm[y, x] + norm_const) if normalise else mag[y, x]
                    row[j, 0] += v
                    row[j, 1 + bins[y, x]] += v
            for j in range(w):
                for k in range(n_k):
                    acc[j, k] += row[j, k]
        for k in range(n_k):
            for j in range(w):
                out[k, i, j] = acc[j, k] * scale


def compute_channels(
    image: np.ndarray,
    *,
    options: ChannelOptions | None = None,
    extra: np.ndarray | None = None,
) -> np.ndarray:
    """The aggregated channels of one image (``chnsCompute``).

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB (gray and RGBA are converted)
    options : ChannelOptions
    extra : (H, W, K) float32 ndarray, optional
        Additional pixel channels (layout-prior confidences in [0, 1]),
        aggregated like the others and appended.

    Returns
    -------
    (C, H // shrink, W // shrink) float32 ndarray
        Channel order: L, U, V, |grad|, the orientation bins, then ``extra``.

    Examples
    --------
    >>> img = np.zeros((32, 24, 3), np.uint8); img[:, 12:] = 255
    >>> chns = compute_channels(img)
    >>> chns.shape
    (10, 8, 6)
    >>> bool(chns[3, :, 2:4].max() > chns[3, :, 0].max())  # the edge in |grad|
    True
    """
    opts = options or ChannelOptions()
    image = as_rgb_uint8(image)
    h, w = image.shape[:2]
    if h < opts.shrink or w < opts.shrink:
        raise WorkbenchError(f"image must be at least {opts.shrink} pixels on each side, "
                             f"got {w}x{h}")
    luv = conv_tri(rgb_to_luv(image), opts.smooth)
    mag, bins = _mag_bins_kernel(luv, opts.n_orients)
    norm = (conv_tri(mag, opts.norm_rad) if opts.norm_rad > 0
            else np.zeros((0, 0), np.float32))
    sh = opts.shrink
    hc, wc = h // sh, w // sh
    n_extra = 0
    if extra is not None:
        extra = np.asarray(extra, np.float32)
        if extra.ndim == 2:
            extra = extra[..., None]
        if extra.shape[:2] != (h, w):
            raise WorkbenchError(f"extra channels must be {h}x{w}, got {extra.shape[:2]}")
        n_extra = extra.shape[2]
    if sh not in (1, 4):
        # OpenCV's 2x2 and 8x8 area paths sum in an order that depends on the number of
        # channels: aggregate the full (H, W, C) stack, as the toolbox's order defines
        if opts.norm_rad > 0:
            mag = mag / (norm + np.float32(opts.norm_const))
        hist = np.zeros(mag.shape + (opts.n_orients,), np.float32)
        np.put_along_axis(hist, bins.astype(np.intp)[..., None], mag[..., None], axis=2)
        parts = [luv, mag[..., None], hist] + ([extra] if n_extra else [])
        full = np.concatenate(parts, axis=2)
        return np.ascontiguousarray(aggregate(full, sh).transpose(2, 0, 1))
    # shrink 4 (the default) and 1: aggregate without building the full-resolution stack,
    # colour and extra channels with OpenCV's area resize, the magnitude and orientation
    # bins in one compiled pass with OpenCV's order of additions (equal bytes)
    out = np.empty((4 + opts.n_orients + n_extra, hc, wc), np.float32)
    out[:3] = aggregate(luv, sh).transpose(2, 0, 1)
    _aggregate_gradients(mag, norm, np.float32(opts.norm_const), bins, sh, opts.n_orients,
                         out[3:4 + opts.n_orients])
    if n_extra:
        out[4 + opts.n_orients:] = aggregate(np.ascontiguousarray(extra), sh).transpose(2, 0, 1)
    return out


def channel_names(options: ChannelOptions | None = None, n_extra: int = 0) -> list[str]:
    """Names of the channels in :func:`compute_channels` order."""
    opts = options or ChannelOptions()
    step = 180 / opts.n_orients
    names = ["L", "U", "V", "|grad|"]
    names += [f"orient {k * step:.0f}-{(k + 1) * step:.0f} deg" for k in range(opts.n_orients)]
    names += [f"prior {k}" for k in range(n_extra)]
    return names


def channel_types(options: ChannelOptions | None = None, n_extra: int = 0) -> np.ndarray:
    """Channel type per channel (0 colour, 1 magnitude, 2 orientation, 3 prior)."""
    opts = options or ChannelOptions()
    return np.array([0, 0, 0, 1] + [2] * opts.n_orients + [3] * n_extra, np.int64)
