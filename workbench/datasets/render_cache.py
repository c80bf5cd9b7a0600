"""A disk cache of rendered synthetic samples, shared by experiment processes.

The thesis reproduction trains and tests on the same synthetic data sets in many
tasks (training sizes, scene analysis, propagation), each in its own worker
process, and every task would otherwise render every image again: about 0.14 s for
an image and 0.13 s for a ground-truth cast at 640 x 480. With a cache folder set,
:class:`~workbench.datasets.synth.SynthDataset` renders each sample once and later
reads it back. The cache is off unless a folder is set with :func:`set_directory`
(the experiment runner does so for its worker processes) or the environment
variable ``WORKBENCH_RENDER_CACHE`` names one; off, nothing changes.

Entries of sample ``KEY`` (the SHA-1 of :func:`sample_key`), in ``DIR/SOURCE/KE/``
where ``SOURCE`` is the start of :func:`source_fingerprint` (so the entries of an
older renderer sit in a folder of their own, safe to delete):

``KEY.png``
    What ``ds.image(i)`` returns: lossless 8-bit RGB PNG, zlib level 1 (about
    0.37 MB at 640 x 480, 15 ms to write and 7 ms to read; a raw ``.npy`` is 0.92 MB
    for 0.3 ms, and both are over 20 times faster than rendering).
``KEY.ann.npz``
    What ``ds.annotation(i)`` returns (boxes, tags, polygons, corners, VPs): a JSON
    document stored as a ``uint8`` array plus the numeric arrays, no pickle.
``KEY.dense.npz``
    The dense maps of ``ds[i]`` and ``ds.extras(i)`` (``fields``, ``label_map``,
    ``depth``, ``wall_id``, ``instance_id``, ``faces``), integer maps deflated, depth
    stored (about 1.3 MB); written only when a caller asks for them.

The key holds the data set's whole identity (preset, seed, image size, every
option, the render options), the sample index, and a fingerprint of the
renderer's source files (:func:`source_fingerprint`), so changed rendering code
never reuses old entries. Writes are atomic (temp file + rename), so two processes
writing the same entry are safe; a truncated or corrupt entry is re-rendered and
overwritten, never trusted.

Examples
--------
>>> import tempfile
>>> from workbench.datasets import synth
>>> with tempfile.TemporaryDirectory() as d:
...     set_directory(d)
...     first = synth.load("rooms", n=1, seed=3, width=32, height=24).annotation(0)
...     again = synth.load("rooms", n=1, seed=3, width=32, height=24).annotation(0)
...     set_directory(None)
>>> again.extra == first.extra, counters()["annotation_hits"] >= 1
(True, True)
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import threading
import warnings
import zipfile
from collections import Counter
from dataclasses import fields
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from workbench.annotation import Annotation, Box, LayoutAnnotation
from workbench.errors import WorkbenchError
from workbench.fileio import CacheFolder, atomic_write_bytes

__all__ = ["ENV", "FORMAT", "set_directory", "directory", "source_fingerprint", "sample_key",
           "load_image", "save_image", "load_annotation", "save_annotation", "load_dense",
           "save_dense", "encode_annotation", "decode_annotation", "counters", "entry_paths"]

ENV = "WORKBENCH_RENDER_CACHE"
#: Version of the entry format; part of every key.
FORMAT = 1
_FOLDER = CacheFolder(ENV, what="render cache")
_COUNTS: Counter[str] = Counter()
_COUNT_LOCK = threading.Lock()
_DENSE = ("fields", "label_map", "depth", "wall_id", "instance_id", "faces")
_TAG = "__wb_"


def set_directory(path: str | os.PathLike[str] | None) -> None:
    """Use ``path`` as the cache folder in this process (``None``: fall back to the env var).

    The folder is created when the first entry is written.

    Raises
    ------
    WorkbenchError
        If ``path`` is an existing file.
    """
    _FOLDER.set(path)


def directory() -> Path | None:
    """The cache folder in use, or ``None`` when caching is off."""
    return _FOLDER.get()


def counters() -> dict[str, int]:
    """Process-wide counts of ``{image,annotation,dense}_{hits,misses}``, ``writes``,
    ``write_errors`` and ``corrupt`` entries (for reports and tests)."""
    with _COUNT_LOCK:
        return dict(_COUNTS)


def _count(name: str) -> None:
    with _COUNT_LOCK:
        _COUNTS[name] += 1


@cache
def source_fingerprint() -> str:
    """SHA-1 of the renderer's source and of the libraries that shape its pixels.

    Hashes every file of ``workbench/scene/`` (caches excluded),
    ``workbench/datasets/synth.py`` and ``workbench/annotation.py`` (path and bytes),
    and the numpy, numba and OpenCV versions. Computed once per process.
    """
    import cv2
    import numba

    root = Path(__file__).resolve().parents[1]  # the workbench package
    files = [p for p in sorted((root / "scene").rglob("*"))
             if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"]
    files += [root / "datasets" / "synth.py", root / "annotation.py"]
    h = hashlib.sha1()
    for p in files:
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(hashlib.sha1(p.read_bytes()).digest())
    h.update(repr((np.__version__, numba.__version__, cv2.__version__)).encode())
    return h.hexdigest()


def sample_key(identity: dict[str, Any], index: int) -> str:
    """The cache key of sample ``index`` of the data set described by ``identity``.

    Parameters
    ----------
    identity : dict
        JSON values that determine every sample (preset, seed, size, options, ...).
    index : int
        Sample index.

    Returns
    -------
    str
        40 hex digits: SHA-1 of the identity, the index, :data:`FORMAT` and
        :func:`source_fingerprint`.
    """
    doc = {"format": FORMAT, "source": source_fingerprint(), "dataset": identity,
           "index": int(index)}
    return hashlib.sha1(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def entry_paths(key: str) -> dict[str, Path] | None:
    """Paths of the ``image``, ``annotation`` and ``dense`` entries of ``key`` (``None``
    when caching is off), in the folder of the current renderer's source."""
    d = directory()
    if d is None:
        return None
    base = d / source_fingerprint()[:12] / key[:2] / key
    return {"image": base.with_suffix(".png"), "annotation": base.with_suffix(".ann.npz"),
            "dense": base.with_suffix(".dense.npz")}


