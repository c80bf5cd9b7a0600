"""Boxes in a CSV table, one row per box (the exit-sign data set's format).

Columns (any order, header required)::

    class,distance,filename,height,width,xmax,xmin,ymax,ymin

``xmin, ymin, xmax, ymax`` are box corners in pixels; ``height, width`` the image
size in pixels; ``distance`` (optional) the distance to the object in metres,
kept as ``Box.extra["distance_m"]``. Images sit in a folder (default
``images/`` next to the CSV). Rows of one file are grouped into one annotation,
in order of first appearance.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path

from workbench.annotation import Annotation, Box
from workbench.datasets._common import STRICT, BoxCheck, FileDataset, checked_box, touches_border
from workbench.datasets.coco import _relabel, class_mapping
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_text

__all__ = ["load_csv_boxes", "write_csv_boxes", "CSV_COLUMNS"]

#: The columns of the exit-sign CSV, in its order.
CSV_COLUMNS = ("class", "distance", "filename", "height", "width", "xmax", "xmin", "ymax",
               "ymin")
_REQUIRED = ("class", "filename", "height", "width", "xmax", "xmin", "ymax", "ymin")


def load_csv_boxes(
    path: str | PathLike[str], *, images: str | PathLike[str] | None = None,
    classes: Sequence[str] | Mapping[str, str] | None = None, check: BoxCheck = STRICT,
) -> FileDataset:
    """Read a box CSV (``class,distance,filename,height,width,xmax,xmin,ymax,ymin``).

    Parameters
    ----------
    path : path
        The ``.csv`` file.
    images : path, optional
        Image folder; default ``images/`` beside the CSV, else the CSV's folder.
    classes : sequence of str or mapping, optional
        Keep / rename classes, e.g. ``{"Exit_sign": "sign"}``.
    check : BoxCheck

    Returns
    -------
    FileDataset
    """
    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("CSV file not found", path=p)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        raise WorkbenchError("not a UTF-8 text file", path=p) from e
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in _REQUIRED if c not in header]
    if missing:
        raise WorkbenchError(f"CSV lacks column(s) {missing}; the header must name "
                             f"{','.join(CSV_COLUMNS)}", path=p)
    order: dict[str, Annotation] = {}
    for lineno, row in enumerate(reader, start=2):
        row = {(k or "").strip(): (v or "").strip() for k, v in row.items()}
        where = f"line {lineno}"
        try:
            w, h = int(float(row["width"])), int(float(row["height"]))
            x0, x1 = float(row["xmin"]), float(row["xmax"])
            y0, y1 = float(row["ymin"]), float(row["ymax"])
            dist = float(row["distance"]) if row.get("distance") else None
        except (TypeError, ValueError) as e:
            raise WorkbenchError(f"{where}: a number column is empty or not a number: {row}",
                                 path=p) from e
        if not row["filename"] or not row["class"]:
            raise WorkbenchError(f"{where}: empty 'filename' or 'class'", path=p)
        if w <= 0 or h <= 0:
            raise WorkbenchError(f"{where}: image width/height must be > 0, got {w}x{h}", path=p)
        a = order.get(row["filename"])
        if a is None:
            a = order[row["filename"]] = Annotation(row["filename"], w, h)
        elif (a.width, a.height) != (w, h):
            raise WorkbenchError(f"{where}: image size {w}x{h} differs from an earlier row's "
                                 f"{a.width}x{a.height} for {row['filename']}", path=p)
        got = checked_box(x0, y0, x1, y1, width=w, height=h, source=p, where=where, check=check)
        if got is None:
            continue
        x, y, bw, bh, clipped = got
        extra = {} if dist is None else {"distance_m": dist}
        part = clipped or touches_border(x, y, bw, bh, width=w, height=h)
        a.boxes.append(Box(x, y, bw, bh, row["class"], partial=part, extra=extra))
    anns = list(order.values())
    if classes is not None:
        known = sorted({b.label for a in anns for b in a.boxes})
        mapping = class_mapping(classes, known, source=str(p))
        for a in anns:
            a.boxes = [_relabel(b, mapping[b.label]) for b in a.boxes if b.label in mapping]
    if images is None:
        root = p.parent / "images" if (p.parent / "images").is_dir() else p.parent
    else:
        root = Path(images)
    return FileDataset(anns, [root / a.file_name for a in anns], name=f"csv:{p}")


def write_csv_boxes(annotations: Sequence[Annotation], path: str | PathLike[str]) -> Path:
    """Write annotations as a box CSV (columns :data:`CSV_COLUMNS`), atomically.

    Corners are written as ``xmin = x``, ``xmax = x + w`` (pixels, rounded to 0.001);
    ``distance`` from ``Box.extra["distance_m"]`` when present.
    """
    import io

    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(CSV_COLUMNS)
    for a in annotations:
        for b in a.boxes:
            d = b.extra.get("distance_m")
            wr.writerow([b.label, "" if d is None else repr(float(d)), a.file_name, a.height,
                         a.width, _num(b.x + b.w), _num(b.x), _num(b.y + b.h), _num(b.y)])
    return atomic_write_text(Path(path), buf.getvalue())


def _num(v: float) -> str:
    return format(round(float(v), 3), ".10g")
