"""A disk cache of recovered layout confidences, shared by experiment processes.

The ``overlay`` and ``prior`` modes need the room layout of every training and
test image (:func:`workbench.acf.prior.recover_confidences`). In the thesis
reproduction the same images are used by both modes, so recovering each layout
once and keeping it on disk halves the largest cost of those experiments. The
cache is off unless a folder is set with :func:`set_directory` (the experiment
runner does so for its worker processes) or the environment variable
``WORKBENCH_LAYOUT_CACHE`` names one.

An entry is keyed by the SHA-1 of the image bytes and of the layout model (the
shipped model's file, or the arrays of a model a detector was trained with), so a
retrained model never reuses old layouts. Entries are float16 confidences
in a compressed ``.npz`` (about 0.25 MB at 640 x 480); a corrupt entry is
recomputed and overwritten, never trusted.
"""

from __future__ import annotations

import hashlib
import weakref
import zipfile
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from workbench.fileio import CacheFolder, atomic_write_bytes

__all__ = ["directory", "set_directory", "load", "save", "key", "model_fingerprint",
           "layout_model_fingerprint"]

ENV = "WORKBENCH_LAYOUT_CACHE"
_FOLDER = CacheFolder(ENV, what="layout cache")


def set_directory(path: str | Path | None) -> None:
    """Use ``path`` as the cache folder in this process (``None``: fall back to the env var)."""
    _FOLDER.set(path)


def directory() -> Path | None:
    """The cache folder in use, or ``None`` when caching is off."""
    return _FOLDER.get()


@cache
def model_fingerprint() -> str:
    """SHA-1 of the default layout model file (what ``recover`` uses by default)."""
    from workbench.layout import model_io

    path = Path(model_io.__file__).parent / "models" / "default.npz"
    digest = hashlib.sha1(path.read_bytes() if path.exists() else b"no model")
    return digest.hexdigest()[:16]


_FINGERPRINTS: dict[int, tuple[weakref.ref, str]] = {}


def layout_model_fingerprint(model: Any = None) -> str:
    """Fingerprint of the layout model that recovers the layouts.

    ``None`` is the shipped model (:func:`model_fingerprint`, its file's SHA-1);
    a :class:`~workbench.layout.LayoutModel` is fingerprinted by its arrays and
    options (:func:`workbench.layout.model_io.model_fingerprint`), once per object.
    """
    if model is None:
        return model_fingerprint()
    hit = _FINGERPRINTS.get(id(model))
    if hit is not None and hit[0]() is model:
        return hit[1]
    from workbench.layout.model_io import model_fingerprint as fingerprint

    fp = fingerprint(model)
    _FINGERPRINTS[id(model)] = (weakref.ref(model), fp)
    return fp


def key(image: np.ndarray, model: Any = None) -> str:
    """Cache key of one image: SHA-1 of its bytes and shape plus the layout model's fingerprint.

    ``model`` None (the shipped layout model) gives the keys of every cache made
    before detectors could carry their own layout model.
    """
    a = np.ascontiguousarray(image)
    h = hashlib.sha1(a.tobytes())
    h.update(repr((a.shape, a.dtype.str, layout_model_fingerprint(model))).encode())
    return h.hexdigest()


def _path(k: str) -> Path | None:
    d = directory()
    return None if d is None else d / k[:2] / f"{k}.npz"


def load(k: str) -> np.ndarray | None:
    """The cached (H, W, 6) float16 confidences for key ``k``, or ``None``."""
    p = _path(k)
    if p is None or not p.exists():
        return None
    try:
        with np.load(p, allow_pickle=False) as z:
            conf = z["conf"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None  # corrupt or truncated: recomputed by the caller
    if conf.ndim != 3 or conf.shape[2] != 6:
        return None
    return conf


def save(k: str, conf: np.ndarray) -> None:
    """Store confidences under key ``k`` (no-op when caching is off)."""
    p = _path(k)
    if p is None:
        return
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, conf=np.asarray(conf, dtype=np.float16))
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(p, buf.getvalue(), keep_previous=False)
