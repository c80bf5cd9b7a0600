"""COCO JSON: the project's storage format for boxes, with the room layout in an
extension field, plus the COCO *results* format for detections.

File layout (``annotations.json``)::

    {"info": {...}, "categories": [{"id": 1, "name": "door", "supercategory": ""}],
     "images": [{"id": 1, "file_name": "000000.jpg", "width": 640, "height": 480,
                 "tags": ["corridor"],
                 "layout": {"polygons": {"floor": [[x, y], ...], ...},
                            "corners": [[x, y], ...], "room_type": 5,
                            "vp": [[dx, dy, dz], ...], "focal": 500.0,
                            "fields": RLE, "label_map": RLE}}],
     "annotations": [{"id": 1, "image_id": 1, "category_id": 1,
                      "bbox": [x, y, w, h], "area": w * h, "iscrowd": 0,
                      "partial": false, "visible_fraction": 1.0, "ignore": false,
                      "score": 0.9}]}

``bbox`` is ``[x, y, w, h]`` in pixels, top-left origin (the COCO convention and
ours). ``iscrowd = 1`` is read as an ignore region; ``ignore`` written by us is
also written as ``iscrowd`` so pycocotools treats it the same way. ``score`` is
present only for detections. Keys we do not know, at image, annotation and file
level, are kept (``Annotation.extra``, ``Box.extra``, ``CocoDataset.info`` /
``CocoDataset.top_level``) and written back unchanged; an image's or box's COCO
``id`` is kept in ``extra["id"]`` and reused on writing when all ids are unique.

Label maps (``fields``, ``label_map``: ``(H, W)`` uint8 with
:data:`~workbench.annotation.FACE_CODES`) are stored run-length encoded, row-major
(C order)::

    {"size": [H, W], "values": [v0, v1, ...], "counts": [n0, n1, ...]}

meaning ``n0`` pixels of value ``v0``, then ``n1`` of ``v1``, ... (pycocotools'
RLE encodes only binary masks; a face map has up to seven values).

The *results* format of detections is the list COCO's evaluation server takes:
``[{"image_id": 1, "category_id": 1, "bbox": [x, y, w, h], "score": 0.9}, ...]``;
its ids refer to the ground-truth file.

References
----------
Lin et al., "Microsoft COCO: Common Objects in Context", ECCV 2014; the data
format page https://cocodataset.org/#format-data.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.annotation import BOX_FACES, Annotation, Box, LayoutAnnotation
from workbench.datasets._common import STRICT, BoxCheck, FileDataset, checked_box
from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_json, read_json

__all__ = [
    "CocoDataset",
    "write_coco",
    "load_coco",
    "save_dataset",
    "write_detections",
    "load_detections",
    "encode_label_map",
    "decode_label_map",
    "coco_dict",
]

_IMAGE_KEYS = {"id", "file_name", "width", "height", "layout", "tags", "labelled"}
_ANN_KEYS = {"id", "image_id", "category_id", "bbox", "area", "iscrowd", "partial",
             "visible_fraction", "ignore", "score"}


# ---------------------------------------------------------------------------
# label-map RLE


def encode_label_map(label_map: np.ndarray) -> dict[str, Any]:
    """Run-length encode an ``(H, W)`` integer map, row-major.

    Parameters
    ----------
    label_map : (H, W) integer ndarray
        Face codes (:data:`~workbench.annotation.FACE_CODES`, 0 = none).

    Returns
    -------
    dict
        ``{"size": [H, W], "values": [...], "counts": [...]}``.

    Examples
    --------
    >>> encode_label_map(np.array([[1, 1, 2], [2, 2, 0]], np.uint8))
    {'size': [2, 3], 'values': [1, 2, 0], 'counts': [2, 3, 1]}
    """
    a = np.asarray(label_map)
    if a.ndim != 2 or not np.issubdtype(a.dtype, np.integer):
        raise WorkbenchError(f"label map must be a 2D integer array, got {a.dtype} {a.shape}")
    flat = a.ravel()
    if flat.size == 0:
        return {"size": list(a.shape), "values": [], "counts": []}
    starts = np.flatnonzero(np.r_[True, flat[1:] != flat[:-1]])
    counts = np.diff(np.r_[starts, flat.size])
    return {"size": [int(a.shape[0]), int(a.shape[1])],
            "values": flat[starts].astype(int).tolist(), "counts": counts.astype(int).tolist()}


def decode_label_map(rle: Mapping[str, Any], *, source: str | None = None) -> np.ndarray:
    """Inverse of :func:`encode_label_map`: an ``(H, W)`` uint8 map.

    Examples
    --------
    >>> decode_label_map({"size": [1, 3], "values": [4, 5], "counts": [1, 2]})
    array([[4, 5, 5]], dtype=uint8)
    """
    try:
        h, w = (int(v) for v in rle["size"])
        values = np.asarray(rle["values"], dtype=np.int64)
        counts = np.asarray(rle["counts"], dtype=np.int64)
    except (KeyError, TypeError, ValueError) as e:
        raise WorkbenchError("label-map RLE must have 'size', 'values' and 'counts'",
                             path=source) from e
    if values.shape != counts.shape or np.any(counts < 0) or int(counts.sum()) != h * w:
        raise WorkbenchError(
            f"label-map RLE counts sum to {int(counts.sum())}, expected {h}x{w}={h * w}",
            path=source)
    if values.size and (values.min() < 0 or values.max() > 255):
        raise WorkbenchError("label-map RLE values must be in 0..255", path=source)
    return np.repeat(values.astype(np.uint8), counts).reshape(h, w)


# ---------------------------------------------------------------------------
# layout <-> JSON


def _layout_to_json(layout: LayoutAnnotation) -> dict[str, Any]:
    out: dict[str, Any] = {
        "polygons": {k: np.asarray(v, float).round(3).tolist() for k, v in layout.polygons.items()},
        "corners": np.asarray(layout.corners, float).round(3).tolist(),
        "room_type": None if layout.room_type is None else int(layout.room_type),
        "vp": None if layout.vp is None else np.asarray(layout.vp, float).tolist(),
        "focal": None if layout.focal is None else float(layout.focal),
    }
    out["fields"] = None if layout.fields is None else encode_label_map(layout.fields)
    out["label_map"] = None if layout.label_map is None else encode_label_map(layout.label_map)
    return out


def _layout_from_json(d: Any, *, source: str, where: str) -> LayoutAnnotation:
    if not isinstance(d, Mapping):
        raise WorkbenchError(f"{where}: 'layout' must be an object", path=source)
    try:
        polygons = {k: np.asarray(v, float).reshape(-1, 2)
                    for k, v in (d.get("polygons") or {}).items()}
        corners = np.asarray(d.get("corners") or [], float).reshape(-1, 2)
        vp = None if d.get("vp") is None else np.asarray(d["vp"], float).reshape(-1, 3)
    except (TypeError, ValueError) as e:
        raise WorkbenchError(f"{where}: malformed layout polygons/corners/vp ({e})",
                             path=source) from e
    bad = sorted(set(polygons) - set(BOX_FACES))
    if bad:
        raise WorkbenchError(f"{where}: unknown layout face(s) {bad}; expected {BOX_FACES}",
                             path=source)
    fields = None if d.get("fields") is None else decode_label_map(d["fields"], source=source)
    label_map = (None if d.get("label_map") is None
                 else decode_label_map(d["label_map"], source=source))
    room_type = d.get("room_type")
    focal = d.get("focal")
    return LayoutAnnotation(polygons=polygons, corners=corners, fields=fields,
                            label_map=label_map,
                            room_type=None if room_type is None else int(room_type),
                            vp=vp, focal=None if focal is None else float(focal))


# ---------------------------------------------------------------------------
# writing


def _plain(v: Any) -> Any:
    """A JSON-serialisable copy of ``v`` (numpy scalars/arrays to Python)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _ids(extras: Sequence[Mapping[str, Any]]) -> list[int]:
    ids = [e.get("id") for e in extras]
    if ids and all(isinstance(i, int) and not isinstance(i, bool) for i in ids) \
            and len(set(ids)) == len(ids):
        return [int(i) for i in ids]
    return list(range(1, len(extras) + 1))


