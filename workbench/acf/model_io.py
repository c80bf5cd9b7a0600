"""Detector files: ``NAME.npz`` (arrays) + ``NAME.json`` (metadata). Never pickle.

The JSON holds the format version, the options (``dataclasses.asdict``), the
classes, the prior mode, each aspect model's window and calibration, and the
training provenance; the ``.npz`` holds each model's tree arrays (and, for an
LDCF model, its ``filters`` (C, n_filter, w, w) float32 array; for a detector trained
on its own layout model, that model's arrays under ``layout_`` and its metadata
under ``"layout_model"`` in the JSON) and is read
with ``allow_pickle=False``. A file of a newer format version is refused; a
truncated or corrupt file raises :class:`~workbench.errors.WorkbenchError`.
"""

from __future__ import annotations

import io
import json
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from workbench.acf.boosting import BoostedTrees
from workbench.acf.detect import Detector, ShapeModel, base_channels
from workbench.acf.ldcf import check_filters
from workbench.acf.options import PRIOR_MODES, options_from_dict
from workbench.acf.regression import BoxRegressor
from workbench.acf.shapes import ShapeSpec
from workbench.acf.trees import tree_depth
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_bytes, atomic_write_text

__all__ = ["FORMAT", "FORMAT_VERSION", "save_detector", "load_detector", "default_model_path",
           "shipped_model_path", "SHIPPED_MODELS"]

FORMAT = "workbench.acf.detector"
FORMAT_VERSION = 1
#: Prefix of the embedded layout model's arrays in a detector's ``.npz``.
LAYOUT_PREFIX = "layout_"


def _paths(path: str | Path) -> tuple[Path, Path]:
    p = Path(path)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_suffix(".npz"), p.with_suffix(".json")


def save_detector(detector: Detector, path: str | Path) -> Path:
    """Write a detector to ``PATH.npz`` + ``PATH.json`` atomically; returns the .npz path."""
    npz_path, json_path = _paths(path)
    arrays: dict[str, np.ndarray] = {}
    models = []
    for k, m in enumerate(detector.models):
        arrays[f"m{k}_fids"] = m.trees.fids.astype(np.int32)
        arrays[f"m{k}_thrs"] = m.trees.thrs.astype(np.float32)
        arrays[f"m{k}_hs"] = m.trees.hs.astype(np.float32)
        arrays[f"m{k}_losses"] = m.trees.losses.astype(np.float64)
        models.append({"label": m.spec.label, "aspect": m.spec.aspect,
                       "model_ds": list(m.spec.model_ds), "model_ds_pad": list(m.spec.model_ds_pad),
                       "calibration": list(m.calibration), "n_weak": m.trees.n_weak,
                       "n_pos": m.n_pos, "n_neg": m.n_neg, "stretch": m.spec.stretch,
                       "member": m.member})
        if m.rejection is not None:  # rejection trace (optional; older files have none)
            arrays[f"m{k}_rejection"] = np.asarray(m.rejection, np.float32)
        if m.regressor is not None:  # box regression (optional; older files have none)
            r = m.regressor
            arrays[f"m{k}_reg_w"] = np.asarray(r.weights, np.float32)
            arrays[f"m{k}_reg_b"] = np.asarray(r.bias, np.float64)
            arrays[f"m{k}_reg_range"] = np.stack([r.lo, r.hi]).astype(np.float64)
            models[-1]["regressor"] = {"pool": int(r.pool), "n_train": int(r.n_train)}
    buf = io.BytesIO()
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "classes": detector.classes,
            "prior": detector.prior, "options": detector.options.to_dict(), "models": models,
            "metadata": detector.metadata}
    if detector.filters is not None:  # LDCF filters (optional; older files have none)
        arrays["filters"] = np.asarray(detector.filters, np.float32)
        meta["filters"] = {"array": "filters", "shape": list(detector.filters.shape)}
    if detector.layout_model is not None:  # its own layout model (optional, like filters)
        from workbench.layout.model_io import model_arrays, model_metadata

        arrays.update(model_arrays(detector.layout_model, LAYOUT_PREFIX))
        meta["layout_model"] = model_metadata(detector.layout_model)
    np.savez_compressed(buf, **arrays)
    npz_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(npz_path, buf.getvalue())
    atomic_write_text(json_path, json.dumps(_plain(meta), indent=1) + "\n")
    return npz_path


