"""Locally decorrelated channel features (LDCF) of Nam, Dollár and Han [1]_.

Neighbouring cells of an aggregated channel are strongly correlated, and the
orthogonal (axis-aligned) splits of depth-2 trees model correlated features
poorly. LDCF learns, for each channel ``c`` separately, the ``n_filter``
leading eigenvectors of the covariance of its ``w_filter x w_filter`` patches
over the positive training windows (``chnsCorrelation`` of ``acfTrain``), and
replaces the channel by its ``n_filter`` filter responses, downsampled by 2
(``imResample(C, .5)``): ``C`` channels at ``shrink`` become ``C * n_filter``
channels at ``2 * shrink``. The toolbox lowers the INRIA miss rate from 17.3 %
to 13.8 % and Caltech's from 44 % to 25 % this way [1]_.

Conventions (as ``acfTrain`` / ``acfDetect``, checked against the toolbox):

- filters are an ``(C, n_filter, w_filter, w_filter)`` float32 array, filter
  ``f`` of channel ``c`` at ``[c, f]``, eigenvalues decreasing with ``f``; each
  filter is a unit vector whose largest-magnitude entry is positive (the sign
  of an eigenvector is arbitrary; this makes training reproducible);
- a filter is applied by **correlation** (``cv2.filter2D``), ``'same'`` size
  with zeros outside the level. The toolbox flips its eigenvectors and applies
  ``conv2(..., 'same')``, which is the same correlation;
- output channel ``f * C + c`` is channel ``c`` filtered by ``filters[c, f]``
  (``repmat(C, [1 1 nFilter])`` of the toolbox);
- the downsampling is the 2 x 2 mean (``imResample(C, .5)``, bilinear, at even
  sizes); an odd last row or column is averaged with a copy of itself, so cell
  ``(r, q)`` of the output always covers cells ``2r..2r+1``, ``2q..2q+1``.

The covariance is estimated from the patches directly (all ``w x w`` patches
inside each window, minus the channel's mean over all windows); the toolbox
estimates the same stationary covariance from the windows' circular
auto-correlation (Wiener-Khinchin) and skips windows whose channel mean is
under 1/50. With few positives the two estimates agree to sampling noise.

References
----------
.. [1] W. Nam, P. Dollár, J. H. Han, "Local Decorrelation for Improved
   Pedestrian Detection", NIPS 2014.
.. [2] P. Dollár, R. Appel, S. Belongie, P. Perona, "Fast Feature Pyramids for
   Object Detection", IEEE TPAMI 36(8), 2014.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import cv2
import numpy as np
from numba import njit

from workbench.acf.pyramid import Pyramid
from workbench.errors import WorkbenchError

__all__ = ["patch_covariance", "ldcf_filters", "filters_from_covariance", "filter_channels",
           "decorrelate", "decorrelate_window", "context_cells", "check_filters",
           "variance_kept"]


def patch_covariance(windows: Sequence[np.ndarray], w_filter: int) -> np.ndarray:
    """Covariance of the ``w_filter x w_filter`` patches of each channel.

    Parameters
    ----------
    windows : sequence of (C, h_i, w_i) float ndarray
        Channels of the positive windows (sizes may differ; ``h_i, w_i >= w_filter``).
    w_filter : int, odd patch side in cells

    Returns
    -------
    (C, w_filter**2, w_filter**2) float64 ndarray
        Per channel, ``E[(p - mu)(p - mu)^T]`` over every patch ``p`` (flattened row
        by row) lying inside a window, ``mu`` the channel's mean over all windows.

    Examples
    --------
    >>> x = np.arange(9, dtype=np.float32).reshape(1, 3, 3)
    >>> patch_covariance([x], 1)[0].tolist()  # the variance of 0..8
    [[6.666666666666667]]
    """
    if len(windows) == 0:
        raise WorkbenchError("patch_covariance needs at least one window; the training set "
                             "has no positives to learn the LDCF filters from")
    w = int(w_filter)
    n_c = np.shape(windows[0])[0]
    for x in windows:
        if np.ndim(x) != 3 or x.shape[0] != n_c or min(x.shape[1:]) < w:
            raise WorkbenchError(f"windows must be (C, h, w) arrays with C = {n_c} and "
                                 f"h, w >= w_filter = {w}, got shape {np.shape(x)}")
    mu = (sum(np.asarray(x, np.float64).sum(axis=(1, 2)) for x in windows)
          / sum(x.shape[1] * x.shape[2] for x in windows))
    cov = np.zeros((n_c, w * w, w * w))
    n = 0
    for x in windows:
        d = np.asarray(x, np.float64) - mu[:, None, None]
        p = np.lib.stride_tricks.sliding_window_view(d, (w, w), axis=(1, 2))
        p = p.reshape(n_c, -1, w * w)  # (C, patches, w*w)
        cov += np.einsum("cpi,cpj->cij", p, p)
        n += p.shape[1]
    return cov / n


def ldcf_filters(windows: Sequence[np.ndarray], w_filter: int, n_filter: int) -> np.ndarray:
    """The decorrelating filters of each channel (``chnsCorrelation``).

    Parameters
    ----------
    windows : sequence of (C, h_i, w_i) float ndarray
        Channels of the positive training windows (at ``shrink``, smoothed, not filtered).
    w_filter : int, odd filter side in cells (``wFilter``, e.g. 5)
    n_filter : int in 1..w_filter**2 (``nFilter``, e.g. 4)

    Returns
    -------
    (C, n_filter, w_filter, w_filter) float32 ndarray
        Eigenvectors of each channel's :func:`patch_covariance`, largest eigenvalue
        first, reshaped row by row; the largest-magnitude entry of each is positive.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> wins = [rng.random((2, 8, 8)) for _ in range(4)]
    >>> f = ldcf_filters(wins, 3, 2)
    >>> f.shape, bool(np.allclose(np.einsum("ij,kj->ik", f[0].reshape(2, -1),
    ...                                     f[0].reshape(2, -1)), np.eye(2), atol=1e-6))
    ((2, 2, 3, 3), True)
    """
    check_filters((w_filter, n_filter))
    return filters_from_covariance(patch_covariance(windows, int(w_filter)), int(n_filter))


def filters_from_covariance(cov: np.ndarray, n_filter: int) -> np.ndarray:
    """The ``n_filter`` leading eigenvectors of each channel's patch covariance.

    Parameters
    ----------
    cov : (C, w**2, w**2) float ndarray (:func:`patch_covariance`)
    n_filter : int in 1..w**2

    Returns
    -------
    (C, n_filter, w, w) float32 ndarray, as :func:`ldcf_filters`
    """
    n_c, d, _ = cov.shape
    w = int(round(np.sqrt(d)))
    check_filters((w, n_filter))
    n_f = int(n_filter)
    out = np.empty((n_c, n_f, w, w), np.float32)
    for c, sig in enumerate(cov):
        vals, vecs = np.linalg.eigh((sig + sig.T) / 2)
        order = np.argsort(-vals, kind="stable")[:n_f]
        for f, k in enumerate(order):
            v = vecs[:, k]
            if v[np.argmax(np.abs(v))] < 0:
                v = -v
            out[c, f] = v.reshape(w, w)
    return out


def variance_kept(cov: np.ndarray, n_filter: int) -> np.ndarray:
    """Fraction of each channel's patch variance the ``n_filter`` leading filters keep.

    Parameters
    ----------
    cov : (C, w**2, w**2) float ndarray (:func:`patch_covariance`)
    n_filter : int

    Returns
    -------
    (C,) float ndarray, the sum of the ``n_filter`` largest eigenvalues over the trace

    Examples
    --------
    >>> variance_kept(np.diag([3.0, 1.0])[None], 1).tolist()
    [0.75]
    """
    vals = np.sort(np.linalg.eigvalsh(cov), axis=1)[:, ::-1]
    return vals[:, :n_filter].sum(axis=1) / np.maximum(vals.sum(axis=1), 1e-12)


def check_filters(filters: Sequence[int] | np.ndarray, n_channels: int | None = None
                  ) -> None:
    """Validate ``(w_filter, n_filter)`` or a learned ``(C, n_filter, w, w)`` filter array.

    Raises
    ------
    WorkbenchError
        A size that is not (odd w >= 1, n in 1..w**2), or an array of another shape.
    """
    arr = np.asarray(filters)
    if arr.ndim == 1:
        from workbench.acf.options import _check_filters

        _check_filters(tuple(arr.tolist()))
        return
    if (arr.ndim != 4 or arr.shape[2] != arr.shape[3] or arr.shape[2] % 2 == 0
            or not 1 <= arr.shape[1] <= arr.shape[2] ** 2
            or (n_channels is not None and arr.shape[0] != n_channels)):
        want = "C" if n_channels is None else str(n_channels)
        raise WorkbenchError(f"LDCF filters must be a ({want}, n_filter, w_filter, w_filter) "
                             f"array with w_filter odd, got shape {arr.shape}; re-train with "
                             f"AcfOptions(filters=(5, 4))")
    if not np.all(np.isfinite(arr)):
        raise WorkbenchError("LDCF filters contain NaN or infinite values; re-train the model")


def context_cells(w_filter: int) -> int:
    """Cells of context added on each side of a training crop before filtering.

    Even (so the 2 x 2 grid of the crop is the pyramid's) and larger than the
    filter's reach ``w_filter // 2``: the filtered window cells then see channel
    cells around the window, as in the pyramid, never the zeros outside the crop.

    Examples
    --------
    >>> [context_cells(w) for w in (1, 3, 5, 7)]
    [2, 2, 4, 4]
    """
    return 2 * int(np.ceil((int(w_filter) // 2 + 1) / 2))


def filter_channels(chns: np.ndarray, filters: np.ndarray) -> np.ndarray:
    """Filter every channel with its LDCF filters and downsample by 2.

    Parameters
    ----------
    chns : (C, h, w) float32 ndarray, channels at ``shrink`` (a pyramid level or a crop)
    filters : (C, n_filter, w_filter, w_filter) float32 ndarray (:func:`ldcf_filters`)

    Returns
    -------
    (C * n_filter, ceil(h / 2), ceil(w / 2)) float32 ndarray
        Channel ``f * C + c`` = the 2 x 2 mean of ``chns[c]`` correlated with
        ``filters[c, f]`` (zeros outside, ``'same'`` size).

    Examples
    --------
    >>> one = np.ones((1, 1, 1, 1), np.float32)  # the identity filter: a 2 x 2 mean
    >>> filter_channels(np.arange(16, dtype=np.float32).reshape(1, 4, 4), one)[0].tolist()
    [[2.5, 4.5], [10.5, 12.5]]
    """
    n_c, h, w = chns.shape
    n_f = filters.shape[1]
    out = np.empty((n_f * n_c, (h + 1) // 2, (w + 1) // 2), np.float32)
    for c in range(n_c):
        src = np.ascontiguousarray(chns[c], np.float32)
        for f in range(n_f):
            r = cv2.filter2D(src, cv2.CV_32F, filters[c, f], borderType=cv2.BORDER_CONSTANT)
            _half_into(r, out[f * n_c + c])
    return out


@njit(cache=True, nogil=True)
def _half_into(src, dst):  # pragma: no cover - compiled
    """``dst`` = 2 x 2 means of ``src`` (an odd last row / column counts twice)."""
    h, w = src.shape
    q = np.float32(0.25)
    for y in range(dst.shape[0]):
        y0 = 2 * y
        y1 = min(y0 + 1, h - 1)
        for x in range(dst.shape[1]):
            x0 = 2 * x
            x1 = min(x0 + 1, w - 1)
            dst[y, x] = ((src[y0, x0] + src[y0, x1]) + (src[y1, x0] + src[y1, x1])) * q


def decorrelate(pyr: Pyramid, filters: np.ndarray) -> Pyramid:
    """The LDCF pyramid: every level filtered and downsampled (``acfDetect`` with filters).

    Parameters
    ----------
    pyr : Pyramid at ``shrink``, padded by an even number of cells
    filters : (C, n_filter, w_filter, w_filter) float32 ndarray

    Returns
    -------
    Pyramid with levels (C * n_filter, ceil(h_i / 2), ceil(w_i / 2)), ``shrink`` doubled
    and ``pad`` halved; scales, exactness and image size unchanged.

    Examples
    --------
    >>> from workbench.acf.pyramid import chns_pyramid
    >>> img = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    >>> p = chns_pyramid(img, min_ds=(32, 32), pad=(8, 8))
    >>> q = decorrelate(p, np.ones((10, 1, 1, 1), np.float32))
    >>> p.data[0].shape, q.data[0].shape, (p.shrink, p.pad), (q.shrink, q.pad)
    ((10, 28, 36), (10, 14, 18), (4, (2, 2)), (8, (1, 1)))
    """
    check_filters(filters, n_channels=pyr.data[0].shape[0] if pyr.data else None)
    if pyr.pad[0] % 2 or pyr.pad[1] % 2:
        raise WorkbenchError(f"an LDCF pyramid needs an even padding in cells, got {pyr.pad}; "
                             f"pad by a multiple of 2 * shrink pixels")
    f = np.ascontiguousarray(filters, np.float32)
    return replace(pyr, data=[filter_channels(d, f) for d in pyr.data], shrink=2 * pyr.shrink,
                   pad=(pyr.pad[0] // 2, pyr.pad[1] // 2))


def decorrelate_window(chns: np.ndarray, filters: np.ndarray, context: int) -> np.ndarray:
    """LDCF channels of a training crop with ``context`` cells around its window.

    Parameters
    ----------
    chns : (C, h + 2 context, w + 2 context) float32 ndarray, ``h``, ``w`` even
    filters : (C, n_filter, w_filter, w_filter) float32 ndarray
    context : int, even, >= ``w_filter // 2`` (:func:`context_cells`)

    Returns
    -------
    (C * n_filter, h / 2, w / 2) float32 ndarray: the window's cells of
    :func:`filter_channels` of the whole crop, as a window of :func:`decorrelate`
    of a pyramid holding the same channels.
    """
    m = int(context)
    _, hh, ww = chns.shape
    if m % 2 or m < filters.shape[-1] // 2 or (hh - 2 * m) % 2 or (ww - 2 * m) % 2:
        raise WorkbenchError(f"decorrelate_window needs an even context >= w_filter // 2 and an "
                             f"even window, got context {m} and channels {chns.shape}")
    out = filter_channels(chns, filters)
    k = m // 2
    return np.ascontiguousarray(out[:, k: k + (hh - 2 * m) // 2, k: k + (ww - 2 * m) // 2])