def _categories(annotations: Sequence[Annotation], categories: Sequence[str] | None,
                path: str) -> list[str]:
    used = sorted({b.label for a in annotations for b in a.boxes})
    if categories is None:
        return used
    cats = list(categories)
    if len(set(cats)) != len(cats):
        raise WorkbenchError(f"categories must be unique, got {cats}", path=path)
    missing = [c for c in used if c not in cats]
    if missing:
        raise WorkbenchError(f"boxes have classes {missing} that are not in categories {cats}; "
                             "add them to `categories`", path=path)
    return cats


def coco_dict(
    annotations: Sequence[Annotation], *, categories: Sequence[str] | None = None,
    info: Mapping[str, Any] | None = None, top_level: Mapping[str, Any] | None = None,
    path: str = "<coco>",
) -> dict[str, Any]:
    """The COCO document of :func:`write_coco` as a dict (not written)."""
    cats = _categories(annotations, categories, path)
    cat_id = {c: i + 1 for i, c in enumerate(cats)}
    image_ids = _ids([a.extra for a in annotations])
    all_boxes = [b for a in annotations for b in a.boxes]
    box_ids = iter(_ids([b.extra for b in all_boxes]))
    images, anns = [], []
    for a, iid in zip(annotations, image_ids):
        rec: dict[str, Any] = {k: _plain(v) for k, v in a.extra.items()
                               if k not in _IMAGE_KEYS}
        rec.update(id=iid, file_name=str(a.file_name), width=int(a.width), height=int(a.height))
        if a.tags:
            rec["tags"] = list(a.tags)
        if a.layout is not None:
            rec["layout"] = _layout_to_json(a.layout)
        if a.labelled is not None:  # the classes the image is boxed for (Annotation.labelled)
            rec["labelled"] = list(a.labelled)
        images.append(rec)
        for b in a.boxes:
            r: dict[str, Any] = {k: _plain(v) for k, v in b.extra.items()
                                 if k not in _ANN_KEYS}
            r.update(id=next(box_ids), image_id=iid, category_id=cat_id[b.label],
                     bbox=[round(b.x, 3), round(b.y, 3), round(b.w, 3), round(b.h, 3)],
                     area=round(b.area, 3), iscrowd=int(b.ignore), partial=bool(b.partial),
                     visible_fraction=round(float(b.visible_fraction), 4),
                     ignore=bool(b.ignore))
            if b.score is not None:
                r["score"] = float(b.score)
            anns.append(r)
    doc: dict[str, Any] = _plain(dict(top_level or {}))
    doc.update(info=_plain(dict(info or {"description": "scene-workbench annotations"})),
               categories=[{"id": cat_id[c], "name": c, "supercategory": ""} for c in cats],
               images=images, annotations=anns)
    return doc