def _write(path: Path, data: bytes) -> None:
    """Write one entry; a failure (disk full, no permission) warns and leaves the sample
    uncached rather than stopping the caller."""
    try:
        atomic_write_bytes(path, data, keep_previous=False)
    except WorkbenchError as e:
        _count("write_errors")
        warnings.warn(f"render cache: {e}; this sample stays uncached", RuntimeWarning,
                      stacklevel=3)
        return
    _count("writes")


def _read(kind: str, key: str) -> bytes | None:
    paths = entry_paths(key)
    if paths is None:
        return None
    try:
        data = paths[kind].read_bytes()
    except OSError:
        _count(f"{kind}_misses")
        return None
    return data


def _bad(kind: str, key: str) -> None:
    """Count a corrupt entry (the caller renders it again and overwrites it) and say so."""
    _count("corrupt")
    _count(f"{kind}_misses")
    paths = entry_paths(key)
    warnings.warn(f"render cache entry {paths[kind] if paths else key} is corrupt or of "
                  "another sample; rendering it again", RuntimeWarning, stacklevel=3)


# ---------------------------------------------------------------------------- images
def save_image(key: str, image: np.ndarray) -> None:
    """Store an ``(H, W, 3)`` uint8 RGB image under ``key`` (no-op when caching is off)."""
    import cv2

    paths = entry_paths(key)
    if paths is None:
        return
    bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if ok:
        _write(paths["image"], buf.tobytes())


