"""Layout models as ``.npz`` arrays + JSON metadata (never pickle).

A model is two files side by side: ``NAME.npz`` (the surface-label trees and the
layout scorer as plain arrays, loaded with ``allow_pickle=False``) and
``NAME.json`` (format version, the options via :func:`dataclasses.asdict`, the
training data provenance, and the command that rebuilt it).
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import zipfile
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_bytes, atomic_write_json, read_json
from workbench.layout.options import LayoutOptions, options_from_dict
from workbench.layout.scoring import ScorerFit
from workbench.layout.trees import BoostedTrees

__all__ = ["LayoutModel", "load_model", "save_model", "model_arrays", "model_metadata",
           "model_from_arrays", "model_fingerprint", "FORMAT_VERSION", "DEFAULT_MODEL"]

FORMAT_VERSION = 1
DEFAULT_MODEL = Path(__file__).resolve().parent / "models" / "default.npz"


@dataclass
class LayoutModel:
    """A trained layout model.

    Attributes
    ----------
    surface : BoostedTrees
        Region classifier over :data:`~workbench.layout.surface.FEATURE_NAMES`;
        classes are FACE_CODES 1..6.
    scorer : ScorerFit
        Linear candidate scorer.
    options : LayoutOptions
        The options the model was trained with (and is used with by default).
    meta : dict
        Provenance: data specs, counts, command, training figures.
    surface2 : BoostedTrees or None
        Re-estimation trees over the region features plus the share of the
        region in each face of the first-pass box (Hedau et al. 2009, sec. 4);
        None for single-pass models.
    scorer2 : ScorerFit or None
        Candidate scorer over the re-estimated confidences.
    """

    surface: BoostedTrees
    scorer: ScorerFit
    options: LayoutOptions = field(default_factory=LayoutOptions)
    meta: dict[str, Any] = field(default_factory=dict)
    surface2: BoostedTrees | None = None
    scorer2: ScorerFit | None = None


def _json_path(path: Path) -> Path:
    return path.with_suffix(".json")


def model_arrays(model: LayoutModel, prefix: str = "") -> dict[str, np.ndarray]:
    """The model's arrays, as saved in its ``.npz`` (names after ``prefix``).

    A detector trained on this model's layouts keeps them under ``prefix``
    ``"layout_"`` in its own file (:mod:`workbench.acf.model_io`).
    """
    arrays = model.surface.to_arrays("surface_")
    arrays.update(scorer_weights=model.scorer.weights, scorer_mean=model.scorer.mean,
                  scorer_std=model.scorer.std,
                  scorer_feature_set=np.array(model.scorer.feature_set, np.int64))
    if model.surface2 is not None and model.scorer2 is not None:
        arrays.update(model.surface2.to_arrays("surface2_"))
        arrays.update(scorer2_weights=model.scorer2.weights, scorer2_mean=model.scorer2.mean,
                      scorer2_std=model.scorer2.std,
                      scorer2_feature_set=np.array(model.scorer2.feature_set, np.int64))
    return {prefix + k: np.asarray(v) for k, v in arrays.items()}


def model_metadata(model: LayoutModel) -> dict[str, Any]:
    """The model's JSON metadata: format, version, options and provenance."""
    meta = {"format": "workbench.layout", "format_version": FORMAT_VERSION,
            "options": dataclasses.asdict(model.options), **{k: v for k, v in model.meta.items()
                                                           if k not in ("format", "options")}}
    meta["format_version"] = FORMAT_VERSION
    return meta