def write_coco(
    annotations: Sequence[Annotation], path: str | PathLike[str], *,
    categories: Sequence[str] | None = None, info: Mapping[str, Any] | None = None,
    top_level: Mapping[str, Any] | None = None,
) -> Path:
    """Write annotations as a COCO JSON file, atomically (previous kept as ``.bak``).

    Parameters
    ----------
    annotations : sequence of Annotation
        One per image; boxes ``(x, y, w, h)`` in pixels.
    path : path
        Output ``.json`` file.
    categories : sequence of str, optional
        Class names in category-id order (ids 1..K). Default: the sorted class
        names that occur. A box of a class not listed raises WorkbenchError.
    info : dict, optional
        COCO ``info`` block.
    top_level : dict, optional
        Other top-level keys to keep (``licenses``, ...).

    Returns
    -------
    Path
        The written file.

    Examples
    --------
    >>> import tempfile, os
    >>> a = Annotation("a.jpg", 64, 48, boxes=[Box(1, 2, 10, 20, "door")])
    >>> p = write_coco([a], os.path.join(tempfile.mkdtemp(), "gt.json"))
    >>> load_coco(p).annotation(0).boxes[0].xywh
    (1.0, 2.0, 10.0, 20.0)
    """
    p = Path(path)
    doc = coco_dict(list(annotations), categories=categories, info=info,
                    top_level=top_level, path=str(p))
    return atomic_write_json(p, doc)