#: The models shipped in ``workbench/acf/models/``, by name: ``load_detector(NAME)``,
#: ``workbench detect --model NAME``. Their commands and data are in their JSON.
SHIPPED_MODELS: dict[str, str] = {
    "default": "doors, text plates and signs; the layout prior with line channels, three "
               "voting members (a layout recovered per image, about 0.2 s at 640 x 480)",
    "fast": "doors, text plates and signs; raw images (the speed benchmark's model, "
            "0.3x HOG)",
}


def shipped_model_path(name: str = "default") -> Path:
    """The ``.npz`` of a shipped model (:data:`SHIPPED_MODELS`)."""
    if name not in SHIPPED_MODELS:
        raise WorkbenchError(f"no shipped detector {name!r}; shipped are "
                             f"{', '.join(SHIPPED_MODELS)}")
    return Path(str(resources.files("workbench.acf") / "models" / f"{name}.npz"))


def default_model_path() -> Path:
    """The shipped door/text/sign model ``default`` (``workbench/acf/models/default.npz``)."""
    return shipped_model_path("default")


def _resolve(path: str | Path | None) -> Path:
    """A file path, or a shipped model's for None or a bare shipped name not on disk."""
    if path is None:
        return default_model_path()
    if isinstance(path, str) and path in SHIPPED_MODELS and not _paths(path)[0].exists():
        return shipped_model_path(path)
    return Path(path)


