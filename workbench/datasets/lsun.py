"""LSUN room layout ground truth: room type (0..10) and corner key points.

The LSUN toolkit ships one MATLAB file per split (``training.mat``,
``validation.mat``, ``testing.mat``) holding a 1 x N struct array named like the
split, with fields

``image``       image name (``ROOT/images/NAME.jpg``)
``scene``       scene category (``bedroom``, ``living_room``, ...)
``type``        layout type 0..10 (absent in the test split)
``point``       (K, 2) key points ``(x, y)`` in pixels, in the type's fixed order
``resolution``  image size ``[height, width]``

We also read and write a JSON variant with the same fields, used by the tests
and for exchange::

    {"format": "lsun-room-layout", "images": [{"image": "NAME", "scene": "bedroom",
      "type": 5, "point": [[x, y], ...], "resolution": [H, W]}]}

Key points are stored unchanged in ``LayoutAnnotation.corners`` (their order is
the type's order, which corner error needs), the type in
``LayoutAnnotation.room_type`` and the scene in ``Annotation.tags``. Face
polygons are not derived from the type (not done).

References
----------
Y. Zhang et al., "Large-scale Scene Understanding Challenge: Room Layout
Estimation", LSUN workshop, CVPR 2015/2016.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.annotation import Annotation, LayoutAnnotation
from workbench.datasets._common import FileDataset, image_size
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_json, read_json

__all__ = ["load_lsun", "write_lsun_json", "LSUN_N_TYPES"]

#: LSUN layout types are 0..10.
LSUN_N_TYPES = 11


def _records_from_mat(p: Path) -> list[dict[str, Any]]:
    import scipy.io as sio

    try:
        d = sio.loadmat(p)
    except Exception as e:  # scipy raises many types for corrupt files
        raise WorkbenchError(f"not a readable MATLAB .mat file: {e}", path=p) from e
    structs = {k: v for k, v in d.items() if not k.startswith("__")
               and isinstance(v, np.ndarray) and v.dtype.names and "image" in v.dtype.names}
    if len(structs) != 1:
        have = sorted(k for k in d if not k.startswith("__"))
        raise WorkbenchError(f"unexpected variables {have}: expected one struct array "
                             "(training/validation/testing) with an 'image' field", path=p)
    (arr,) = structs.values()
    out = []
    for s in arr.ravel():
        rec: dict[str, Any] = {}
        for f in arr.dtype.names:
            v = s[f]
            if f in ("image", "scene"):
                rec[f] = str(np.asarray(v).ravel()[0]) if np.size(v) else ""
            elif f == "type":
                rec[f] = int(np.asarray(v).ravel()[0]) if np.size(v) else None
            elif f in ("point", "resolution"):
                rec[f] = np.asarray(v, float).tolist() if np.size(v) else []
        out.append(rec)
    return out


def _records_from_json(p: Path) -> list[dict[str, Any]]:
    doc = read_json(p)
    recs = doc.get("images") if isinstance(doc, dict) else doc
    if not isinstance(recs, list):
        raise WorkbenchError("expected a list of LSUN records or {'images': [...]}", path=p)
    return recs


def load_lsun(path: str | PathLike[str], *, image_root: str | PathLike[str] | None = None,
              ) -> FileDataset:
    """Read an LSUN room-layout split (toolkit ``.mat`` or our ``.json`` variant).

    Parameters
    ----------
    path : path
        ``training.mat`` / ``validation.mat`` / ``testing.mat`` or ``.json``.
    image_root : path, optional
        Folder of ``NAME.jpg``; default ``images/`` beside the file, else its folder.

    Returns
    -------
    FileDataset
        Image sizes from the image headers when the images are present, else from
        ``resolution``.
    """
    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("LSUN annotation file not found", path=p)
    recs = _records_from_mat(p) if p.suffix.lower() == ".mat" else _records_from_json(p)
    if image_root is None:
        root = p.parent / "images" if (p.parent / "images").is_dir() else p.parent
    else:
        root = Path(image_root)
    anns, paths = [], []
    for i, r in enumerate(recs):
        where = f"record {i}"
        if not isinstance(r, dict) or not r.get("image"):
            raise WorkbenchError(f"{where}: lacks 'image' (the image name)", path=p)
        name = str(r["image"])
        img = root / (name if Path(name).suffix else name + ".jpg")
        t = r.get("type")
        if t is not None and not 0 <= int(t) < LSUN_N_TYPES:
            raise WorkbenchError(f"{where} ({name}): layout type {t} is not in 0..10", path=p)
        try:
            pts = np.asarray(r.get("point") or [], float).reshape(-1, 2)
        except ValueError as e:
            raise WorkbenchError(f"{where} ({name}): 'point' must be (K, 2) numbers",
                                 path=p) from e
        res = r.get("resolution") or []
        if img.is_file():
            w, h = image_size(img)
        elif len(np.ravel(res)) == 2:
            h, w = (int(v) for v in np.ravel(res))
        else:
            raise WorkbenchError(f"{where} ({name}): image {img} not found and no "
                                 "'resolution' [height, width] given", path=p)
        lay = LayoutAnnotation(corners=pts, room_type=None if t is None else int(t))
        tags = [str(r["scene"])] if r.get("scene") else []
        anns.append(Annotation(img.name if img.parent == root else str(img), w, h, layout=lay,
                               tags=tags))
        paths.append(img)
    return FileDataset(anns, paths, name=f"lsun:{p}")


def write_lsun_json(annotations: Sequence[Annotation], path: str | PathLike[str]) -> Path:
    """Write annotations with ``room_type`` and corners as our LSUN JSON variant."""
    recs = []
    for a in annotations:
        lay = a.layout or LayoutAnnotation()
        recs.append({"image": Path(a.file_name).stem,
                     "scene": a.tags[0] if a.tags else "",
                     "type": lay.room_type,
                     "point": np.asarray(lay.corners, float).round(3).tolist(),
                     "resolution": [int(a.height), int(a.width)]})
    return atomic_write_json(Path(path), {"format": "lsun-room-layout", "images": recs})