def load_image(key: str, shape: tuple[int, int]) -> np.ndarray | None:
    """The cached ``(H, W, 3)`` uint8 RGB image of ``key``, or ``None`` (absent, corrupt,
    or not of ``shape = (H, W)``)."""
    import cv2

    data = _read("image", key)
    if data is None:
        return None
    try:
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:  # an empty file
        bgr = None
    if (bgr is None or bgr.dtype != np.uint8 or bgr.ndim != 3
            or bgr.shape != (*shape, 3)):
        _bad("image", key)
        return None
    _count("image_hits")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


# ---------------------------------------------------------------------------- JSON + arrays
class _Unencodable(TypeError):
    """A value this format cannot store exactly (the entry is then not written)."""


def _encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """JSON for ``value``; arrays (and numpy scalars) go to ``arrays`` by name."""
    if isinstance(value, (np.ndarray, np.generic)):  # before float: np.float64 is a float
        a = np.asarray(value)
        if a.dtype.hasobject:
            raise _Unencodable("object arrays are not stored")
        name = f"a{len(arrays)}"
        arrays[name] = a
        return {_TAG + ("array" if isinstance(value, np.ndarray) else "scalar"): name}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, tuple):
        return {_TAG + "tuple": [_encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) and not k.startswith(_TAG) for k in value):
            raise _Unencodable("dict keys must be strings")
        return {k: _encode(v, arrays) for k, v in value.items()}
    raise _Unencodable(f"cannot store a {type(value).__name__}")


def _decode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(value, list):
        return [_decode(v, arrays) for v in value]
    if isinstance(value, dict):
        if len(value) == 1:
            (k, v), = value.items()
            if k == _TAG + "array":
                return arrays[v]
            if k == _TAG + "scalar":
                return arrays[v][()]
            if k == _TAG + "tuple":
                return tuple(_decode(x, arrays) for x in v)
        return {k: _decode(v, arrays) for k, v in value.items()}
    return value


def _box_doc(b: Box) -> dict[str, Any]:
    """Every field of a box by name (``Box(**doc)`` rebuilds it; new fields follow)."""
    return {f.name: getattr(b, f.name) for f in fields(Box)}