# ---------------------------------------------------------------------------
# reading


@dataclass
class CocoDataset(FileDataset):
    """A data set read from a COCO JSON file (images decoded lazily).

    Attributes
    ----------
    categories : list of str
        Class names in the file's category order.
    category_ids : dict[str, int]
        Class name -> COCO category id.
    image_ids : list of int
        COCO image id of each sample.
    info : dict
        The file's ``info`` block.
    top_level : dict
        Other top-level keys of the file (``licenses``, ...), kept for writing back.
    source : Path or None
        The JSON file.
    """

    categories: list[str] = field(default_factory=list)
    category_ids: dict[str, int] = field(default_factory=dict)
    image_ids: list[int] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    top_level: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None


def _need(rec: Any, keys: Sequence[str], *, where: str, source: str) -> None:
    if not isinstance(rec, Mapping):
        raise WorkbenchError(f"{where} must be a JSON object, got {type(rec).__name__}",
                             path=source)
    missing = [k for k in keys if k not in rec]
    if missing:
        raise WorkbenchError(f"{where} lacks required key(s) {missing}", path=source)


def _parse_coco(doc: Any, source: str, *, check: BoxCheck) -> tuple[
        list[Annotation], list[int], dict[int, str], dict[str, Any], dict[str, Any]]:
    if not isinstance(doc, Mapping) or "images" not in doc:
        raise WorkbenchError("not a COCO annotation file: expected an object with 'images', "
                             "'annotations' and 'categories'", path=source)
    cats: dict[int, str] = {}
    for i, c in enumerate(doc.get("categories") or []):
        _need(c, ("id", "name"), where=f"categories[{i}]", source=source)
        cats[int(c["id"])] = str(c["name"])
    annotations: list[Annotation] = []
    image_ids: list[int] = []
    index_of: dict[int, int] = {}
    for i, im in enumerate(doc["images"]):
        where = f"images[{i}]"
        _need(im, ("id", "file_name", "width", "height"), where=where, source=source)
        try:
            iid, w, h = int(im["id"]), int(im["width"]), int(im["height"])
        except (TypeError, ValueError) as e:
            raise WorkbenchError(f"{where}: id, width and height must be integers",
                                 path=source) from e
        if w <= 0 or h <= 0:
            raise WorkbenchError(f"{where}: width and height must be > 0, got {w}x{h}",
                                 path=source)
        if iid in index_of:
            raise WorkbenchError(f"{where}: duplicate image id {iid}", path=source)
        layout = (None if im.get("layout") is None
                  else _layout_from_json(im["layout"], source=source, where=where))
        labelled = im.get("labelled")
        if labelled is not None and (not isinstance(labelled, list)
                                     or not all(isinstance(c, str) for c in labelled)):
            raise WorkbenchError(f"{where}: 'labelled' must be a list of class names, got "
                                 f"{labelled!r}", path=source)
        extra = {k: v for k, v in im.items() if k not in _IMAGE_KEYS - {"id"}}
        index_of[iid] = len(annotations)
        image_ids.append(iid)
        annotations.append(Annotation(str(im["file_name"]), w, h, boxes=[], layout=layout,
                                      tags=list(im.get("tags") or []), extra=extra,
                                      labelled=labelled))
    for j, r in enumerate(doc.get("annotations") or []):
        where = f"annotations[{j}]" + (f" (id {r['id']})" if isinstance(r, Mapping)
                                       and "id" in r else "")
        _need(r, ("image_id", "category_id", "bbox"), where=where, source=source)
        if r["image_id"] not in index_of:
            raise WorkbenchError(f"{where}: image_id {r['image_id']} is not in 'images'",
                                 path=source)
        if r["category_id"] not in cats:
            raise WorkbenchError(f"{where}: category_id {r['category_id']} is not in "
                                 f"'categories' (ids {sorted(cats)})", path=source)
        try:
            x, y, bw, bh = (float(v) for v in r["bbox"])
        except (TypeError, ValueError) as e:
            raise WorkbenchError(f"{where}: bbox must be [x, y, w, h] numbers, got "
                                 f"{r['bbox']!r}", path=source) from e
        a = annotations[index_of[r["image_id"]]]
        got = checked_box(x, y, x + bw, y + bh, width=a.width, height=a.height,
                          source=source, where=where, check=check)
        if got is None:
            continue
        x, y, bw, bh, clipped = got
        ignore = bool(r.get("ignore", False)) or bool(r.get("iscrowd", 0))
        extra = {k: v for k, v in r.items() if k not in _ANN_KEYS - {"id"}}
        a.boxes.append(Box(x, y, bw, bh, cats[r["category_id"]], score=r.get("score"),
                           partial=bool(r.get("partial", False)) or clipped,
                           visible_fraction=float(r.get("visible_fraction", 1.0)),
                           ignore=ignore, extra=extra))
    top = {k: v for k, v in doc.items()
           if k not in ("info", "categories", "images", "annotations")}
    return annotations, image_ids, cats, dict(doc.get("info") or {}), top


