"""Training the layout model: surface-label trees, then the candidate scorer.

1. Every training image is run through lines, vanishing points and the
   Felzenszwalb segmentations; each region gets its features and the majority
   ground-truth surface label (Hedau's ``labels``: floor, walls, ceiling, object).
2. Boosted trees (:class:`~sklearn.ensemble.GradientBoostingClassifier`) are fit
   to the regions and exported to arrays (:class:`~workbench.layout.trees.BoostedTrees`).
3. For the scorer the training images need surface confidences that were not
   fit on themselves: they come from ``inner_folds``-fold cross-fitting.
4. Candidates are generated per image, their features computed, their Hedau loss
   taken against the ground-truth ``fields`` map, and a structured SVM is fit.
   By default 300 candidates per image take part (the 30 lowest-loss and random
   others); ``candidates_per_image=0`` uses all 4096.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from workbench.errors import WorkbenchError
from workbench.layout.candidates import (
    candidate_features_fast,
    family_vp,
    generate_candidate_families,
    label_grid,
)
from workbench.layout.lines import detect_lines
from workbench.layout.model_io import LayoutModel
from workbench.layout.options import LayoutOptions
from workbench.layout.recover import (
    box_label_map_small,
    layout_region_features,
    rank_candidates,
    surface_confidences,
)
from workbench.layout.scoring import (
    ScorerFit,
    family_channels,
    grid_channels,
    grid_points,
    hedau_loss,
    train_scorer,
)
from workbench.layout.surface import (
    prepare_surface_context,
    region_features,
    region_labels,
)
from workbench.layout.trees import BoostedTrees
from workbench.layout.vanishing import estimate_vanishing_points

__all__ = ["TrainOptions", "PreparedImage", "prepare_image", "fit_surface", "fit_model",
           "train_layout_model"]


@dataclass(frozen=True)
class TrainOptions:
    """Options of :func:`train_layout_model`.

    Attributes
    ----------
    n_estimators, max_depth, learning_rate, subsample : GradientBoostingClassifier
        Boosting rounds (default 40), tree depth (3), shrinkage (0.15) and row
        subsampling (0.6).
    max_regions : int
        Regions sampled (area x purity weighted) for fitting the trees (default 8000).
    inner_folds : int
        Cross-fitting folds for the scorer's surface confidences; 1 uses the final
        trees on their own training images (cheaper, but over-confident). Default 1.
    candidates_per_image : int
        Candidates kept per image for the scorer: the 30 lowest-loss plus random
        ones up to N (default 300). 0 keeps all of them (4096 with the default 7
        rays per side), so the structured SVM's loss-augmented argmax runs over
        the set the recovery ranks; measured worse on Hedau (5-fold CV, folds
        0 / 1 / 2: 17.11 / 15.79 / 24.54 % with 300, 16.61 / 17.43 / 25.36 % with
        all; docs/layout.md), so not the default. Training memory then grows to
        ~1.5 GB for 209 images.
    svm_c, svm_epochs : float, int
        Structured SVM loss weight (default 1.0; 10.0 before, 0.2 points worse in
        5-fold CV on Hedau) and epochs (default 300).
    feature_set : int
        Scorer features (:func:`~workbench.layout.scoring.expand_features`):
        0 (default) the per-face sums, 1 plus per-face means (measured worse on
        Hedau, 3-fold CV: 19.1 % against 17.8 %), 2 plus per-face agreement and
        line-orientation ratios (measured worse, 5-fold CV: 18.06 % against 16.94 %).
    reestimate : bool
        Also fit Hedau's re-estimation stage (trees over region features plus
        the first box's faces, and a scorer over their confidences). Default True.
    rng : int
        Seed.
    """

    n_estimators: int = 40
    max_depth: int = 3
    learning_rate: float = 0.15
    subsample: float = 0.6
    max_regions: int = 8000
    inner_folds: int = 1
    candidates_per_image: int = 300
    svm_c: float = 1.0
    svm_epochs: int = 300
    feature_set: int = 0
    reestimate: bool = True
    rng: int = 0


@dataclass
class PreparedImage:
    """Model-independent per-image data for training.

    Attributes
    ----------
    name : str
    region_x : list of (R_s, F) ndarrays
        Region features per segmentation.
    region_y : list of (R_s,) ndarrays
        Majority labels (FACE_CODES, 0 unlabelled) per segmentation.
    region_w : list of (R_s,) ndarrays
        Region weights (area x purity).
    ctx : SurfaceContext
    cand_labels : (C, P) uint8 ndarray or None
        Grid labels of the kept candidates; None when all are kept (they would
        take 12 MB per image): then the features come from ``cand_params``.
    cand_loss : (C,) ndarray
        Their Hedau loss.
    vp_image : (3, 3) ndarray or None
        Vanishing points in input pixels (needed by the re-estimation stage).
    size : (int, int) or None
        Input ``(width, height)``.
    cand_params : (C, 4) ndarray or None
        Ray offsets of the kept candidates (their features are computed from
        them with the fused kernel at training time).
    cand_family : (C,) int8 ndarray or None
        Candidate family of each kept candidate (0, or 1 for the lateral and
        depth vanishing points swapped, ``CandidateOptions.swap_roles``); None
        means all 0.
    """

    name: str
    region_x: list
    region_y: list
    region_w: list
    ctx: object
    cand_labels: np.ndarray
    cand_loss: np.ndarray
    vp_image: np.ndarray | None = None
    size: tuple | None = None
    cand_params: np.ndarray | None = None
    cand_family: np.ndarray | None = None

    def candidate_features(self, channels: np.ndarray, options: LayoutOptions) -> np.ndarray:
        """(C, n_features()) features of the kept candidates on :func:`grid_channels` output.

        Each candidate is described in its family's roles of the vanishing points
        (:func:`~workbench.layout.scoring.family_channels`).
        """
        from workbench.layout.scoring import candidate_features, n_features

        shape = (options.scoring.grid_h, options.scoring.grid_w)
        n = len(self.cand_loss)
        fam = self.cand_family if self.cand_family is not None else np.zeros(n, np.int8)
        if self.cand_labels is not None and not fam.any():  # the same bits as before
            return candidate_features(self.cand_labels, channels, shape)
        out = np.empty((n, n_features()), np.float32)
        xy = None
        for k in np.unique(fam):
            idx = np.flatnonzero(fam == k)
            ch = family_channels(channels, int(k))
            if self.cand_labels is not None:
                out[idx] = candidate_features(self.cand_labels[idx], ch, shape)
                continue
            if xy is None:
                xy = grid_points(self.size[0], self.size[1], options.scoring)
            vp = family_vp(self.vp_image, int(k))
            for i in range(0, len(idx), options.scoring.chunk):
                j = idx[i:i + options.scoring.chunk]
                out[j] = candidate_features_fast(vp, self.cand_params[j], xy, ch, shape)
        return out


def _gt_grid(fields: np.ndarray, xy: np.ndarray) -> np.ndarray:
    h, w = fields.shape
    c = np.clip(np.round(xy[:, 0]).astype(int), 0, w - 1)
    r = np.clip(np.round(xy[:, 1]).astype(int), 0, h - 1)
    return fields[r, c]


def prepare_image(image: np.ndarray, fields: np.ndarray, labels: np.ndarray, *,
                  options: LayoutOptions, n_keep: int, rng: np.random.Generator,
                  name: str = "") -> PreparedImage | None:
    """Compute the model-independent training data of one image (None if no VPs).

    ``n_keep`` <= 0 keeps every candidate; otherwise the 30 lowest-loss ones plus
    random others up to ``n_keep``.
    """
    h, w = image.shape[:2]
    segs = detect_lines(image, options=options.lines)
    vps = estimate_vanishing_points(segs.segments, (h, w), options=options.vanishing)
    if not vps.found or abs(vps.vp_image[2, 2]) < 1e-9:
        return None
    ctx = prepare_surface_context(image, segs.segments, vps.membership, vps.vp_image,
                                  options=options.surface)
    sh, sw = ctx.segmentations[0].shape
    lab_small = cv2.resize(labels.astype(np.uint8), (sw, sh), interpolation=cv2.INTER_NEAREST)
    rx, ry, rw = [], [], []
    for seg in ctx.segmentations:
        y, purity = region_labels(seg, lab_small)
        x = region_features(ctx, seg)
        rx.append(x)
        ry.append(y)
        rw.append(x[:, 19] * purity)
    cands = generate_candidate_families(vps.vp_image, w, h, options=options.candidates)
    fam = cands.families()
    xy = grid_points(w, h, options.scoring)
    gt = _gt_grid(fields, xy)
    loss = np.empty(len(cands))
    lab = np.empty((len(cands), len(xy)), np.uint8)
    for k in np.unique(fam):
        idx = np.flatnonzero(fam == k)
        vp = family_vp(vps.vp_image, int(k))
        for i in range(0, len(idx), options.scoring.chunk):
            j = idx[i:i + options.scoring.chunk]
            lab[j] = label_grid(vp, cands.params[j], xy)
            loss[j] = hedau_loss(lab[j], gt, xy)
    if n_keep <= 0 or n_keep >= len(loss):
        keep = np.arange(len(loss))
    else:
        best = np.argsort(loss)[:30]
        rest = np.setdiff1d(np.arange(len(loss)), best)
        pick = rng.choice(rest, size=min(len(rest), max(0, n_keep - len(best))), replace=False)
        keep = np.concatenate([best, pick])
    ctx.pixel_features = None  # region features are kept instead (memory)
    ctx.segmentations = [s.astype(np.int32) for s in ctx.segmentations]
    labels_kept = None if len(keep) == len(loss) else lab[keep]
    return PreparedImage(name, rx, ry, rw, ctx, labels_kept, loss[keep], vps.vp_image, (w, h),
                         cands.params[keep].copy(), fam[keep].copy())


def fit_surface(prepared: Sequence[PreparedImage], options: TrainOptions,
                region_x: Sequence[list] | None = None) -> BoostedTrees:
    """Fit the region classifier on prepared images and export it.

    ``region_x`` replaces the prepared images' region features (one list per
    image, one array per segmentation), e.g. with layout columns appended.
    """
    from sklearn.ensemble import GradientBoostingClassifier

    xs = region_x if region_x is not None else [p.region_x for p in prepared]
    x = np.concatenate([a for rx in xs for a in rx])
    y = np.concatenate([a for p in prepared for a in p.region_y])
    wt = np.concatenate([a for p in prepared for a in p.region_w])
    ok = (y >= 1) & (y <= 6) & (wt > 0)
    x, y, wt = x[ok], y[ok], wt[ok]
    if len(np.unique(y)) < 3:
        raise WorkbenchError("training data has fewer than 3 surface classes; give images "
                             "with floor, wall and ceiling labels")
    rng = np.random.default_rng(options.rng)
    if len(y) > options.max_regions:
        idx = rng.choice(len(y), options.max_regions, replace=False, p=wt / wt.sum())
        x, y, wt = x[idx], y[idx], np.ones(len(idx))
    clf = GradientBoostingClassifier(
        n_estimators=options.n_estimators, max_depth=options.max_depth,
        learning_rate=options.learning_rate, subsample=options.subsample,
        random_state=options.rng)
    clf.fit(x, y, sample_weight=wt / wt.mean())
    return BoostedTrees.from_sklearn(clf)


def _dummy_scorer() -> ScorerFit:
    from workbench.layout.scoring import n_features

    d = n_features()
    return ScorerFit(np.zeros(d), np.zeros(d), np.ones(d), [])


def fit_model(prepared: Sequence[PreparedImage], *, options: LayoutOptions,
              train: TrainOptions, meta: dict | None = None,
              log: Callable[[str], None] | None = None) -> LayoutModel:
    """Fit surface trees and scorer on prepared images."""
    log = log or (lambda s: None)
    prepared = list(prepared)
    if len(prepared) < 2 * max(train.inner_folds, 1):
        raise WorkbenchError(f"need at least {2 * train.inner_folds} usable training images, "
                             f"got {len(prepared)}")
    t = time.perf_counter()
    surface = fit_surface(prepared, train)
    log(f"surface trees: {time.perf_counter() - t:.1f} s")
    # cross-fitted confidences for the scorer's training features
    folds = np.arange(len(prepared)) % max(train.inner_folds, 1)
    feats, losses, confs = [], [], []
    inner = {}
    for k in range(max(train.inner_folds, 1)):
        if train.inner_folds <= 1:
            inner[k] = surface
        else:
            inner[k] = fit_surface([p for p, f in zip(prepared, folds) if f != k], train)
    log(f"inner surface folds: {time.perf_counter() - t:.1f} s")
    for p, k in zip(prepared, folds):
        model_k = LayoutModel(inner[k], _dummy_scorer(), options)
        conf = surface_confidences(p.ctx, model_k, p.region_x)
        confs.append(conf)
        ch = grid_channels(conf, p.ctx.line_maps, options.scoring)
        feats.append(p.candidate_features(ch, options))
        losses.append(p.cand_loss)
    t = time.perf_counter()
    scorer = train_scorer(feats, losses, c=train.svm_c, epochs=train.svm_epochs, rng=train.rng,
                          feature_set=train.feature_set)
    log(f"scorer: {time.perf_counter() - t:.1f} s, train loss {scorer.history[0]:.3f} -> "
        f"{min(scorer.history):.3f}")
    md = dict(meta or {})
    md["train_options"] = dataclasses.asdict(train)
    md["n_train_images"] = len(prepared)
    md["scorer_train_loss"] = float(min(scorer.history))
    surface2 = scorer2 = None
    if train.reestimate:
        surface2, scorer2 = _fit_reestimation(prepared, confs, scorer, inner, folds,
                                              options=options, train=train, log=log)
        md["scorer2_train_loss"] = float(min(scorer2.history))
    return LayoutModel(surface, scorer, options, md, surface2, scorer2)


def _fit_reestimation(prepared, confs, scorer, inner, folds, *, options, train, log):
    """Hedau's re-estimation stage: trees with layout features, then a second scorer.

    The first-pass box of every training image comes from the first-pass scorer
    on its (cross-fitted) confidences; each region gets the share of its pixels
    in each face of that box as five extra features.
    """
    t = time.perf_counter()
    x2 = []
    for p, conf in zip(prepared, confs):
        if p.vp_image is None or p.size is None:
            raise WorkbenchError(f"prepared image {p.name!r} lacks vanishing points; prepare it "
                                 "again with this version of prepare_image")
        ranked = rank_candidates(p.vp_image, p.size[0], p.size[1], conf, p.ctx.line_maps,
                                 scorer, options)
        box = box_label_map_small(p.ctx, ranked.vp_image, ranked.refined)
        x2.append([np.column_stack([x, layout_region_features(seg, box)])
                   for x, seg in zip(p.region_x, p.ctx.segmentations)])
    log(f"re-estimation: first-pass boxes {time.perf_counter() - t:.1f} s")
    surface2 = fit_surface(prepared, train, x2)
    inner2 = {}
    for k in inner:
        inner2[k] = surface2 if train.inner_folds <= 1 else fit_surface(
            [p for p, f in zip(prepared, folds) if f != k], train,
            [x for x, f in zip(x2, folds) if f != k])
    feats = []
    for p, rx, k in zip(prepared, x2, folds):
        m = LayoutModel(inner2[k], _dummy_scorer(), options)
        conf2 = surface_confidences(p.ctx, m, rx)
        ch = grid_channels(conf2, p.ctx.line_maps, options.scoring)
        feats.append(p.candidate_features(ch, options))
    scorer2 = train_scorer(feats, [p.cand_loss for p in prepared], c=train.svm_c,
                           epochs=train.svm_epochs, rng=train.rng, feature_set=train.feature_set)
    log(f"re-estimation: trees + scorer {time.perf_counter() - t:.1f} s, train loss "
        f"{min(scorer2.history):.3f}")
    return surface2, scorer2


def train_layout_model(samples: Sequence, *, options: LayoutOptions | None = None,
                       train: TrainOptions | None = None, meta: dict | None = None,
                       log: Callable[[str], None] | None = None) -> LayoutModel:
    """Train a layout model.

    Parameters
    ----------
    samples : sequence of (name, image, fields, labels)
        ``image`` (H, W, 3) uint8 RGB; ``fields`` (H, W) empty-room face codes
        (FACE_CODES 1..5); ``labels`` (H, W) visible surface codes (1..6, 0 none).
    options : LayoutOptions, optional
    train : TrainOptions, optional
    meta : dict, optional
        Provenance written into the model file.
    log : callable, optional
        Progress messages.

    Returns
    -------
    LayoutModel
    """
    options = options or LayoutOptions()
    train = train or TrainOptions()
    rng = np.random.default_rng(train.rng)
    prepared = []
    for name, image, fields, labels in samples:
        p = prepare_image(image, fields, labels, options=options,
                          n_keep=train.candidates_per_image, rng=rng, name=name)
        if p is not None:
            prepared.append(p)
    return fit_model(prepared, options=options, train=train, meta=meta, log=log)