def model_fingerprint(model: LayoutModel) -> str:
    """SHA-1 (16 hex digits) of the model's arrays and options: what its layouts depend on.

    Two models with the same trees, scorers and options have the same fingerprint,
    wherever they were loaded from; the provenance in ``meta`` does not count.
    """
    h = hashlib.sha1()
    for name, a in sorted(model_arrays(model).items()):
        a = np.ascontiguousarray(a)
        h.update(repr((name, a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    h.update(json.dumps(dataclasses.asdict(model.options), sort_keys=True).encode())
    return h.hexdigest()[:16]


def save_model(model: LayoutModel, path: str | PathLike[str]) -> Path:
    """Write ``path`` (.npz) and its ``.json`` sidecar atomically."""
    p = Path(path)
    if p.suffix != ".npz":
        raise WorkbenchError("a layout model file must end in .npz", path=p)
    buf = io.BytesIO()
    np.savez_compressed(buf, **model_arrays(model))
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(p, buf.getvalue(), keep_previous=False)
    atomic_write_json(_json_path(p), model_metadata(model), keep_previous=False)
    for f in (p, _json_path(p)):  # model files are shared data: readable by everyone
        f.chmod(0o644)
    return p


def load_model(path: str | PathLike[str] | None = None) -> LayoutModel:
    """Load a layout model; ``None`` loads the default model shipped in the package.

    Parameters
    ----------
    path : path, optional
        ``NAME.npz`` (its ``NAME.json`` must sit beside it).

    Returns
    -------
    LayoutModel

    Raises
    ------
    WorkbenchError
        Missing or corrupt files, or a format version newer than this code reads.

    Examples
    --------
    >>> m = load_model()
    >>> m.meta["format_version"] <= FORMAT_VERSION
    True
    """
    p = Path(path) if path is not None else DEFAULT_MODEL
    if not p.is_file():
        fix = ("rebuild it with `workbench train-layout ... --out " + str(p) + "`"
               if path is None else "check the path or train one with `workbench train-layout`")
        raise WorkbenchError(f"layout model not found; {fix}", path=p)
    jp = _json_path(p)
    if not jp.is_file():
        raise WorkbenchError(f"model metadata {jp.name} missing beside the .npz; copy both files",
                             path=p)
    meta = read_json(jp)
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise WorkbenchError(f"corrupt layout model ({e}); retrain with `workbench "
                             "train-layout`", path=p) from e
    return model_from_arrays(arrays, meta, path=p, meta_path=jp)


def model_from_arrays(arrays: dict[str, np.ndarray], meta: Any, *, prefix: str = "",
                      path: str | PathLike[str] | None = None,
                      meta_path: str | PathLike[str] | None = None) -> LayoutModel:
    """A model from its arrays (names after ``prefix``) and JSON metadata.

    Raises
    ------
    WorkbenchError
        Not a layout model's metadata, a newer format version, or missing or
        malformed arrays; the error names ``meta_path`` / ``path``.
    """
    jp = path if meta_path is None else meta_path
    if not isinstance(meta, dict) or meta.get("format") != "workbench.layout":
        raise WorkbenchError("not a workbench layout model (format field missing)", path=jp)
    version = meta.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise WorkbenchError(f"model format version {version!r} is newer than this workbench "
                             f"reads ({FORMAT_VERSION}); upgrade scene-workbench", path=jp)
    arrays = {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
    try:
        surface = BoostedTrees.from_arrays(arrays, "surface_")
        scorer, scorer2, surface2 = _scorer(arrays, "scorer_"), None, None
        if "scorer2_weights" in arrays:
            surface2 = BoostedTrees.from_arrays(arrays, "surface2_")
            scorer2 = _scorer(arrays, "scorer2_")
    except (KeyError, ValueError, TypeError) as e:
        raise WorkbenchError(f"corrupt layout model ({e!r} in the {prefix or 'model '}arrays); "
                             "retrain with `workbench train-layout`", path=path) from e
    options = options_from_dict(meta.get("options", {}))
    return LayoutModel(surface, scorer, options, meta, surface2, scorer2)


def _scorer(arrays: dict, prefix: str) -> ScorerFit:
    fs = int(arrays[prefix + "feature_set"]) if prefix + "feature_set" in arrays else 0
    return ScorerFit(arrays[prefix + "weights"], arrays[prefix + "mean"], arrays[prefix + "std"],
                     [], fs)