def _resolve_image(root: Path, json_dir: Path, file_name: str, default_root: bool) -> Path:
    p = root / file_name
    if default_root and not p.exists() and (json_dir / file_name).exists():
        return json_dir / file_name
    return p


def load_coco(
    path: str | PathLike[str], *, image_root: str | PathLike[str] | None = None,
    classes: Sequence[str] | Mapping[str, str] | None = None, check: BoxCheck = STRICT,
) -> CocoDataset:
    """Read a COCO JSON file; images are read lazily with :func:`~workbench.imageio.read_image`.

    Parameters
    ----------
    path : path
        The ``.json`` file.
    image_root : path, optional
        Folder the ``file_name`` entries are relative to. Default: the JSON file's
        folder's ``images/`` when it exists, else the JSON file's folder.
    classes : sequence of str or mapping, optional
        Keep only these classes; a mapping also renames (``{"Exit_sign": "sign"}``).
        A name that is not a category of the file raises WorkbenchError.
    check : BoxCheck
        What to do with empty boxes or boxes outside the image.

    Returns
    -------
    CocoDataset
    """
    p = Path(path)
    doc = read_json(p)
    anns, image_ids, cats, info, top = _parse_coco(doc, str(p), check=check)
    names = list(cats.values())
    if classes is not None:
        mapping = class_mapping(classes, names, source=str(p))
        for a in anns:
            a.boxes = [_relabel(b, mapping[b.label]) for b in a.boxes if b.label in mapping]
        names = list(dict.fromkeys(mapping.values()))
    json_dir = p.parent
    default_root = image_root is None
    if image_root is None:
        root = json_dir / "images" if (json_dir / "images").is_dir() else json_dir
    else:
        root = Path(image_root)
    paths = [_resolve_image(root, json_dir, a.file_name, default_root) for a in anns]
    extras_dir = json_dir / "extras"
    extras_paths: list[Path | None] | None = None
    if extras_dir.is_dir():
        extras_paths = [extras_dir / (Path(a.file_name).with_suffix(".npz"))
                        for a in anns]
        extras_paths = [q if q.is_file() else None for q in extras_paths]
    return CocoDataset(anns, paths, name=f"coco:{p}", extras_paths=extras_paths,
                       categories=names,
                       category_ids={v: k for k, v in cats.items() if v in names},
                       image_ids=image_ids, info=info, top_level=top, source=p)


def _relabel(b: Box, label: str) -> Box:
    if b.label == label:
        return b
    return Box(b.x, b.y, b.w, b.h, label, score=b.score, partial=b.partial,
               visible_fraction=b.visible_fraction, ignore=b.ignore, extra=dict(b.extra))


def class_mapping(classes: Sequence[str] | Mapping[str, str], known: Sequence[str], *,
                  source: str) -> dict[str, str]:
    """Validate a class selection/renaming against the classes a file has.

    Parameters
    ----------
    classes : sequence of str or mapping
        Names to keep, or ``{file_name: our_name}``.
    known : sequence of str
        The file's class names.
    source : str
        File name for error messages.

    Returns
    -------
    dict[str, str]
        File class name -> class name to use.

    Examples
    --------
    >>> class_mapping({"Exit_sign": "sign"}, ["Exit_sign"], source="boxes.csv")
    {'Exit_sign': 'sign'}
    """
    mapping = (dict(classes) if isinstance(classes, Mapping)
               else {str(c): str(c) for c in classes})
    for c in mapping:
        if c not in known:
            hint = difflib.get_close_matches(c, list(known), n=1)
            did = f"; did you mean {hint[0]!r}?" if hint else ""
            raise WorkbenchError(f"unknown class {c!r}: the file has {sorted(known)}{did}",
                                 path=source)
    return mapping