def load_detector(path: str | Path | None = None) -> Detector:
    """Read a detector saved by :func:`save_detector`.

    ``path`` is a model file (``.npz``, ``.json`` or neither), the name of a shipped
    model (:data:`SHIPPED_MODELS`: ``"default"``, ``"fast"``; a file of that name in
    the working folder wins), or None for the shipped ``default``.

    Raises
    ------
    WorkbenchError
        Missing, truncated or corrupt files, another format, a newer format version.
    """
    npz_path, json_path = _paths(_resolve(path))
    for p in (npz_path, json_path):
        if not p.is_file():
            raise WorkbenchError("detector file not found; train one with `workbench "
                                 "train-detector` or pass the .npz of a saved model", path=p)
    try:
        meta = json.loads(json_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise WorkbenchError(f"not a readable detector metadata file ({e}); re-save the model",
                             path=json_path) from e
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise WorkbenchError(f"not a {FORMAT} file", path=json_path)
    version = meta.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise WorkbenchError(f"detector format version {version} is newer than this workbench "
                             f"reads ({FORMAT_VERSION}); upgrade the workbench", path=json_path)
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise WorkbenchError(f"truncated or corrupt detector arrays ({e}); re-train or copy the "
                             f"file again", path=npz_path) from e
    try:
        options = options_from_dict(meta["options"], path=str(json_path))
        prior = meta["prior"]
        if prior not in PRIOR_MODES:
            raise WorkbenchError(f"unknown prior mode {prior!r}", path=json_path)
        filters = arrays.get("filters")
        if (filters is None) != (options.filters is None):
            raise WorkbenchError(f"the options' LDCF filters are {options.filters!r} but the "
                                 f"arrays {'lack' if filters is None else 'hold'} a 'filters' "
                                 f"array; re-save the model", path=npz_path)
        n_chns = base_channels(options, prior)
        shrink = options.channels.shrink
        if filters is not None:
            check_filters(filters, n_channels=n_chns)
            filters = filters.astype(np.float32)
            n_chns *= filters.shape[1]
            shrink *= 2
        models = []
        members = _members(meta, json_path)
        for k, m in enumerate(meta["models"]):
            trees = BoostedTrees(arrays[f"m{k}_fids"], arrays[f"m{k}_thrs"], arrays[f"m{k}_hs"],
                                 arrays[f"m{k}_losses"])
            spec = ShapeSpec(m["label"], float(m["aspect"]), tuple(m["model_ds"]),
                             tuple(m["model_ds_pad"]), float(m.get("stretch", 1.0)))
            if not np.isfinite(spec.stretch) or spec.stretch < 1:
                raise WorkbenchError(f"model {k} has stretch {spec.stretch}; it must be a "
                                     f"number >= 1", path=json_path)
            if not _complete_trees(trees):
                raise WorkbenchError(f"model {k} arrays have the wrong shape: fids "
                                     f"{trees.fids.shape}, thrs {trees.thrs.shape}, hs "
                                     f"{trees.hs.shape} are not complete trees (T, 2**d - 1) "
                                     f"and (T, 2**d)", path=npz_path)
            n_feat = n_chns * (spec.model_ds_pad[0] // shrink) * (spec.model_ds_pad[1] // shrink)
            if trees.fids.size and (trees.fids.min() < 0 or trees.fids.max() >= n_feat):
                raise WorkbenchError(f"model {k} feature indices out of range", path=npz_path)
            rejection = arrays.get(f"m{k}_rejection")
            if rejection is not None and rejection.shape != (trees.n_weak,):
                raise WorkbenchError(f"model {k} rejection trace has shape {rejection.shape}, "
                                     f"not ({trees.n_weak},)", path=npz_path)
            models.append(ShapeModel(spec, trees, tuple(m["calibration"]), int(m.get("n_pos", 0)),
                                     int(m.get("n_neg", 0)),
                                     _load_regressor(m, k, arrays, spec, n_feat, shrink,
                                                     npz_path),
                                     rejection, members[k]))
        return Detector(list(meta["classes"]), models, options, prior,
                        dict(meta.get("metadata", {})), filters=filters,
                        layout_model=_load_layout_model(meta, arrays, npz_path, json_path))
    except (KeyError, TypeError, ValueError) as e:
        raise WorkbenchError(f"malformed detector file (missing or bad field {e}); re-save the "
                             f"model", path=json_path) from e


def _members(meta: dict, json_path: Path) -> list[int]:
    """The ensemble member of each model: its ``member`` field, or for files from before
    the field the member counts of ``metadata["ensemble"]`` (models past them, e.g. thin
    models added after pooling, are member 0).
    """
    models = meta["models"]
    if all("member" in m for m in models):
        members = [int(m["member"]) for m in models]
        if members and min(members) < 0:
            raise WorkbenchError(f"model member indices must be >= 0, got {min(members)}",
                                 path=json_path)
        return members
    counts = [int(e.get("n_models", 0)) for e in meta.get("metadata", {}).get("ensemble", [])]
    if len(counts) < 2 or sum(counts) > len(models):
        return [0] * len(models)
    members = [j for j, n in enumerate(counts) for _ in range(n)]
    return members + [0] * (len(models) - len(members))


def _load_layout_model(meta: dict, arrays: dict[str, np.ndarray], npz_path: Path,
                       json_path: Path) -> Any:
    """The detector's own layout model, or None (the shipped one) for files without one."""
    if "layout_model" not in meta:
        if any(k.startswith(LAYOUT_PREFIX) for k in arrays):
            raise WorkbenchError("the arrays hold a layout model but the metadata has no "
                                 "'layout_model' entry; re-save the model", path=npz_path)
        return None
    from workbench.layout.model_io import model_from_arrays

    return model_from_arrays(arrays, meta["layout_model"], prefix=LAYOUT_PREFIX, path=npz_path,
                             meta_path=json_path)


def _load_regressor(m: dict, k: int, arrays: dict[str, np.ndarray], spec: ShapeSpec,
                    n_feat: int, shrink: int, npz_path: Path) -> BoxRegressor | None:
    """The box regressor of model ``k``, or None for files without one."""
    info = m.get("regressor")
    if info is None:
        return None
    try:
        w, b, rng = arrays[f"m{k}_reg_w"], arrays[f"m{k}_reg_b"], arrays[f"m{k}_reg_range"]
    except KeyError as e:
        raise WorkbenchError(f"model {k} has a box regressor in its metadata but its arrays "
                             f"are missing ({e}); re-save the model", path=npz_path) from e
    pool = int(info["pool"])
    if pool < 1:
        raise WorkbenchError(f"model {k} box regressor pool must be >= 1, got {pool}",
                             path=npz_path)
    mh, mw = spec.model_ds_pad[0] // shrink, spec.model_ds_pad[1] // shrink
    n_pooled = n_feat // (mh * mw) * (-(-mh // pool)) * (-(-mw // pool))
    if w.shape != (n_pooled, 4) or b.shape != (4,) or rng.shape != (2, 4):
        raise WorkbenchError(f"model {k} box regressor arrays have the wrong shape",
                             path=npz_path)
    return BoxRegressor(w.astype(np.float32), b.astype(np.float64), rng[0].astype(np.float64),
                        rng[1].astype(np.float64), pool, int(info.get("n_train", 0)))


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _complete_trees(trees: BoostedTrees) -> bool:
    """Whether the tree arrays are T complete trees: nodes (T, 2**d - 1), leaves (T, 2**d)."""
    f, t, h = trees.fids, trees.thrs, trees.hs
    if f.ndim != 2 or t.shape != f.shape or h.ndim != 2 or h.shape != (f.shape[0], f.shape[1] + 1):
        return False
    try:
        tree_depth(f)
    except ValueError:
        return False
    return True
