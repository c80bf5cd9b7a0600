"""Room layout recovery from one image: the ``recover`` entry point.

The pipeline of Hedau et al. (2009) as described in the thesis (4.2.4.1.1 and
5.3.1): line segments -> three orthogonal vanishing points -> box candidates
from pairs of rays -> surface labels (geometric context) -> candidates scored
by a learned linear function of perspective and surface-label features -> the
best box refined by a local search over its four rays.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from workbench.annotation import FACE_CODES, FACES
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8
from workbench.layout._kernels import argmax_last_kernel
from workbench.layout.candidates import (
    SWAP_ROLES,
    Candidates,
    _corners,
    box_lines,
    candidate_features_fast,
    face_polygons,
    family_vp,
    generate_candidate_families,
    label_grid,
)
from workbench.layout.lines import detect_lines
from workbench.layout.model_io import LayoutModel, load_model
from workbench.layout.options import LayoutOptions
from workbench.layout.scoring import (
    BOUNDARY_CHANNELS,
    ScorerFit,
    family_channels,
    grid_channels,
    grid_points,
    resize_channels,
)
from workbench.layout.surface import (
    SurfaceContext,
    pixel_confidences,
    prepare_surface_context,
    region_features,
)
from workbench.layout.vanishing import VanishingPoints, estimate_vanishing_points

__all__ = ["RoomLayout", "RankedCandidate", "recover", "surface_confidences", "rank_candidates",
           "layout_region_features", "box_label_map_small", "reestimated_confidences"]


@dataclass
class RankedCandidate:
    """One scored box hypothesis.

    Attributes
    ----------
    params : (4,) ndarray
        Ray offsets ``(t_left, t_right, t_top, t_bottom)`` (see
        :mod:`workbench.layout.candidates`).
    corners : (4, 2) ndarray
        Middle-wall corners TL, TR, BR, BL in pixels (may be outside the image).
    score : float
        Learned score (higher is better).
    vp_image : (3, 3) ndarray or None
        Vertical, lateral, depth vanishing points the ray offsets refer to; None
        means the layout's ``vp_image``. With ``CandidateOptions.swap_roles`` a
        candidate of the other family has the horizontal points swapped.
    """

    params: np.ndarray
    corners: np.ndarray
    score: float
    vp_image: np.ndarray | None = None


@dataclass
class RoomLayout:
    """The recovered room box.

    Attributes
    ----------
    found : bool
        False when the image gave no usable layout (see ``reason``).
    reason : str
        Why not found; empty when found.
    faces : dict of str -> (N, 2) ndarray
        Visible face polygons ``(x, y)`` in pixels, names from ``BOX_FACES``.
    corners : (K, 2) ndarray
        Layout key points in pixels: room corners inside the image and where
        face boundaries meet the image border.
    candidates : list of RankedCandidate
        The best ``top_k`` candidates, best first.
    label_map : (H, W) uint8 ndarray
        Face of each pixel of the best box (FACE_CODES; an empty-room map like
        Hedau's ``fields``). All zeros when not found.
    confidences : (H, W, 6) float32 ndarray
        Surface-label confidences in FACES order (floor, left, middle, right,
        ceiling, object), each pixel summing to 1 (uniform when not found).
    surface_labels : (H, W) uint8 ndarray
        Arg-max surface label (FACE_CODES, object = 6).
    vp : (3, 3) ndarray
        Rows: unit vanishing directions in the camera frame (x right, y down, z
        forward): vertical, lateral, depth. Depth is the direction the best box's
        middle wall faces (with ``CandidateOptions.swap_roles`` either horizontal
        one; without, the one nearest the image centre).
    vp_image : (3, 3) ndarray
        Homogeneous image points of ``vp`` in pixels.
    focal : float
        Focal length in pixels.
    free_floor : (N, 2) ndarray
        Polygon of the floor not covered by objects (largest part), pixels.
    segments : (S, 4) ndarray
        Line segments ``(x0, y0, x1, y1)`` in pixels.
    membership : (S,) int ndarray
        Vanishing point index of each segment (-1 none).
    image_scale : float
        Result pixels per input pixel (< 1 when a huge input was downscaled).
    timings : dict of str -> float
        Seconds per stage.
    first_pass : (4,) ndarray or None
        Ray offsets of the best box before the re-estimation pass (None when the
        pass did not run); compare it with ``best.params``.
    first_pass_vp_image : (3, 3) ndarray or None
        The vanishing points ``first_pass`` refers to (its candidate family).
    """

    found: bool
    reason: str
    faces: dict = field(default_factory=dict)
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    candidates: list = field(default_factory=list)
    label_map: np.ndarray | None = None
    confidences: np.ndarray | None = None
    surface_labels: np.ndarray | None = None
    vp: np.ndarray = field(default_factory=lambda: np.eye(3))
    vp_image: np.ndarray = field(default_factory=lambda: np.eye(3))
    focal: float = 0.0
    free_floor: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    membership: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    image_scale: float = 1.0
    timings: dict = field(default_factory=dict)
    first_pass: np.ndarray | None = None
    first_pass_vp_image: np.ndarray | None = None

    @property
    def best(self) -> RankedCandidate | None:
        """The top candidate, or None."""
        return self.candidates[0] if self.candidates else None


def surface_confidences(ctx: SurfaceContext, model: LayoutModel,
                        region_x: list | None = None) -> np.ndarray:
    """(h, w, 6) confidences at the working resolution of ``ctx``.

    ``region_x`` (region features per segmentation) is computed when not given.
    """
    cols = np.asarray(model.surface.classes, int) - 1
    probas = []
    for k, seg in enumerate(ctx.segmentations):
        x = region_x[k] if region_x is not None else region_features(ctx, seg)
        p = model.surface.predict_proba(x)
        full = np.zeros((p.shape[0], len(FACES)))
        full[:, cols] = p
        probas.append(full)
    return pixel_confidences(ctx, probas)


def _score(vp_image, params, xy, channels, scorer, opts_grid, boundary_scale=1.0):
    out = np.empty(len(params))
    shape = (opts_grid.grid_h, opts_grid.grid_w)
    nb = len(BOUNDARY_CHANNELS)
    for i in range(0, len(params), opts_grid.chunk):
        feats = candidate_features_fast(vp_image, params[i:i + opts_grid.chunk], xy, channels,
                                        shape)
        if boundary_scale != 1.0:
            feats[:, -nb:] *= boundary_scale
        out[i:i + opts_grid.chunk] = scorer.score(feats)
    return out


def _refine(vp_image, best, steps, xy, channels, scorer, rounds, opts_grid):
    p = best.copy()
    s_best = _score(vp_image, p[None], xy, channels, scorer, opts_grid)[0]
    step = steps.copy()
    for _ in range(rounds):
        for _ in range(4):
            trials = []
            for j in range(4):
                for m in (-1.0, -0.5, 0.5, 1.0):
                    q = p.copy()
                    q[j] += m * step[j]
                    if (j % 2 == 0 and q[j] < 0) or (j % 2 == 1 and q[j] > 0):
                        trials.append(q)
            if not trials:
                break
            trials = np.array(trials)
            s = _score(vp_image, trials, xy, channels, scorer, opts_grid)
            k = int(np.argmax(s))
            if s[k] <= s_best:
                break
            p, s_best = trials[k], s[k]
        step = step / 2.0
    return p, s_best


def _score_families(cands, idx, xy, channels, scorer, opts_grid, boundary_scale=1.0):
    """Scores of ``cands.params[idx]``, each in its family's vanishing points and channels."""
    out = np.empty(len(idx))
    fam = cands.families()[idx]
    for k in np.unique(fam):
        sel = fam == k
        out[sel] = _score(family_vp(cands.vp_image, int(k)), cands.params[idx[sel]], xy,
                          family_channels(channels, int(k)), scorer, opts_grid, boundary_scale)
    return out


@dataclass
class _Ranked:
    cands: Candidates
    scores: np.ndarray
    order: np.ndarray
    refined: np.ndarray
    refined_score: float
    region_x: list | None = None
    refined_family: int = 0

    @property
    def vp_image(self) -> np.ndarray:
        """(3, 3) vanishing points (vertical, lateral, depth) of the refined box's family."""
        return family_vp(self.cands.vp_image, self.refined_family)


def rank_candidates(vp_image: np.ndarray, width: int, height: int, conf_small: np.ndarray,
                    line_maps: np.ndarray, scorer: ScorerFit, opts: LayoutOptions, *,
                    subset: np.ndarray | None = None, start: np.ndarray | None = None,
                    cands: Candidates | None = None, start_family: int = 0) -> _Ranked:
    """Score the box candidates (coarse to fine) and refine the best by local search.

    With ``opts.candidates.swap_roles`` both horizontal role assignments compete
    (:func:`~workbench.layout.candidates.generate_candidate_families`); the result's
    ``refined_family`` and ``vp_image`` say which one the refined box belongs to.
    ``subset`` re-scores only those candidate indices on the fine grid (the
    others get ``-inf``); ``start`` is an extra box (e.g. the previous pass's
    refined one, of family ``start_family``) that competes with the best
    candidate as the refinement seed.
    """
    if cands is None:
        cands = generate_candidate_families(vp_image, width, height, options=opts.candidates)
    xy = grid_points(width, height, opts.scoring)
    channels = grid_channels(conf_small, line_maps, opts.scoring)
    cf = max(1, int(opts.scoring.coarse_factor))
    scores = np.full(len(cands), -np.inf)
    everything = np.arange(len(cands))
    if subset is not None:
        subset = np.asarray(subset)
        scores[subset] = _score_families(cands, subset, xy, channels, scorer, opts.scoring)
    elif cf > 1 and len(cands) > opts.scoring.n_fine:
        coarse = replace(opts.scoring, grid_w=max(4, opts.scoring.grid_w // cf),
                         grid_h=max(4, opts.scoring.grid_h // cf))
        s_coarse = _score_families(cands, everything, grid_points(width, height, coarse),
                                   grid_channels(conf_small, line_maps, coarse), scorer, coarse,
                                   boundary_scale=1.0 / cf)
        keep = np.argsort(-s_coarse, kind="stable")[: opts.scoring.n_fine]
        scores[keep] = _score_families(cands, keep, xy, channels, scorer, opts.scoring)
    else:
        scores = _score_families(cands, everything, xy, channels, scorer, opts.scoring)
    order = np.argsort(-scores, kind="stable")
    best = cands.params[order[0]]
    family = int(cands.families()[order[0]])
    if start is not None:
        s_start = _score(family_vp(cands.vp_image, start_family),
                         np.asarray(start, float)[None], xy,
                         family_channels(channels, start_family), scorer, opts.scoring)[0]
        if s_start > scores[order[0]]:
            best, family = np.asarray(start, float), int(start_family)
    mine = cands.families() == family
    span = np.ptp(cands.params[mine], axis=0) / (opts.candidates.n_rays + 2)
    refined, s_ref = _refine(family_vp(cands.vp_image, family), best, np.maximum(span, 1.0), xy,
                             family_channels(channels, family), scorer, opts.refine_rounds,
                             opts.scoring)
    return _Ranked(cands, scores, order, refined, float(s_ref), refined_family=family)


def box_label_map_small(ctx: SurfaceContext, vp_image: np.ndarray, params: np.ndarray
                        ) -> np.ndarray:
    """(h, w) face codes of one box at the working resolution of ``ctx`` (pixel centres)."""
    h, w = ctx.segmentations[0].shape
    xs = (np.arange(w) + 0.5) / ctx.scale - 0.5
    ys = (np.arange(h) + 0.5) / ctx.scale - 0.5
    gx, gy = np.meshgrid(xs, ys)
    return label_grid(vp_image, np.asarray(params, float)[None],
                      np.column_stack([gx.ravel(), gy.ravel()]))[0].reshape(h, w)


def layout_region_features(seg: np.ndarray, box_labels: np.ndarray) -> np.ndarray:
    """Share of each region lying in each face of one box (Hedau's re-estimation cue).

    Parameters
    ----------
    seg : (h, w) int ndarray
        Region map (0..R-1) at the working resolution.
    box_labels : (h, w) uint8 ndarray
        Face codes 1..5 of the box at the same resolution
        (:func:`box_label_map_small`).

    Returns
    -------
    (R, 5) float64 ndarray
        Fractions of the region's pixels in floor, left, middle, right, ceiling
        (rows sum to 1).

    Examples
    --------
    >>> seg = np.array([[0, 0, 1, 1]])
    >>> layout_region_features(seg, np.array([[1, 3, 3, 3]], np.uint8)).tolist()
    [[0.5, 0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]]
    """
    r = int(seg.max()) + 1
    lab = np.asarray(box_labels).ravel().astype(np.int64)
    counts = np.bincount(seg.ravel() * 6 + lab, minlength=r * 6).reshape(r, 6)[:, 1:]
    return counts / np.maximum(counts.sum(1, keepdims=True), 1)


def reestimated_confidences(ctx: SurfaceContext, model: LayoutModel, vp_image: np.ndarray,
                            params: np.ndarray, region_x: list) -> np.ndarray:
    """(h, w, 6) surface confidences of the re-estimation trees given the first box.

    Parameters
    ----------
    ctx : SurfaceContext
    model : LayoutModel
        With ``surface2``.
    vp_image : (3, 3) ndarray
        Vanishing points in input pixels.
    params : (4,) ndarray
        The first-pass box.
    region_x : list of (R_s, F) ndarrays
        First-pass region features per segmentation.
    """
    box = box_label_map_small(ctx, vp_image, params)
    cols = np.asarray(model.surface2.classes, int) - 1
    probas = []
    for seg, x in zip(ctx.segmentations, region_x):
        x2 = np.column_stack([x, layout_region_features(seg, box)])
        p = model.surface2.predict_proba(x2)
        full = np.zeros((p.shape[0], len(FACES)))
        full[:, cols] = p
        probas.append(full)
    return pixel_confidences(ctx, probas)


def _key_points(faces, width, height):
    pts = []
    frame = np.array([[0, 0], [width, 0], [width, height], [0, height]], float)
    for poly in faces.values():
        for v in poly:
            if np.min(np.linalg.norm(frame - v, axis=1)) < 1.0:
                continue
            if all(np.linalg.norm(v - q) > 2.0 for q in pts):
                pts.append(v)
    return np.array(pts).reshape(-1, 2)


def _free_floor(label_map, surface_labels):
    mask = ((label_map == FACE_CODES["floor"]) &
            (surface_labels != FACE_CODES["object"])).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return np.zeros((0, 2))
    c = max(contours, key=cv2.contourArea)
    c = cv2.approxPolyDP(c, 2.0, True)
    return c.reshape(-1, 2).astype(np.float64)


def _not_found(reason, h, w, timings, scale, vps: VanishingPoints | None = None, segs=None):
    out = RoomLayout(False, reason, label_map=np.zeros((h, w), np.uint8),
                     confidences=np.full((h, w, len(FACES)), 1.0 / len(FACES), np.float32),
                     surface_labels=np.zeros((h, w), np.uint8), image_scale=scale,
                     timings=timings)
    if vps is not None:
        out.vp, out.vp_image, out.focal = vps.directions, vps.vp_image, vps.focal
        out.membership = vps.membership
    if segs is not None:
        out.segments = segs
    return out


def recover(image: np.ndarray, *, model: LayoutModel | str | None = None,
            options: LayoutOptions | None = None, focal: float | None = None) -> RoomLayout:
    """Recover the room box of one image.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB ndarray
        The photo (grayscale, RGBA and 16-bit inputs are converted).
    model : LayoutModel or path, optional
        Trained model; None loads the shipped default (:func:`load_model`).
    options : LayoutOptions, optional
        Pipeline options; None uses the model's training options.
    focal : float, optional
        Known focal length in pixels (estimated when None).

    Returns
    -------
    RoomLayout
        ``found=False`` with a reason for tiny, blank, line-free or non-Manhattan
        images. Images larger than ``options.max_side_px`` are downscaled with a
        warning and the result describes the downscaled image (``image_scale``).

    Examples
    --------
    >>> im = np.full((120, 160, 3), 128, np.uint8)  # blank: no lines
    >>> r = recover(im)
    >>> r.found, r.reason.startswith("only 0 line segments")
    (False, True)
    """
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    if not isinstance(model, LayoutModel):
        model = load_model(model)
    opts = options or model.options
    if not isinstance(opts, LayoutOptions):
        raise WorkbenchError(f"options must be a LayoutOptions, got {type(opts).__name__}")
    arr = np.asarray(image)
    if arr.ndim not in (2, 3) or arr.size == 0:
        raise WorkbenchError(f"image must be an (H, W, 3) RGB array, got shape {arr.shape}")
    image = as_rgb_uint8(arr)
    h, w = image.shape[:2]
    scale = 1.0
    if max(h, w) > opts.max_side_px:
        scale = opts.max_side_px / max(h, w)
        warnings.warn(f"image {w}x{h} px is larger than {opts.max_side_px} px; downscaled by "
                      f"{scale:.3f} (the result describes the downscaled image)", stacklevel=2)
        image = cv2.resize(image, (round(w * scale), round(h * scale)),
                           interpolation=cv2.INTER_AREA)
        h, w = image.shape[:2]
        if focal is not None:
            focal = focal * scale
    if min(h, w) < opts.min_side_px:
        return _not_found(f"image is {w}x{h} px; need at least {opts.min_side_px} px per side",
                          h, w, timings, scale)

    t = time.perf_counter()
    lines = detect_lines(image, options=opts.lines)
    timings["lines"] = time.perf_counter() - t
    t = time.perf_counter()
    vps = estimate_vanishing_points(lines.segments, (h, w), focal=focal, options=opts.vanishing)
    timings["vanishing"] = time.perf_counter() - t
    if not vps.found:
        return _not_found(vps.reason, h, w, timings, scale, vps, lines.segments)
    if abs(vps.vp_image[2, 2]) < 1e-9:
        return _not_found("depth vanishing point at infinity (camera faces no wall)", h, w,
                          timings, scale, vps, lines.segments)

    t = time.perf_counter()
    ctx = prepare_surface_context(image, lines.segments, vps.membership, vps.vp_image,
                                  options=opts.surface)
    region_x = [region_features(ctx, seg) for seg in ctx.segmentations]
    conf_small = surface_confidences(ctx, model, region_x)
    timings["surface"] = time.perf_counter() - t

    t = time.perf_counter()
    ranked = rank_candidates(vps.vp_image, w, h, conf_small, ctx.line_maps, model.scorer, opts)
    ranked.region_x = region_x
    timings["scoring"] = time.perf_counter() - t
    first_pass = first_pass_vp = None
    if model.surface2 is not None and model.scorer2 is not None and opts.reestimate:
        first_pass, first_pass_vp = ranked.refined, ranked.vp_image
        t = time.perf_counter()
        conf_small = reestimated_confidences(ctx, model, ranked.vp_image, ranked.refined,
                                             ranked.region_x)
        timings["reestimate_surface"] = time.perf_counter() - t
        t = time.perf_counter()
        ranked = rank_candidates(vps.vp_image, w, h, conf_small, ctx.line_maps, model.scorer2,
                                 opts, subset=ranked.order[: opts.scoring.n_fine],
                                 start=ranked.refined, cands=ranked.cands,
                                 start_family=ranked.refined_family)
        timings["reestimate_scoring"] = time.perf_counter() - t

    t = time.perf_counter()
    cands, scores, order, refined, s_ref = (ranked.cands, ranked.scores, ranked.order,
                                            ranked.refined, ranked.refined_score)
    vp_image = ranked.vp_image
    fam = cands.families()
    top = [RankedCandidate(refined, _corners(box_lines(vp_image, refined[None]))[0],
                           float(s_ref), vp_image)]
    for i in order[: opts.top_k]:
        if len(top) >= opts.top_k:
            break
        if not np.isfinite(scores[i]) or (fam[i] == ranked.refined_family
                                          and np.allclose(cands.params[i], refined)):
            continue
        top.append(RankedCandidate(cands.params[i], cands.corners[i], float(scores[i]),
                                   cands.vp_of(i)))
    directions, membership = vps.directions, vps.membership
    if ranked.refined_family:
        directions = directions[list(SWAP_ROLES)]
        membership = np.where(membership > 0, 3 - membership, membership)
    faces = face_polygons(vp_image, refined, w, h)
    yy, xx = np.mgrid[0:h, 0:w]
    label_map = label_grid(vp_image, refined[None],
                           np.column_stack([xx.ravel(), yy.ravel()]).astype(float))[0]
    label_map = label_map.reshape(h, w)
    # bilinear weights sum to one, so the per-pixel distributions stay normalised
    conf = resize_channels(conf_small, (w, h), cv2.INTER_LINEAR)
    surface_labels = argmax_last_kernel(conf) + np.uint8(1)
    timings["refine"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_all
    return RoomLayout(
        True, "", faces=faces, corners=_key_points(faces, w, h), candidates=top,
        label_map=label_map, confidences=conf.astype(np.float32), surface_labels=surface_labels,
        vp=directions, vp_image=vp_image, focal=vps.focal,
        free_floor=_free_floor(label_map, surface_labels), segments=lines.segments,
        membership=membership, image_scale=scale, timings=timings, first_pass=first_pass,
        first_pass_vp_image=first_pass_vp,
    )