def _npz(arrays: dict[str, np.ndarray], *, compress: bool) -> bytes:
    """An ``.npz`` (readable by ``np.load(allow_pickle=False)``), the same bytes for the
    same arrays. With ``compress`` integer maps are deflated (level 1: label and id maps
    shrink 100-fold in 1-2 ms); float maps (depth) are stored, as deflate saves 15 % of
    them for 30-40 ms at 640 x 480."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, a in arrays.items():
            a = np.asanyarray(a)
            member = io.BytesIO()
            np.lib.format.write_array(member, a, allow_pickle=False)
            deflate = compress and a.dtype.kind in "biu"
            z.writestr(zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0)),
                       member.getbuffer(), compresslevel=1 if deflate else None,
                       compress_type=zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED)
    return buf.getvalue()


def _unnpz(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {name: z[name] for name in z.files}


def _meta(doc: dict[str, Any]) -> np.ndarray:
    return np.frombuffer(json.dumps(doc).encode(), np.uint8)


def encode_annotation(annotation: Annotation, key: str = "") -> bytes:
    """The ``.ann.npz`` bytes of a sparse annotation (layout without dense maps).

    Raises ``TypeError`` for an ``extra`` value that cannot be stored exactly
    (anything but JSON values, tuples and numpy arrays / scalars).
    """
    arrays: dict[str, np.ndarray] = {}
    lay = annotation.layout
    layout = None if lay is None else {
        "polygons": dict(lay.polygons), "corners": lay.corners, "room_type": lay.room_type,
        "vp": lay.vp, "focal": lay.focal}
    doc = {"key": key, "file_name": annotation.file_name, "width": annotation.width,
           "height": annotation.height, "boxes": [_box_doc(b) for b in annotation.boxes],
           "layout": layout, "tags": annotation.tags, "extra": annotation.extra}
    enc = _encode(doc, arrays)
    return _npz({"meta": _meta(enc), **arrays}, compress=False)


def decode_annotation(data: bytes, key: str | None = None) -> Annotation:
    """The :class:`~workbench.annotation.Annotation` of :func:`encode_annotation` bytes.

    Raises ``ValueError`` (or a zip / key error) for corrupt data or, when ``key`` is
    given, an entry written under another key.
    """
    arrays = _unnpz(data)
    doc = _decode(json.loads(arrays.pop("meta").tobytes()), arrays)
    if key is not None and doc["key"] != key:
        raise ValueError("entry of another key")
    lay = doc["layout"]
    layout = None if lay is None else LayoutAnnotation(
        polygons=lay["polygons"], corners=lay["corners"], room_type=lay["room_type"],
        vp=lay["vp"], focal=lay["focal"])
    return Annotation(doc["file_name"], doc["width"], doc["height"],
                      boxes=[Box(**b) for b in doc["boxes"]], layout=layout,
                      tags=doc["tags"], extra=doc["extra"])


#: Whatever a damaged entry makes the readers raise (zlib.error, BadZipFile, KeyError,
#: ValueError, ...): an entry is a cache, never trusted, so any failure means "render".
_CORRUPT = (Exception,)


def save_annotation(key: str, annotation: Annotation) -> None:
    """Store a sparse annotation under ``key`` (no-op when caching is off, or when its
    ``extra`` fields cannot be stored exactly)."""
    paths = entry_paths(key)
    if paths is None:
        return
    try:
        data = encode_annotation(annotation, key)
    except _Unencodable:
        return
    _write(paths["annotation"], data)


def load_annotation(key: str) -> Annotation | None:
    """The cached sparse annotation of ``key``, or ``None`` (absent or corrupt)."""
    data = _read("annotation", key)
    if data is None:
        return None
    try:
        a = decode_annotation(data, key)
    except _CORRUPT:
        _bad("annotation", key)
        return None
    _count("annotation_hits")
    return a


# ---------------------------------------------------------------------------- dense maps
def save_dense(key: str, maps: dict[str, np.ndarray | None]) -> None:
    """Store the dense maps ``fields``, ``label_map``, ``depth``, ``wall_id``,
    ``instance_id``, ``faces`` (each ``(H, W)``) under ``key``; ``label_map`` that is the
    ``faces`` array is stored once. No-op when caching is off."""
    paths = entry_paths(key)
    if paths is None:
        return
    arrays = {k: maps[k] for k in _DENSE if maps.get(k) is not None}
    alias = maps.get("label_map") is not None and maps["label_map"] is maps.get("faces")
    if alias:
        del arrays["label_map"]
    meta = {"key": key, "present": sorted(k for k in _DENSE if maps.get(k) is not None),
            "label_map_is_faces": bool(alias)}
    _write(paths["dense"], _npz({"meta": _meta(meta), **arrays}, compress=True))


def load_dense(key: str, shape: tuple[int, int]) -> dict[str, np.ndarray | None] | None:
    """The cached dense maps of ``key`` (absent ones ``None``), or ``None`` (absent,
    corrupt, or not ``(H, W) = shape``)."""
    data = _read("dense", key)
    if data is None:
        return None
    try:
        arrays = _unnpz(data)
        meta = json.loads(arrays.pop("meta").tobytes())
        if meta["key"] != key:
            raise ValueError("entry of another key")
        if meta["label_map_is_faces"]:
            arrays["label_map"] = arrays["faces"]
        if sorted(arrays) != meta["present"] or any(a.shape != shape for a in arrays.values()):
            raise ValueError("maps missing or of another size")
    except _CORRUPT:
        _bad("dense", key)
        return None
    _count("dense_hits")
    return {k: arrays.get(k) for k in _DENSE}
