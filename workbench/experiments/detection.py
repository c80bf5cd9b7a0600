"""One detection task: train an ACF detector on one data set, evaluate it on another.

Every thesis experiment is a set of these tasks with different training data,
sizes and layout-prior modes. A task takes and returns plain JSON values, so it
can be cached by its configuration and run in another process or on a Dask
worker.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from workbench.annotation import Annotation, Box
from workbench.datasets.base import Dataset, ListDataset
from workbench.errors import WorkbenchError
from workbench.metrics.bootstrap import RankedMatches

__all__ = ["acf_options", "train_and_evaluate", "evaluate_detector_on", "summarise_eval",
           "relabel", "recover_layouts", "pin_layout_model", "load_pinned_layout_model",
           "LAYOUT_PRIORS"]

#: Layout-prior modes that need the room layout of every training and test image.
LAYOUT_PRIORS = ("overlay", "prior")

#: Points kept of each curve in a cached result (enough to plot, small to store).
CURVE_POINTS = 101


def _downsample(x: np.ndarray, n: int = CURVE_POINTS) -> list[float]:
    x = np.asarray(x, dtype=float)
    if x.size <= n:
        return [float(v) for v in x]
    idx = np.unique(np.linspace(0, x.size - 1, n).round().astype(int))
    return [float(v) for v in x[idx]]


def summarise_eval(ev: Any) -> dict[str, Any]:
    """A metrics.DetectionEval as a JSON dict (curves downsampled).

    ``matches`` keeps every ranked detection's image and match
    (:class:`workbench.metrics.bootstrap.RankedMatches`), which the report's
    bootstrap intervals need; a few kB per class and test set.
    """
    out: dict[str, Any] = {}
    for key in ("ap_voc", "ap_coco", "ap_matlab", "lamr", "lamr_matlab"):
        v = getattr(ev, key, None)
        out[key] = None if v is None or not np.isfinite(v) else float(v)
    for key in ("n_images", "n_gt", "n_det"):
        out[key] = int(getattr(ev, key, 0) or 0)
    n = max(len(np.atleast_1d(getattr(ev, "recall", []))), 1)
    idx = np.unique(np.linspace(0, n - 1, min(n, CURVE_POINTS)).round().astype(int))
    for key in ("precision", "recall", "fppi", "miss_rate"):
        v = np.asarray(getattr(ev, key, []), dtype=float)
        out[key] = [float(x) for x in v[idx]] if v.size == n and v.size else _downsample(v)
    if len(getattr(ev, "gt_per_image", ())):
        out["matches"] = RankedMatches.of(ev).to_json()
    return out


def relabel(dataset: Dataset, annotations: Sequence[Annotation], name: str) -> Dataset:
    """The same images with other annotations (e.g. labels propagated by a tracker)."""
    return ListDataset(list(annotations), dataset.image, name=name)


def acf_options(overrides: dict[str, Any] | None) -> Any:
    """:class:`workbench.acf.AcfOptions` with JSON overrides (lists back to tuples)."""
    from workbench.acf import AcfOptions

    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in (overrides or {}).items()}
    return AcfOptions(**kw)


def evaluate_detector_on(detector: Any, dataset: Dataset, classes: Sequence[str], *,
                         iou: float = 0.5, keep_samples: int = 0,
                         layouts: str = "recover") -> dict[str, Any]:
    """Run a detector over a data set and evaluate it per class.

    ``layouts="annotation"`` gives the overlay and prior modes each image's annotated
    layout (a rendered scene's exact label map) instead of recovering it; images
    without one are recovered as usual.

    Returns a JSON dict with ``per_class`` metrics, the detection time per image,
    and the boxes of the first ``keep_samples`` images (for the report's pictures).
    """
    from workbench.acf.evaluate import annotation_truth
    from workbench.acf.prior import annotated_layout
    from workbench.metrics import evaluate_detections

    if layouts not in ("recover", "annotation"):
        raise WorkbenchError(f"layouts must be 'recover' or 'annotation', got {layouts!r}")
    preds: list[list[Box]] = []
    gts: list[list[Box]] = []
    t0 = time.perf_counter()
    for i in range(len(dataset)):
        image = dataset.image(i)  # image first: a renderer then derives the annotation
        ann = dataset.annotation(i)
        layout = annotated_layout(ann) if layouts == "annotation" else None
        preds.append([b for b in detector.detect(image, layout=layout) if b.label in classes])
        gts.append(annotation_truth(ann, classes))  # bbGt ignore rule
    seconds = time.perf_counter() - t0
    evals = evaluate_detections(preds, gts, iou=iou, classes=list(classes))
    samples = [
        {"index": i, "pred": [[*b.xywh, b.label, b.score] for b in preds[i]],
         "gt": [[*b.xywh, b.label] for b in gts[i]]}
        for i in range(min(keep_samples, len(dataset)))
    ]
    return {
        "per_class": {c: summarise_eval(evals[c]) for c in classes if c in evals},
        "detect_seconds_per_image": seconds / max(len(dataset), 1),
        "samples": samples,
    }


def train_and_evaluate(
    *,
    train: str,
    test: str,
    classes: list[str],
    prior: str = "raw",
    acf: dict[str, Any] | None = None,
    seed: int = 0,
    train_indices: list[int] | None = None,
    test_indices: list[int] | None = None,
    keep_samples: int = 4,
    also_test: list[str] | None = None,
    layouts: str = "recover",
    layout_model: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Train on the data set ``train`` (a spec string), evaluate on ``test``.

    Parameters
    ----------
    train, test : str
        Dataset specs (``synth:doors?n=900&seed=0&visibility=full``, ``yolo:PATH``).
    classes : list of str
    prior : {"raw", "overlay", "prior"}
        Layout-prior mode of the detector.
    acf : dict, optional
        Fields of :class:`workbench.acf.AcfOptions` to override.
    train_indices, test_indices : list of int, optional
        Subsets (cross-validation folds).
    also_test : list of str, optional
        Further test sets (whole data sets) for the same trained detector: two
        experiments that train on the same data share one training
        (:func:`workbench.experiments.chapter6.share_training`). Their evaluations
        are under ``result["also"][spec]``, each with its ``n_test_images``.
        In ``prior`` mode the test set is also evaluated with the same detector's
        gating off (``result["ungated"]``, per class as in the result), so the report
        can say how much of the mode's effect the gate gives.
    layouts : {"recover", "annotation"}
        Where the overlay and prior modes take each image's layout from, in training
        and test alike: recovered by :func:`workbench.layout.recover` (default, what a
        photo gets) or the annotation's (a rendered scene's exact label map). With
        ``annotation`` the row says what the layout knowledge is worth when the layout
        is right, and its gap to ``recover`` what the recovery's errors cost.
    layout_model : dict, optional
        A layout model of one's own that recovers the layouts (:func:`pin_layout_model`:
        its path and fingerprint; refused if the file has changed since). None: the
        shipped model.
    """
    from workbench.acf import train_detector
    from workbench.datasets import load

    train_ds, test_ds = load(train), load(test)
    if train_indices is not None:
        train_ds = train_ds.subset(train_indices)
    if test_indices is not None:
        test_ds = test_ds.subset(test_indices)
    options = acf_options(acf)
    t0 = time.perf_counter()
    detector = train_detector(train_ds, classes=classes, options=options, prior=prior,
                              layouts=layouts, progress=False, rng=seed,
                              layout_model=load_pinned_layout_model(layout_model))
    train_seconds = time.perf_counter() - t0
    result = evaluate_detector_on(detector, test_ds, classes, keep_samples=keep_samples,
                                  layouts=layouts)
    if prior == "prior" and detector.options.gate:
        # the same detector without its gating: what the gate adds to the channels
        ungated = evaluate_detector_on(detector.with_options(gate=False), test_ds, classes,
                                       layouts=layouts)
        result["ungated"] = {k: ungated[k] for k in ("per_class", "detect_seconds_per_image")}
    if also_test:
        result["also"] = {}
        for spec in also_test:
            other = load(spec)
            result["also"][spec] = {
                **evaluate_detector_on(detector, other, classes, keep_samples=keep_samples,
                                       layouts=layouts),
                "n_test_images": len(other)}
    result.update(
        train=train, test=test, prior=prior, classes=classes,
        n_train_images=len(train_ds),
        n_train_boxes=sum(len([b for b in a.boxes if b.label in classes])
                          for a in train_ds.annotations()),
        n_test_images=len(test_ds),
        train_seconds=train_seconds,
        layouts=layouts,
    )
    if layout_model is not None:
        result["layout_model"] = detector.metadata.get("layout_model")
    if "thin" in detector.metadata:  # thin-object models (AcfOptions.thin_stretch)
        result["thin"] = detector.metadata["thin"]
    if detector.options.wall_views and detector.prior == "prior":  # AcfOptions.wall_views
        result["wall_views"] = list(detector.options.wall_view_classes or detector.classes)
    return result


def pin_layout_model(path: str | Path) -> dict[str, str]:
    """A layout model file pinned by its content: ``{"path": ..., "fingerprint": ...}``.

    Experiment tasks name their layout model this way, so a task's cache key changes
    when the file is retrained under the same name, and a task refuses a file that
    changed after the run was planned (:func:`load_pinned_layout_model`).

    Raises
    ------
    WorkbenchError
        The file is missing or not a layout model (the error names it).
    """
    from workbench.layout.model_io import load_model, model_fingerprint

    p = Path(path).resolve()
    return {"path": str(p), "fingerprint": model_fingerprint(load_model(p))}


def load_pinned_layout_model(pinned: dict[str, str] | None) -> Any:
    """The LayoutModel of :func:`pin_layout_model`'s reference (None: the shipped one)."""
    if pinned is None:
        return None
    from workbench.layout.model_io import load_model, model_fingerprint

    model = load_model(pinned["path"])
    found = model_fingerprint(model)
    if found != pinned["fingerprint"]:
        raise WorkbenchError(f"the layout model changed since this run was planned (fingerprint "
                             f"{found}, planned {pinned['fingerprint']}); "
                             f"start the run again", path=pinned["path"])
    return model


def recover_layouts(*, spec: str, indices: list[int],
                    layout_model: dict[str, str] | None = None) -> dict[str, Any]:
    """Recover the layout confidences of images ``indices`` of ``spec`` into the disk cache.

    The layout stage of a reproduction: the ``overlay`` and ``prior`` tasks of one
    case use the same images, so recovering them here first, in chunks spread over
    the workers, means each layout is recovered once instead of by both tasks at
    the same time. ``layout_model`` is the tasks' own layout model
    (:func:`pin_layout_model`; None: the shipped one). Needs the layout cache folder
    (:func:`workbench.acf.layout_cache.set_directory`); the result only counts.
    """
    from workbench.acf import layout_cache
    from workbench.acf.prior import recover_confidences
    from workbench.datasets import load

    if layout_cache.directory() is None:
        raise WorkbenchError("recover_layouts needs the layout cache folder; "
                             "set it with workbench.acf.layout_cache.set_directory")
    ds = load(spec)
    model = load_pinned_layout_model(layout_model)
    t0 = time.perf_counter()
    for i in indices:
        recover_confidences(ds.image(i), model=model)
    return {"spec": spec, "n_images": len(indices), "seconds": time.perf_counter() - t0}
