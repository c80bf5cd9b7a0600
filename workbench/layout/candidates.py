"""Box-layout candidates: rays from two vanishing points (Hedau et al. 2009).

Knowing the box orientation, the image of the room box is fixed by its middle
(far) wall ``abcd`` (thesis 4.2.4.1.2): ``ab`` and ``cd`` are collinear with the
lateral vanishing point ``vp2``, ``ad`` and ``bc`` with the vertical one
``vp1``, and the depth vanishing point ``vp3`` lies inside ``abcd``. Candidates
are made from pairs of rays from ``vp1`` and pairs from ``vp2`` on either side
of ``vp3``; the other faces are bounded by the rays from ``vp3`` through the
corners. A dummy ray that does not cross the image stands for a face that is not
visible, so a candidate shows 1 to 5 faces.

Rays are parametrised by where they cross the image row (for ``vp1``) or column
(for ``vp2``) through ``vp3``: ``t < 0`` left/up of ``vp3``, ``t > 0`` right/down.
Corners ``a, b, c, d`` are top-left, top-right, bottom-right, bottom-left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.annotation import FACE_CODES

__all__ = [
    "CandidateOptions",
    "Candidates",
    "generate_candidates",
    "ray_offsets",
    "label_grid",
    "box_lines",
    "face_polygons",
    "SWAP_ROLES",
    "family_vp",
    "generate_candidate_families",
]

#: Row order of ``vp_image`` with the lateral and depth vanishing points' roles swapped.
SWAP_ROLES: tuple[int, int, int] = (0, 2, 1)


@dataclass(frozen=True)
class CandidateOptions:
    """Options of :func:`generate_candidates`.

    Attributes
    ----------
    n_rays : int
        Rays per side of ``vp3`` per vanishing point (Hedau: 10 per VP), plus one
        dummy ray per side. Default 7 (8**4 = 4096 candidates).
    dummy_margin : float
        Dummy rays cross the sampling line this fraction of the image size beyond
        the image. Default 0.5.
    swap_roles : bool
        Also generate the box family with the two horizontal vanishing points'
        roles swapped (the far wall faces the other horizontal direction) when
        both are finite; the scorer ranks the two families together
        (:func:`generate_candidate_families`). Which horizontal point is the
        depth one is ambiguous when the camera looks into a corner; a wrong
        choice makes every candidate name the walls wrongly. Default False:
        measured worse on Hedau (5-fold CV 17.49 % against 16.94 %, docs/layout.md).
    """

    n_rays: int = 7
    dummy_margin: float = 0.5
    swap_roles: bool = False


@dataclass
class Candidates:
    """Box hypotheses sharing one set of vanishing points.

    Attributes
    ----------
    params : (C, 4) float64 ndarray
        Ray offsets ``(t_left, t_right, t_top, t_bottom)`` in pixels along the
        sampling lines through ``vp3``.
    corners : (C, 4, 2) float64 ndarray
        Middle-wall corners ``a, b, c, d`` (TL, TR, BR, BL) in pixels; may lie
        outside the image.
    vp_image : (3, 3) float64 ndarray
        Homogeneous vertical, lateral and depth vanishing points.
    family : (C,) int8 ndarray or None
        Per candidate 0 (the roles of ``vp_image``) or 1 (lateral and depth
        swapped: its boxes live in ``family_vp(vp_image, 1)``); None means all 0.
    """

    params: np.ndarray
    corners: np.ndarray
    vp_image: np.ndarray
    family: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.params.shape[0])

    def families(self) -> np.ndarray:
        """(C,) int8 family of every candidate (zeros when there is one family)."""
        if self.family is None:
            return np.zeros(len(self), np.int8)
        return self.family

    def vp_of(self, index: int) -> np.ndarray:
        """(3, 3) vanishing points (vertical, lateral, depth) of candidate ``index``."""
        return family_vp(self.vp_image, int(self.families()[index]))


def family_vp(vp_image: np.ndarray, family: int) -> np.ndarray:
    """Vanishing points of a candidate family: 0 as given, 1 lateral and depth swapped.

    Examples
    --------
    >>> vp = np.array([[0., 1., 0.], [900., 40., 1.], [50., 40., 1.]])
    >>> family_vp(vp, 1)[2].tolist()
    [900.0, 40.0, 1.0]
    """
    vp_image = np.asarray(vp_image, float)
    return vp_image[list(SWAP_ROLES)] if family else vp_image


def _range_on_line(v, e, u, width, height):
    """Offsets t where rays from v through the image corners cross the line e + t u."""
    pts = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    ts = []
    for p in pts:
        line = np.cross(v, p)
        den = line[0] * u[0] + line[1] * u[1]
        if abs(den) < 1e-12 * (np.abs(line[:2]).max() + 1e-300):
            continue
        ts.append(-(line @ np.array([e[0], e[1], 1.0])) / den)
    if not ts:
        return None
    return float(min(ts)), float(max(ts))


def ray_offsets(v: np.ndarray, e: np.ndarray, u: np.ndarray, width: int, height: int,
                *, n_rays: int = 7, dummy_margin: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Sample ray offsets on each side of the depth point along a sampling line.

    Parameters
    ----------
    v : (3,) ndarray
        Homogeneous vanishing point the rays come from.
    e : (2,) ndarray
        The depth vanishing point ``vp3`` in pixels (finite).
    u : (2,) ndarray
        Unit direction of the sampling line through ``e``.
    width, height : int
        Image size in pixels.
    n_rays, dummy_margin
        As in :class:`CandidateOptions`.

    Returns
    -------
    neg, pos : 1-D ndarrays
        Offsets ``t < 0`` and ``t > 0`` (each with one dummy ray outside the image
        first/last), sorted.

    Examples
    --------
    Vertical rays from a point at infinity, sampled on the row through (50, 40):

    >>> neg, pos = ray_offsets(np.array([0., 1., 0.]), np.array([50., 40.]),
    ...                        np.array([1., 0.]), 100, 80, n_rays=1)
    >>> neg.tolist(), pos.tolist()
    ([-100.0, -25.0], [25.0, 100.0])
    """
    rng_ = _range_on_line(v, e, u, width, height)
    size = float(max(width, height))
    lo, hi = rng_ if rng_ is not None else (-size, size)
    margin = dummy_margin * size
    neg = [min(lo, 0.0) - margin]
    pos = [max(hi, 0.0) + margin]
    if lo < 0:
        neg += list(np.linspace(lo, 0.0, n_rays + 2)[1:-1])
    if hi > 0:
        pos += list(np.linspace(0.0, hi, n_rays + 2)[1:-1])
    return np.sort(np.array(neg)), np.sort(np.array(pos))


