"""Evaluation of layouts (Hedau protocol, cross-validated) and of vanishing points.

Layout figures use :mod:`workbench.metrics.layout`: Hedau's pixel error (the
ground truth is the empty-room ``fields`` map), LSUN's pixel error (faces
matched one-to-one) and the corner error (key points where three regions meet,
from :func:`workbench.datasets.hedau.corners_from_face_map` on both maps).
Vanishing points use :mod:`workbench.metrics.vp` (Hungarian, sign-agnostic
angular error; horizon error over the image height; AUC up to 0.25).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from workbench.datasets.hedau import corners_from_face_map
from workbench.errors import WorkbenchError
from workbench.layout.lines import detect_lines
from workbench.layout.model_io import LayoutModel
from workbench.layout.options import LayoutOptions
from workbench.layout.recover import recover
from workbench.layout.train import TrainOptions, fit_model, prepare_image
from workbench.layout.vanishing import estimate_vanishing_points
from workbench.metrics.layout import corner_error, hedau_pixel_error, lsun_pixel_error
from workbench.metrics.vp import cumulative_auc, horizon_error, horizon_line, vp_angular_errors

__all__ = ["LayoutEvaluation", "VPEvaluation", "layout_samples", "evaluate_layout",
           "cross_validate_layout", "evaluate_vp"]


@dataclass
class LayoutEvaluation:
    """Layout errors over a data set (fractions; ``per_image`` has one dict per image)."""

    hedau_pixel_error: float
    lsun_pixel_error: float
    corner_error: float
    n_images: int
    n_not_found: int
    per_image: list = field(default_factory=list)
    folds: int = 0
    seconds: float = 0.0
    hedau_pixel_error_single_pass: float | None = None


@dataclass
class VPEvaluation:
    """Vanishing-point errors over a data set."""

    median_angular_error_deg: float
    mean_angular_error_deg: float
    within_2deg: float
    within_5deg: float
    within_10deg: float
    horizon_auc: float
    median_focal_error: float
    n_images: int
    per_image: list = field(default_factory=list)
    seconds: float = 0.0


def layout_samples(ds) -> Iterator[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """``(name, image, fields, labels)`` of a data set with layout annotations."""
    for i in range(len(ds)):
        a = ds.annotation(i)
        if a.layout is None:
            raise WorkbenchError(f"sample {i} ({a.file_name}) has no layout annotation; use a "
                                 "data set with room layouts (hedau:, synth:rooms, lsun:)")
        fields = a.layout.fields
        if fields is None:
            fields = a.layout.face_map(a.width, a.height)
        labels = a.layout.label_map if a.layout.label_map is not None else fields
        yield a.file_name, ds.image(i), np.asarray(fields), np.asarray(labels)


def _score_one(name: str, label_map: np.ndarray, fields: np.ndarray, found: bool,
               result=None) -> dict:
    h, w = fields.shape
    gt_corners = corners_from_face_map(fields)
    pred_corners = corners_from_face_map(label_map) if found else np.zeros((0, 2))
    row = {
        "image": name, "found": bool(found),
        "hedau_pixel_error": hedau_pixel_error(label_map, fields).error,
        "lsun_pixel_error": lsun_pixel_error(label_map, fields).error,
        "corner_error": corner_error(pred_corners, gt_corners, w, h).error,
    }
    # the same image's first-pass box (before re-estimation), for the on/off comparison
    row["hedau_pixel_error_single_pass"] = row["hedau_pixel_error"]
    if result is not None and result.found and result.first_pass is not None:
        from workbench.layout.candidates import label_grid

        yy, xx = np.mgrid[0:h, 0:w]
        vp = (result.first_pass_vp_image if result.first_pass_vp_image is not None
              else result.vp_image)
        lm = label_grid(vp, result.first_pass[None],
                        np.column_stack([xx.ravel(), yy.ravel()]).astype(float))[0]
        row["hedau_pixel_error_single_pass"] = hedau_pixel_error(lm.reshape(h, w),
                                                                 fields).error
    return row


def _summary(rows: list, folds: int, seconds: float) -> LayoutEvaluation:
    if not rows:
        raise WorkbenchError("no images to evaluate")
    return LayoutEvaluation(
        float(np.mean([r["hedau_pixel_error"] for r in rows])),
        float(np.mean([r["lsun_pixel_error"] for r in rows])),
        float(np.mean([r["corner_error"] for r in rows])),
        len(rows), sum(not r["found"] for r in rows), rows, folds, seconds,
        float(np.mean([r.get("hedau_pixel_error_single_pass", r["hedau_pixel_error"])
                       for r in rows])))


def evaluate_layout(samples, model: LayoutModel, *, log: Callable[[str], None] | None = None
                    ) -> LayoutEvaluation:
    """Run :func:`recover` on ``(name, image, fields, labels)`` samples and score it."""
    t = time.perf_counter()
    rows = []
    for name, image, fields, _ in samples:
        r = recover(image, model=model)
        rows.append(_score_one(name, r.label_map, fields, r.found, r))
        if log:
            log(f"{name}: hedau pixel error {rows[-1]['hedau_pixel_error']:.3f}")
    return _summary(rows, 0, time.perf_counter() - t)


def cross_validate_layout(samples: Sequence, *, folds: int = 5,
                          options: LayoutOptions | None = None,
                          train: TrainOptions | None = None,
                          log: Callable[[str], None] | None = None,
                          final_model: bool = False,
                          on_final: Callable[[LayoutModel], None] | None = None):
    """K-fold cross-validation: image ``i`` is tested by the model trained without fold ``i % K``.

    Parameters
    ----------
    samples : sequence of (name, image, fields, labels)
    folds : int
        At least 2.
    options, train : optional
    log : callable, optional
    final_model : bool
        Also fit a model on all samples (sharing the per-image preparation) and
        return ``(evaluation, model)``. It is fit first, before the folds.
    on_final : callable, optional
        Called with the final model as soon as it is fit (e.g. to save it).

    Returns
    -------
    LayoutEvaluation, or (LayoutEvaluation, LayoutModel) with ``final_model``
        Every image evaluated once, by a model that never saw it.
    """
    if folds < 2:
        raise WorkbenchError(f"folds must be >= 2, got {folds}")
    options = options or LayoutOptions()
    train = train or TrainOptions()
    log = log or (lambda s: None)
    t0 = time.perf_counter()
    samples = list(samples)
    rng = np.random.default_rng(train.rng)
    prepared = []
    for name, image, fields, labels in samples:
        prepared.append(prepare_image(image, fields, labels, options=options,
                                      n_keep=train.candidates_per_image, rng=rng, name=name))
    log(f"prepared {len(samples)} images in {time.perf_counter() - t0:.0f} s")
    final = None
    if final_model:
        final = fit_model([p for p in prepared if p is not None], options=options, train=train,
                          log=log)
        if on_final is not None:
            on_final(final)
    rows = [None] * len(samples)
    # the fold models are only tested: fit the re-estimation stage only if it is used
    fold_train = dataclasses.replace(train, reestimate=train.reestimate and options.reestimate)
    for k in range(folds):
        trn = [p for i, p in enumerate(prepared) if i % folds != k and p is not None]
        model = fit_model(trn, options=options, train=fold_train, log=log)
        for i in range(k, len(samples), folds):
            name, image, fields, _ = samples[i]
            r = recover(image, model=model)
            rows[i] = _score_one(name, r.label_map, fields, r.found, r)
            rows[i]["fold"] = k
        done = [r for r in rows if r is not None]
        log(f"fold {k + 1}/{folds}: running hedau pixel error "
            f"{np.mean([r['hedau_pixel_error'] for r in done]):.4f}")
    res = _summary(rows, folds, time.perf_counter() - t0)
    return (res, final) if final_model else res


def evaluate_vp(ds, *, known_focal: bool = False, options: LayoutOptions | None = None
                ) -> VPEvaluation:
    """Vanishing-point errors on a data set whose annotations carry ``layout.vp``.

    Parameters
    ----------
    ds : Dataset
        E.g. ``workbench.datasets.load("yorkurban:DIR")``.
    known_focal : bool
        Give the true focal length to the estimator (default: estimate it).
    options : LayoutOptions, optional
    """
    options = options or LayoutOptions()
    t = time.perf_counter()
    rows = []
    for i in range(len(ds)):
        a = ds.annotation(i)
        if a.layout is None or a.layout.vp is None:
            raise WorkbenchError(f"sample {i} ({a.file_name}) has no vanishing points; use "
                                 "yorkurban:DIR")
        image = ds.image(i)
        h, w = image.shape[:2]
        pp = tuple(a.extra.get("pp", (w / 2.0, h / 2.0)))
        f_gt = a.layout.focal or float(max(h, w))
        segs = detect_lines(image, options=options.lines)
        vps = estimate_vanishing_points(segs.segments, (h, w), principal_point=pp,
                                        focal=f_gt if known_focal else None,
                                        options=options.vanishing)
        err = vp_angular_errors(vps.directions, np.asarray(a.layout.vp)).errors_deg
        gt_vert = np.asarray(a.layout.vp)[0]
        hor = horizon_error(horizon_line(vps.directions[0], vps.focal, pp),
                            horizon_line(gt_vert, f_gt, pp), w, h)
        rows.append({"image": a.file_name, "errors_deg": [float(e) for e in err],
                     "horizon_error": hor, "focal": vps.focal, "focal_gt": f_gt,
                     "found": vps.found})
    errs = np.concatenate([r["errors_deg"] for r in rows])
    errs = np.where(np.isfinite(errs), errs, 90.0)
    return VPEvaluation(
        float(np.median(errs)), float(np.mean(errs)), float(np.mean(errs <= 2)),
        float(np.mean(errs <= 5)), float(np.mean(errs <= 10)),
        cumulative_auc(np.array([r["horizon_error"] for r in rows])),
        float(np.median([abs(r["focal"] - r["focal_gt"]) / r["focal_gt"] for r in rows])),
        len(rows), rows, time.perf_counter() - t)
