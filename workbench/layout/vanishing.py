"""Manhattan vanishing points from line segments, with the focal length.

Three mutually orthogonal scene directions (vertical first) are found by a
RANSAC search over minimal sets: two segments fix one direction ``d1`` (the
intersection of their interpretation planes), a third segment fixes ``d2``
orthogonal to ``d1``, and ``d3 = d1 x d2`` (the 2-line + 1-line minimal solver
of Lu et al. 2017 with the 1-line step taken from a segment instead of a polar
grid). Hypotheses are scored by the length of segments whose image direction
points at one of the three image vanishing points (within ``angle_thr_deg``),
which works the same for vanishing points at infinity (homogeneous ``w = 0``).
When the focal length is unknown, each minimal set is tried with several focal
hypotheses, then the best triplet is refined (weighted least squares per
direction, re-orthogonalised by SVD) over a finer focal grid.

Camera frame: x right, y down, z forward; pixels ``p ~ K d`` with
``K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]`` and the principal point at the image
centre unless given.

References
----------
V. Hedau, D. Hoiem, D. Forsyth, "Recovering the spatial layout of cluttered
rooms", ICCV 2009 (voting + orthogonality, the baseline this replaces).
X. Lu, J. Yao, H. Li, Y. Liu, "2-Line Exhaustive Searching for Real-Time
Vanishing Point Estimation in Manhattan World", WACV 2017.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import WorkbenchError

__all__ = [
    "VanishingOptions",
    "VanishingPoints",
    "estimate_vanishing_points",
    "segment_vp_sines",
    "directions_to_image",
]


@dataclass(frozen=True)
class VanishingOptions:
    """Options of :func:`estimate_vanishing_points`.

    Attributes
    ----------
    angle_thr_deg : float
        A segment supports a vanishing point when the angle between the segment
        and the line from its midpoint to the point is below this. Default 2.5.
    n_hypotheses : int
        Random minimal sets (triples of segments) per focal hypothesis. Default 600.
    focal_factors : tuple of float
        Focal hypotheses as multiples of the longer image side when the focal is
        unknown. Default (0.6, 0.8, 1.0, 1.25, 1.6).
    refine_steps : int
        Rounds of weighted least-squares refinement of a triplet. Default 3.
    n_refine : int
        The best ``n_refine`` hypotheses are refined; the best refined one wins.
        Default 8.
    min_segments : int
        Fewer segments than this -> not found. Default 8.
    focal_range : (float, float)
        Plausible focal lengths as multiples of the longer image side when the
        focal is unknown (0.5-2.0: a 35 mm-equivalent lens of 18-72 mm);
        hypotheses and refinements outside are rejected. Default (0.5, 2.0);
        (0.3, 4.0) before, when wrong triplets with focals far outside it won on
        Hedau images (5-fold CV pixel error 18.2 % -> 16.9 %, docs/layout.md).
    max_tilt_deg : float
        Largest angle between the vertical direction and the camera's y axis
        (the camera's pitch / roll away from upright); triplets tilted more are
        rejected. Default 90 (no limit).
    rng : int
        Seed of the hypothesis sampler (results are deterministic). Default 0.
    """

    angle_thr_deg: float = 2.5
    n_hypotheses: int = 600
    focal_factors: tuple[float, ...] = (0.6, 0.8, 1.0, 1.25, 1.6)
    refine_steps: int = 3
    n_refine: int = 8
    min_segments: int = 8
    focal_range: tuple[float, float] = (0.5, 2.0)
    max_tilt_deg: float = 90.0
    rng: int = 0


@dataclass
class VanishingPoints:
    """A Manhattan triplet.

    Attributes
    ----------
    found : bool
        False when there were too few segments or no consistent triplet.
    reason : str
        Why not found (empty when found).
    directions : (3, 3) float64 ndarray
        Rows are unit directions in the camera frame (x right, y down, z
        forward): vertical (oriented down, +y), lateral (the horizontal one
        farther from the image centre, +x) and depth (nearest the centre, +z).
    vp_image : (3, 3) float64 ndarray
        Rows are the homogeneous image points ``K d`` in pixels, scaled to
        ``w = 1`` when finite, unit norm with ``w = 0`` at infinity.
    focal : float
        Focal length in pixels.
    principal_point : (2,) float64 ndarray
        ``(cx, cy)`` in pixels.
    membership : (N,) int ndarray
        Index 0..2 of the direction each segment supports, -1 for none.
    score : float
        Supported segment length over total segment length, in [0, 1].
    """

    found: bool
    reason: str
    directions: np.ndarray
    vp_image: np.ndarray
    focal: float
    principal_point: np.ndarray
    membership: np.ndarray
    score: float

    @property
    def horizon(self) -> np.ndarray:
        """(3,) homogeneous image line through the two horizontal vanishing points."""
        line = np.cross(self.vp_image[1], self.vp_image[2])
        return line / (np.linalg.norm(line[:2]) + 1e-300)


def _normalise(v: np.ndarray, axis: int = -1) -> np.ndarray:
    return v / (np.linalg.norm(v, axis=axis, keepdims=True) + 1e-300)


def directions_to_image(directions: np.ndarray, focal: float, pp: np.ndarray) -> np.ndarray:
    """Project camera-frame directions to homogeneous image points.

    Parameters
    ----------
    directions : (..., 3) ndarray
        Directions (x right, y down, z forward).
    focal : float or ndarray
        Focal length in pixels (broadcast against ``directions[..., 0]``).
    pp : (2,) ndarray
        Principal point ``(cx, cy)`` in pixels.

    Returns
    -------
    (..., 3) ndarray
        ``K d``: homogeneous pixels, ``w = 0`` for directions parallel to the image.

    Examples
    --------
    >>> directions_to_image(np.array([0.0, 0.0, 1.0]), 500.0, np.array([320.0, 240.0]))
    array([320., 240.,   1.])
    """
    d = np.asarray(directions, dtype=np.float64)
    out = np.empty_like(d)
    focal = np.asarray(focal, dtype=np.float64)
    out[..., 0] = focal * d[..., 0] + pp[0] * d[..., 2]
    out[..., 1] = focal * d[..., 1] + pp[1] * d[..., 2]
    out[..., 2] = d[..., 2]
    return out


def segment_vp_sines(segments: np.ndarray, vp_image: np.ndarray) -> np.ndarray:
    """Sine of the angle between each segment and the line to each vanishing point.

    Parameters
    ----------
    segments : (N, 4) ndarray
        ``(x0, y0, x1, y1)`` pixels.
    vp_image : (..., 3) ndarray
        Homogeneous image points (finite or at infinity).

    Returns
    -------
    (..., N) ndarray
        ``|sin|`` in [0, 1]; 1 where the point coincides with the midpoint.

    Examples
    --------
    >>> seg = np.array([[0.0, 0.0, 10.0, 0.0]])
    >>> segment_vp_sines(seg, np.array([1.0, 0.0, 0.0]))  # horizontal VP at infinity
    array([0.])
    """
    s = np.asarray(segments, dtype=np.float64)
    v = np.asarray(vp_image, dtype=np.float64)
    mid = 0.5 * (s[:, 0:2] + s[:, 2:4])
    sd = _normalise(s[:, 2:4] - s[:, 0:2])
    vx = v[..., 0, None] - mid[:, 0] * v[..., 2, None]
    vy = v[..., 1, None] - mid[:, 1] * v[..., 2, None]
    norm = np.hypot(vx, vy)
    cross = np.abs(sd[:, 0] * vy - sd[:, 1] * vx)
    return np.where(norm > 1e-12, cross / np.maximum(norm, 1e-300), 1.0)


def _normals(segments: np.ndarray, focal: float, pp: np.ndarray) -> np.ndarray:
    p0 = np.column_stack([(segments[:, 0] - pp[0]) / focal, (segments[:, 1] - pp[1]) / focal,
                          np.ones(len(segments))])
    p1 = np.column_stack([(segments[:, 2] - pp[0]) / focal, (segments[:, 3] - pp[1]) / focal,
                          np.ones(len(segments))])
    return _normalise(np.cross(p0, p1))


def _support(sines: np.ndarray, lengths: np.ndarray, thr: float) -> np.ndarray:
    """Soft support (..., 3, N) sines -> (...,) score with a truncated quadratic."""
    g = np.clip(1.0 - (sines / thr) ** 2, 0.0, None)
    return (g.max(axis=-2) * lengths).sum(axis=-1)


def _orthogonalise(d: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(d)
    return u @ vt


def _refine(d, segments, lengths, focal, pp, thr, steps):
    n = _normals(segments, focal, pp)
    for _ in range(steps):
        sines = segment_vp_sines(segments, directions_to_image(d, focal, pp))
        member = np.where(sines.min(axis=0) < thr, sines.argmin(axis=0), -1)
        new = d.copy()
        for k in range(3):
            sel = member == k
            if sel.sum() >= 2:
                m = (n[sel] * lengths[sel, None]).T @ n[sel]
                w, vecs = np.linalg.eigh(m)
                cand = vecs[:, 0]
                new[k] = cand if cand @ d[k] >= 0 else -cand
        d = _orthogonalise(new)
    sines = segment_vp_sines(segments, directions_to_image(d, focal, pp))
    return d, float(_support(sines, lengths, thr))


def _hypothesis_support(segments: np.ndarray, hv: np.ndarray, lengths: np.ndarray,
                        thr: float) -> np.ndarray:
    """``_support(segment_vp_sines(segments, hv), lengths, thr)`` for (H, 3, 3) ``hv``.

    Fused in a numba kernel (no (H, 3, N) temporaries); the same values bit for bit.
    """
    from workbench.layout._kernels import support_terms_kernel

    s = np.asarray(segments, dtype=np.float64)
    mid = np.ascontiguousarray(0.5 * (s[:, 0:2] + s[:, 2:4]))
    sd = np.ascontiguousarray(_normalise(s[:, 2:4] - s[:, 0:2]))
    terms = support_terms_kernel(mid, sd, np.ascontiguousarray(hv, dtype=np.float64),
                                 np.ascontiguousarray(lengths, dtype=np.float64), float(thr))
    return terms.sum(axis=-1)


def _order(d: np.ndarray) -> np.ndarray:
    d = d.copy()
    vert = int(np.argmax(np.abs(d[:, 1])))
    rest = [k for k in range(3) if k != vert]
    depth = rest[int(np.argmax(np.abs(d[rest, 2])))]
    lat = rest[0] if rest[1] == depth else rest[1]
    out = np.stack([d[vert], d[lat], d[depth]])
    for k, axis in enumerate((1, 0, 2)):
        if out[k, axis] < 0:
            out[k] = -out[k]
    return out


def _homogeneous_rows(v: np.ndarray) -> np.ndarray:
    out = v.copy()
    for k in range(3):
        scale = np.abs(out[k]).max()
        if abs(out[k, 2]) > 1e-9 * scale:
            out[k] = out[k] / out[k, 2]
        else:
            out[k] = out[k] / np.linalg.norm(out[k])
            out[k, 2] = 0.0
    return out


def estimate_vanishing_points(
    segments: np.ndarray,
    image_shape: tuple[int, int],
    *,
    focal: float | None = None,
    principal_point: tuple[float, float] | None = None,
    options: VanishingOptions | None = None,
) -> VanishingPoints:
    """Estimate the Manhattan vanishing points (vertical first) and the focal length.

    Parameters
    ----------
    segments : (N, 4) ndarray
        ``(x0, y0, x1, y1)`` in pixels.
    image_shape : (int, int)
        ``(H, W)`` of the image.
    focal : float, optional
        Known focal length in pixels; estimated when None.
    principal_point : (float, float), optional
        ``(cx, cy)`` pixels; the image centre when None.
    options : VanishingOptions, optional
        Search options.

    Returns
    -------
    VanishingPoints
        ``found=False`` with a reason when there is too little line evidence.

    Examples
    --------
    Segments towards three orthogonal directions of a camera with f = 300:

    >>> f, pp = 300.0, np.array([160.0, 120.0])
    >>> rng = np.random.default_rng(0)
    >>> c, s = np.cos(0.5), np.sin(0.5)
    >>> ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    >>> d_true = ry @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    >>> segs = []
    >>> for k in range(3):
    ...     for _ in range(10):
    ...         x = rng.uniform([-1, -1, 2], [1, 1, 4])
    ...         a, b = x, x + 0.3 * d_true[k]
    ...         pa, pb = f * a[:2] / a[2] + pp, f * b[:2] / b[2] + pp
    ...         segs.append([*pa, *pb])
    >>> vp = estimate_vanishing_points(np.array(segs), (240, 320))
    >>> bool(vp.found), round(vp.focal / 10) * 10
    (True, 300)
    """
    opts = options or VanishingOptions()
    segs = np.asarray(segments, dtype=np.float64).reshape(-1, 4) if np.size(segments) else \
        np.zeros((0, 4))
    if segs.ndim != 2 or segs.shape[1] != 4 or not np.all(np.isfinite(segs)):
        raise WorkbenchError(f"segments must be a finite (N, 4) array, got shape {segs.shape}")
    h, w = int(image_shape[0]), int(image_shape[1])
    if h <= 0 or w <= 0:
        raise WorkbenchError(f"image_shape must be positive (H, W), got {image_shape}")
    if focal is not None and not (np.isfinite(focal) and focal > 0):
        raise WorkbenchError(f"focal must be a positive number of pixels, got {focal}")
    f_lo, f_hi = (float(v) for v in opts.focal_range)
    if not 0.0 < f_lo < f_hi:
        raise WorkbenchError(f"focal_range must be (low, high) with 0 < low < high, got "
                             f"{opts.focal_range}")
    if not 0.0 < opts.max_tilt_deg <= 90.0:
        raise WorkbenchError(f"max_tilt_deg must be in (0, 90], got {opts.max_tilt_deg}")
    pp = np.array(principal_point if principal_point is not None else (w / 2.0, h / 2.0), float)
    f0 = float(focal) if focal is not None else float(max(h, w))
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    keep = lengths > 1e-6
    segs, lengths = segs[keep], lengths[keep]
    n_seg = len(segs)
    empty = VanishingPoints(False, "", np.eye(3), _homogeneous_rows(
        directions_to_image(np.eye(3)[[1, 0, 2]], f0, pp)), f0, pp,
        np.full(len(keep), -1), 0.0)
    if n_seg < opts.min_segments:
        empty.reason = f"only {n_seg} line segments (need {opts.min_segments}); no usable lines"
        return empty
    thr = np.sin(np.deg2rad(opts.angle_thr_deg))
    rng = np.random.default_rng(opts.rng)
    p = lengths / lengths.sum()
    focals = [f0] if focal is not None else [
        f * max(h, w) for f in opts.focal_factors if f_lo <= f <= f_hi] or [
        float(np.clip(1.0, f_lo, f_hi)) * max(h, w)]
    hyp_v, hyp_f, hyp_t = [], [], []
    for fh in focals:  # 3-segment minimal sets at fixed focal hypotheses
        n = _normals(segs, fh, pp)
        idx = rng.choice(n_seg, size=(opts.n_hypotheses, 3), p=p)
        d1 = np.cross(n[idx[:, 0]], n[idx[:, 1]])
        ok = np.linalg.norm(d1, axis=1) > 1e-6
        d1 = _normalise(d1)
        d2 = np.cross(d1, n[idx[:, 2]])
        ok &= np.linalg.norm(d2, axis=1) > 1e-6
        d2 = _normalise(d2)
        dirs = np.stack([d1, d2, np.cross(d1, d2)], axis=1)[ok]
        hyp_v.append(directions_to_image(dirs, fh, pp))
        hyp_f.append(np.full(len(dirs), fh))
        hyp_t.append(np.abs(dirs[..., 1]).max(axis=1))
    if focal is None:  # 4-segment minimal sets: two VPs, the focal from their orthogonality
        hl = np.cross(np.column_stack([segs[:, 0:2], np.ones(n_seg)]),
                      np.column_stack([segs[:, 2:4], np.ones(n_seg)]))
        idx = rng.choice(n_seg, size=(4 * opts.n_hypotheses, 4), p=p)
        v1 = np.cross(hl[idx[:, 0]], hl[idx[:, 1]])
        v2 = np.cross(hl[idx[:, 2]], hl[idx[:, 3]])
        w1, w2 = v1[:, 2], v2[:, 2]
        ok = (np.abs(w1) > 1e-9 * np.abs(v1).max(1)) & (np.abs(w2) > 1e-9 * np.abs(v2).max(1))
        with np.errstate(divide="ignore", invalid="ignore"):
            a = v1[:, :2] / w1[:, None] - pp
            b = v2[:, :2] / w2[:, None] - pp
            f2 = -(a * b).sum(1)
            fa = np.sqrt(np.where(f2 > 0, f2, np.nan))
        side = max(h, w)
        ok &= np.isfinite(fa) & (fa > f_lo * side) & (fa < f_hi * side)
        fa, a, b = fa[ok], a[ok], b[ok]
        d1 = _normalise(np.column_stack([a, fa]))
        d2 = _normalise(np.column_stack([b, fa]))
        d3 = np.cross(d1, d2)
        dirs = np.stack([d1, d2, d3], axis=1)
        hyp_v.append(directions_to_image(dirs, fa[:, None], pp))
        hyp_f.append(fa)
        hyp_t.append(np.abs(dirs[..., 1]).max(axis=1))
    hv = np.concatenate(hyp_v)
    hf = np.concatenate(hyp_f)
    if len(hv) == 0:
        empty.reason = "line segments are degenerate (all collinear); no Manhattan triplet"
        return empty
    scores = _hypothesis_support(segs, hv, lengths, thr)
    # the vertical is the direction nearest the image's y axis: |d_y| >= cos(max tilt)
    cos_tilt = np.cos(np.deg2rad(opts.max_tilt_deg)) - 1e-12
    upright = np.concatenate(hyp_t) >= cos_tilt
    scores = np.where(upright, scores, -np.inf)
    if not upright.any():
        empty.reason = (f"no Manhattan triplet with the vertical within {opts.max_tilt_deg} "
                        "degrees of the image's vertical")
        return empty
    best = (-np.inf, None, None)
    for i in np.argsort(-scores)[: opts.n_refine]:  # refine the best few, keep the best
        if not np.isfinite(scores[i]):
            break
        fb = float(hf[i])
        vb = hv[i]
        d0 = _orthogonalise(_normalise(np.column_stack([
            (vb[:, 0] - pp[0] * vb[:, 2]) / fb, (vb[:, 1] - pp[1] * vb[:, 2]) / fb, vb[:, 2]])))
        d0, s0 = _refine(d0, segs, lengths, fb, pp, thr, opts.refine_steps)
        if s0 > best[0] and np.abs(d0[:, 1]).max() >= cos_tilt:
            best = (s0, d0, fb)
    score, d, fbest = best
    if d is None:
        empty.reason = (f"no Manhattan triplet with the vertical within {opts.max_tilt_deg} "
                        "degrees of the image's vertical")
        return empty
    if focal is None:
        v_img = directions_to_image(d, fbest, pp)
        for fh in fbest * np.geomspace(0.8, 1.25, 9):
            if not f_lo * max(h, w) <= fh <= f_hi * max(h, w):
                continue
            dh = _orthogonalise(_normalise(np.column_stack([
                (v_img[:, 0] - pp[0] * v_img[:, 2]) / fh,
                (v_img[:, 1] - pp[1] * v_img[:, 2]) / fh, v_img[:, 2]])))
            dh, sh = _refine(dh, segs, lengths, fh, pp, thr, opts.refine_steps)
            if np.abs(dh[:, 1]).max() < cos_tilt:
                continue
            # a faint prior towards the default focal breaks ties when it is unobservable
            sh *= 1.0 - 1e-3 * abs(np.log(fh / f0))
            if sh > score * (1.0 - 1e-3 * abs(np.log(fbest / f0))):
                d, score, fbest = dh, sh, float(fh)
    d = _order(d)
    vimg = _homogeneous_rows(directions_to_image(d, fbest, pp))
    sines = segment_vp_sines(segs, vimg)
    member_kept = np.where(sines.min(axis=0) < thr, sines.argmin(axis=0), -1)
    membership = np.full(len(keep), -1)
    membership[np.flatnonzero(keep)] = member_kept
    frac = float(lengths[member_kept >= 0].sum() / lengths.sum())
    counts = np.bincount(member_kept[member_kept >= 0], minlength=3)
    # two supported directions fix the third by orthogonality
    found = bool((counts >= 2).sum() >= 2)
    reason = "" if found else (
        f"segments support too few directions (per VP: {counts.tolist()}); not a Manhattan scene")
    return VanishingPoints(found, reason, d, vimg, float(fbest), pp, membership, frac)