# ---------------------------------------------------------------------------
# whole data sets


def save_dataset(
    dataset: Dataset, out_dir: str | PathLike[str], *, image_format: str = "jpg",
    progress: bool = True, categories: Sequence[str] | None = None,
    with_extras: bool = False, quality: int = 95,
) -> Path:
    """Write a data set as ``out_dir/images/NAME`` + ``out_dir/annotations.json``.

    Parameters
    ----------
    dataset : Dataset
    out_dir : path
    image_format : {"jpg", "png"}
        Image file format; file names keep their stem and take this suffix.
    progress : bool
        Show a tqdm progress bar.
    categories : sequence of str, optional
        Category order (default: the data set's class names, sorted).
    with_extras : bool
        Also write dense ground truth (depth, ...) as ``out_dir/extras/NAME.npz``;
        :func:`load_coco` reads them back as ``Sample.extras``.
    quality : int
        JPEG quality.

    Returns
    -------
    Path
        ``out_dir/annotations.json``.
    """
    from tqdm.auto import tqdm

    from workbench.imageio import write_image

    fmt = image_format.lower().lstrip(".")
    if fmt not in ("jpg", "jpeg", "png"):
        raise WorkbenchError(f"image_format must be 'jpg' or 'png', got {image_format!r}")
    out = Path(out_dir)
    anns: list[Annotation] = []
    seen: set[str] = set()
    for i in tqdm(range(len(dataset)), desc=f"writing {out.name or out}", disable=not progress,
                  unit="img"):
        a = dataset.annotation(i)
        rel = Path(a.file_name).with_suffix("." + fmt)
        if rel.is_absolute() or ".." in rel.parts:
            rel = Path(rel.name)
        if str(rel) in seen:
            rel = rel.with_name(f"{rel.stem}_{i:06d}{rel.suffix}")
        seen.add(str(rel))
        image = dataset.image(i)
        if image.shape[:2] != (a.height, a.width):
            raise WorkbenchError(f"sample {i}: image is {image.shape[1]}x{image.shape[0]} but "
                                 f"its annotation says {a.width}x{a.height}", path=a.file_name)
        write_image(out / "images" / rel, image, quality=quality)
        if with_extras:
            ex = dataset.extras(i)
            if ex:
                q = out / "extras" / rel.with_suffix(".npz")
                q.parent.mkdir(parents=True, exist_ok=True)
                np.savez_compressed(q, **{k: np.asarray(v) for k, v in ex.items()})
        anns.append(Annotation(str(rel), a.width, a.height, boxes=list(a.boxes),
                               layout=a.layout, tags=list(a.tags), extra=dict(a.extra)))
    if categories is None and isinstance(dataset, CocoDataset):
        categories = dataset.categories
    info = {"description": f"written by scene-workbench from {dataset.name}"}
    return write_coco(anns, out / "annotations.json", categories=categories, info=info)


# ---------------------------------------------------------------------------
# detections (COCO results format)


def _gt_annotations(ground_truth: Any) -> tuple[list[Annotation], list[int], dict[str, int]]:
    if isinstance(ground_truth, (str, PathLike)):
        ground_truth = load_coco(ground_truth)
    if isinstance(ground_truth, CocoDataset):
        return ground_truth.annotations(), ground_truth.image_ids, ground_truth.category_ids
    anns = (ground_truth.annotations() if isinstance(ground_truth, Dataset)
            else list(ground_truth))
    cats = sorted({b.label for a in anns for b in a.boxes})
    return anns, _ids([a.extra for a in anns]), {c: i + 1 for i, c in enumerate(cats)}