def _depth_point(vp_image: np.ndarray) -> np.ndarray:
    e = vp_image[2]
    if abs(e[2]) < 1e-12:
        raise ValueError("depth vanishing point at infinity")
    return e[:2] / e[2]


def box_lines(vp_image: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Homogeneous lines of the middle-wall edges.

    Parameters
    ----------
    vp_image : (3, 3) ndarray
        Vertical, lateral, depth vanishing points (homogeneous rows).
    params : (C, 4) ndarray
        ``(t_left, t_right, t_top, t_bottom)``.

    Returns
    -------
    (C, 4, 3) ndarray
        Lines left, right (through ``vp1``), top, bottom (through ``vp2``).
    """
    e = _depth_point(vp_image)
    params = np.asarray(params, float)
    c = len(params)
    pts = np.ones((c, 4, 3))
    pts[:, 0, 0] = e[0] + params[:, 0]
    pts[:, 1, 0] = e[0] + params[:, 1]
    pts[:, 0:2, 1] = e[1]
    pts[:, 2:4, 0] = e[0]
    pts[:, 2, 1] = e[1] + params[:, 2]
    pts[:, 3, 1] = e[1] + params[:, 3]
    lines = np.empty_like(pts)
    lines[:, 0:2] = np.cross(vp_image[0], pts[:, 0:2])
    lines[:, 2:4] = np.cross(vp_image[1], pts[:, 2:4])
    return lines / np.linalg.norm(lines[..., :2], axis=-1, keepdims=True)


def _corners(lines: np.ndarray) -> np.ndarray:
    left, right, top, bottom = (lines[:, k] for k in range(4))
    pts = np.stack([np.cross(left, top), np.cross(right, top),
                    np.cross(right, bottom), np.cross(left, bottom)], axis=1)
    w = pts[..., 2:3]
    w = np.where(np.abs(w) < 1e-12, 1e-12, w)
    return pts[..., :2] / w


def generate_candidates(vp_image: np.ndarray, width: int, height: int, *,
                        options: CandidateOptions | None = None) -> Candidates:
    """All box candidates for one set of vanishing points.

    Parameters
    ----------
    vp_image : (3, 3) ndarray
        Homogeneous vertical, lateral and depth vanishing points (pixels); the
        depth point must be finite.
    width, height : int
        Image size in pixels.
    options : CandidateOptions, optional

    Returns
    -------
    Candidates
        ``(n_rays + 1) ** 4`` candidates when ``vp3`` is inside the image.

    Examples
    --------
    >>> vp = np.array([[0., 1., 0.], [1., 0., 0.], [50., 40., 1.]])
    >>> cands = generate_candidates(vp, 100, 80, options=CandidateOptions(n_rays=2))
    >>> len(cands)
    81
    """
    opts = options or CandidateOptions()
    vp_image = np.asarray(vp_image, float)
    e = _depth_point(vp_image)
    kw = dict(n_rays=opts.n_rays, dummy_margin=opts.dummy_margin)
    l_neg, l_pos = ray_offsets(vp_image[0], e, np.array([1.0, 0.0]), width, height, **kw)
    t_neg, t_pos = ray_offsets(vp_image[1], e, np.array([0.0, 1.0]), width, height, **kw)
    grid = np.stack(np.meshgrid(l_neg, l_pos, t_neg, t_pos, indexing="ij"), -1).reshape(-1, 4)
    corners = _corners(box_lines(vp_image, grid))
    return Candidates(params=grid, corners=corners, vp_image=vp_image)


def generate_candidate_families(vp_image: np.ndarray, width: int, height: int, *,
                                options: CandidateOptions | None = None) -> Candidates:
    """Candidates of both horizontal role assignments (``options.swap_roles``).

    Family 0 is :func:`generate_candidates` of ``vp_image``; family 1 (only when
    ``swap_roles`` is set and the lateral vanishing point is finite) that of
    ``family_vp(vp_image, 1)``. ``params`` of a family-1 candidate are ray
    offsets in the swapped frame.

    Examples
    --------
    >>> vp = np.array([[0., 1., 0.], [300., 40., 1.], [50., 40., 1.]])
    >>> c = generate_candidate_families(vp, 100, 80, options=CandidateOptions(
    ...     n_rays=2, swap_roles=True))
    >>> len(c), np.bincount(c.families()).tolist()  # swapped: vp3 right of the image
    (108, [81, 27])
    """
    opts = options or CandidateOptions()
    vp_image = np.asarray(vp_image, float)
    first = generate_candidates(vp_image, width, height, options=opts)
    lat = vp_image[1]
    if not opts.swap_roles or abs(lat[2]) < 1e-9 * max(np.abs(lat).max(), 1e-300):
        return Candidates(first.params, first.corners, vp_image, np.zeros(len(first), np.int8))
    second = generate_candidates(family_vp(vp_image, 1), width, height, options=opts)
    return Candidates(np.concatenate([first.params, second.params]),
                      np.concatenate([first.corners, second.corners]), vp_image,
                      np.repeat(np.array([0, 1], np.int8), [len(first), len(second)]))


def label_grid(vp_image: np.ndarray, params: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Face codes of points under each candidate.

    Parameters
    ----------
    vp_image : (3, 3) ndarray
        Vertical, lateral, depth vanishing points.
    params : (C, 4) ndarray
        Candidate ray offsets.
    xy : (P, 2) ndarray
        Query points in pixels.

    Returns
    -------
    (C, P) uint8 ndarray
        :data:`~workbench.annotation.FACE_CODES` (floor 1, left 2, middle 3,
        right 4, ceiling 5).

    Examples
    --------
    >>> vp = np.array([[0., 1., 0.], [1., 0., 0.], [50., 40., 1.]])
    >>> pts = np.array([[50., 40.], [50., 79.], [1., 40.], [99., 40.], [50., 1.]])
    >>> label_grid(vp, np.array([[-20., 20., -10., 10.]]), pts).tolist()
    [[3, 1, 2, 4, 5]]
    """
    from workbench.layout._kernels import label_grid_kernel

    e = _depth_point(vp_image)
    lines = box_lines(vp_image, params)
    corners = _corners(lines)  # (C, 4, 2): a TL, b TR, c BR, d BL
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    rel = xy - e
    ang_p = np.arctan2(rel[:, 1], rel[:, 0])  # y down: clockwise increasing
    cr = corners - e
    ang_c = np.ascontiguousarray(np.arctan2(cr[..., 1], cr[..., 0]))
    # sectors from vp3 between corner rays: b->c right, c->d floor, d->a left, a->b ceiling
    codes = np.array([FACE_CODES["right"], FACE_CODES["floor"], FACE_CODES["left"],
                      FACE_CODES["ceiling"]], np.uint8)
    return label_grid_kernel(np.ascontiguousarray(lines), ang_c, np.asarray(e, np.float64), xy,
                             ang_p, codes, np.uint8(FACE_CODES["middle"]))


def candidate_features_fast(vp_image: np.ndarray, params: np.ndarray, xy: np.ndarray,
                            channels: np.ndarray, grid_shape: tuple[int, int]) -> np.ndarray:
    """:func:`~workbench.layout.scoring.candidate_features` of :func:`label_grid`, fused.

    Same result (up to float rounding) without the ``(C, P)`` label array; used at
    recovery time where all candidates are scored.
    """
    from workbench.layout._kernels import features_kernel

    e = _depth_point(vp_image)
    lines = box_lines(vp_image, params)
    corners = _corners(lines)
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    rel = xy - e
    ang_p = np.arctan2(rel[:, 1], rel[:, 0])
    cr = corners - e
    ang_c = np.ascontiguousarray(np.arctan2(cr[..., 1], cr[..., 0]))
    codes = np.array([FACE_CODES["right"], FACE_CODES["floor"], FACE_CODES["left"],
                      FACE_CODES["ceiling"]], np.uint8)
    return features_kernel(np.ascontiguousarray(lines), ang_c, np.asarray(e, np.float64), xy,
                           ang_p, codes, np.uint8(FACE_CODES["middle"]),
                           np.ascontiguousarray(channels, np.float64), int(grid_shape[0]),
                           int(grid_shape[1]), np.arange(7, 11))


def face_polygons(vp_image: np.ndarray, params: np.ndarray, width: int, height: int
                  ) -> dict[str, np.ndarray]:
    """Polygons of the visible faces of one candidate, clipped to the image.

    Parameters
    ----------
    vp_image : (3, 3) ndarray
    params : (4,) ndarray
        One candidate's ray offsets.
    width, height : int

    Returns
    -------
    dict
        Face name -> (N, 2) float64 polygon ``(x, y)`` pixels, only faces with
        area; the image is exactly tiled by them.
    """
    import cv2

    e = _depth_point(vp_image)
    corners = _corners(box_lines(vp_image, np.asarray(params, float)[None]))[0]
    big = 50.0 * max(width, height)

    def far(p):
        d = p - e
        return p + big * d / (np.linalg.norm(d) + 1e-300)

    a, b, c, d = corners
    quads = {
        "middle": [a, b, c, d],
        "ceiling": [a, b, far(b), far(a)],
        "right": [b, c, far(c), far(b)],
        "floor": [c, d, far(d), far(c)],
        "left": [d, a, far(a), far(d)],
    }
    frame = np.array([[0, 0], [width, 0], [width, height], [0, height]], np.float32)
    out = {}
    for name, q in quads.items():
        q = np.asarray(q, np.float32)
        if _signed_area(q) < 0:
            q = q[::-1].copy()
        area, poly = cv2.intersectConvexConvex(q, frame)
        if poly is None or area < 1.0:
            continue
        out[name] = poly.reshape(-1, 2).astype(np.float64)
    return out


def _signed_area(q: np.ndarray) -> float:
    x, y = q[:, 0].astype(float), q[:, 1].astype(float)
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