def write_detections(
    predictions: Sequence[Sequence[Box]], path: str | PathLike[str], *, ground_truth: Any,
) -> Path:
    """Write detections in the COCO results format, ids from the ground truth.

    Parameters
    ----------
    predictions : sequence of sequences of Box
        Detections per image, in the ground truth's image order; each with a score.
    path : path
        Output ``.json``.
    ground_truth : path, CocoDataset, Dataset or list of Annotation
        Gives the image ids and category ids (a path is read with :func:`load_coco`;
        for a list, ids follow :func:`write_coco`'s rules).

    Returns
    -------
    Path
    """
    p = Path(path)
    anns, image_ids, cat_ids = _gt_annotations(ground_truth)
    if len(predictions) != len(anns):
        raise WorkbenchError(f"{len(predictions)} prediction lists for {len(anns)} ground-truth "
                             "images; give one (possibly empty) list per image", path=p)
    out = []
    for iid, boxes in zip(image_ids, predictions):
        for b in boxes:
            if b.label not in cat_ids:
                raise WorkbenchError(f"detection class {b.label!r} is not a ground-truth "
                                     f"category {sorted(cat_ids)}", path=p)
            if b.score is None:
                raise WorkbenchError(f"detection {b} has no score", path=p)
            out.append({"image_id": iid, "category_id": cat_ids[b.label],
                        "bbox": [round(b.x, 3), round(b.y, 3), round(b.w, 3), round(b.h, 3)],
                        "score": float(b.score)})
    return atomic_write_json(p, out, keep_previous=False)


def load_detections(path: str | PathLike[str], *, ground_truth: Any) -> list[list[Box]]:
    """Read detections aligned with the ground truth's images.

    Parameters
    ----------
    path : path
        Either a COCO results list (``[{"image_id", "category_id", "bbox",
        "score"}]``, ids of the ground-truth file) or a full COCO file whose
        annotations carry scores (images matched to the ground truth by
        ``file_name``, classes by name).
    ground_truth : path, CocoDataset, Dataset or list of Annotation

    Returns
    -------
    list of list of Box
        Detections of each ground-truth image, in its order.
    """
    p = Path(path)
    anns, image_ids, cat_ids = _gt_annotations(ground_truth)
    doc = read_json(p)
    out: list[list[Box]] = [[] for _ in anns]
    if isinstance(doc, Mapping):
        pred = load_coco(p, check=BoxCheck(strict=False))
        index_of = {a.file_name: i for i, a in enumerate(anns)}
        for a in pred.annotations():
            if a.file_name not in index_of:
                raise WorkbenchError(f"image {a.file_name!r} is not in the ground truth; "
                                     "predictions and ground truth must list the same images",
                                     path=p)
            for b in a.boxes:
                if b.score is None:
                    raise WorkbenchError(f"a box of image {a.file_name!r} has no 'score'; "
                                         "detections need scores", path=p)
            out[index_of[a.file_name]].extend(a.boxes)
        return out
    if not isinstance(doc, list):
        raise WorkbenchError("detections must be a COCO results list or a COCO file", path=p)
    index_of = {iid: i for i, iid in enumerate(image_ids)}
    name_of = {v: k for k, v in cat_ids.items()}
    for j, r in enumerate(doc):
        where = f"detection [{j}]"
        _need(r, ("image_id", "category_id", "bbox", "score"), where=where, source=str(p))
        if r["image_id"] not in index_of:
            raise WorkbenchError(f"{where}: image_id {r['image_id']} is not in the ground truth",
                                 path=p)
        if r["category_id"] not in name_of:
            raise WorkbenchError(f"{where}: category_id {r['category_id']} is not a "
                                 f"ground-truth category (ids {sorted(name_of)})", path=p)
        try:
            x, y, w, h = (float(v) for v in r["bbox"])
            score = float(r["score"])
        except (TypeError, ValueError) as e:
            raise WorkbenchError(f"{where}: bbox must be 4 numbers and score a number",
                                 path=p) from e
        if not (w > 0 and h > 0 and np.isfinite([x, y, w, h, score]).all()):
            raise WorkbenchError(f"{where}: bbox {r['bbox']} must be finite with w, h > 0",
                                 path=p)
        out[index_of[r["image_id"]]].append(Box(x, y, w, h, name_of[r["category_id"]],
                                                score=score))
    return out
