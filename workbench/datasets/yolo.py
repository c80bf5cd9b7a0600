"""YOLO / Darknet detection labels: ``images/``, ``labels/``, ``obj.names``.

Folder layout::

    ROOT/images/NAME.jpg
    ROOT/labels/NAME.txt     one line per box: ``class cx cy w h``, normalised to [0, 1]
    ROOT/obj.names           class names, one per line, line k = class index k
                             (``classes.txt`` is accepted too)

An image without a label file has no boxes. Centres and sizes are fractions of
the image width and height; boxes are converted to ``(x, y, w, h)`` pixels with
``x = (cx - w / 2) * W``. The DoorDetect data set (Arduengo et al. 2021) uses this
format with classes ``door, handle, cabinet door, refrigerator door``.

References
----------
Redmon and Farhadi, "YOLO9000: Better, Faster, Stronger", CVPR 2017 (the
Darknet label format).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path

from tqdm.auto import tqdm

from workbench.annotation import Annotation, Box
from workbench.datasets._common import (
    STRICT,
    BoxCheck,
    FileDataset,
    checked_box,
    image_size,
    touches_border,
)
from workbench.datasets.base import Dataset
from workbench.datasets.coco import _relabel, class_mapping
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_text
from workbench.imageio import is_image_file, write_image

__all__ = ["load_yolo", "write_yolo", "read_names", "YoloDataset"]

_NAMES_FILES = ("obj.names", "classes.txt", "classes.names")


class YoloDataset(FileDataset):
    """A data set read from a YOLO folder (see :func:`load_yolo`)."""


def read_names(root: str | PathLike[str]) -> list[str]:
    """Class names of a YOLO folder from ``obj.names`` (or ``classes.txt``)."""
    r = Path(root)
    for n in _NAMES_FILES:
        p = r / n
        if p.is_file():
            names = [ln.strip() for ln in p.read_text(encoding="utf-8").splitlines()]
            names = [n for n in names if n]
            if not names:
                raise WorkbenchError("class-name file is empty; write one name per line",
                                     path=p)
            return names
    raise WorkbenchError(f"no class-name file ({' or '.join(_NAMES_FILES)}) in the YOLO folder; "
                         "write one class name per line, line k = class k", path=r)


def _parse_label_file(p: Path, names: Sequence[str], width: int, height: int,
                      check: BoxCheck) -> list[Box]:
    boxes = []
    for lineno, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 5:
            raise WorkbenchError(f"line {lineno}: expected 'class cx cy w h' (5 fields), got "
                                 f"{len(parts)}: {line.strip()!r}", path=p)
        try:
            k = int(parts[0])
            cx, cy, w, h = (float(v) for v in parts[1:])
        except ValueError as e:
            raise WorkbenchError(f"line {lineno}: not numbers: {line.strip()!r}", path=p) from e
        if not 0 <= k < len(names):
            raise WorkbenchError(f"line {lineno}: class index {k} is not in obj.names "
                                 f"(0..{len(names) - 1}: {list(names)})", path=p)
        got = checked_box((cx - w / 2) * width, (cy - h / 2) * height,
                          (cx + w / 2) * width, (cy + h / 2) * height, width=width,
                          height=height, source=p, where=f"line {lineno}", check=check)
        if got is None:
            continue
        x, y, bw, bh, clipped = got
        part = clipped or touches_border(x, y, bw, bh, width=width, height=height)
        boxes.append(Box(x, y, bw, bh, names[k], partial=part))
    return boxes


def load_yolo(
    root: str | PathLike[str], *, classes: Sequence[str] | Mapping[str, str] | None = None,
    check: BoxCheck = STRICT,
) -> YoloDataset:
    """Read a YOLO folder (``images/``, ``labels/``, ``obj.names``).

    Parameters
    ----------
    root : path
        The folder.
    classes : sequence of str or mapping, optional
        Keep only these classes (``["door"]`` for DoorDetect's doors), or rename
        them (``{"door": "door", "cabinet door": "door"}``).
    check : BoxCheck
        Treatment of empty boxes and boxes outside the image.

    Returns
    -------
    YoloDataset
        Image sizes come from the file headers; images decode when indexed.
    """
    r = Path(root)
    if not r.is_dir():
        raise WorkbenchError("YOLO folder not found", path=r)
    img_dir = r / "images"
    if not img_dir.is_dir():
        raise WorkbenchError("YOLO folder has no images/ subfolder", path=r)
    names = read_names(r)
    mapping = None if classes is None else class_mapping(classes, names, source=str(r))
    files = sorted(p for p in img_dir.rglob("*") if p.is_file() and is_image_file(p))
    if not files:
        raise WorkbenchError("no images found in images/", path=img_dir)
    anns, paths = [], []
    for f in files:
        rel = f.relative_to(img_dir)
        w, h = image_size(f)
        lab = (r / "labels" / rel).with_suffix(".txt")
        boxes = _parse_label_file(lab, names, w, h, check) if lab.is_file() else []
        if mapping is not None:
            boxes = [_relabel(b, mapping[b.label]) for b in boxes if b.label in mapping]
        anns.append(Annotation(str(rel), w, h, boxes=boxes))
        paths.append(f)
    return YoloDataset(anns, paths, name=f"yolo:{r}")


def write_yolo(
    dataset: Dataset, out_dir: str | PathLike[str], *, classes: Sequence[str] | None = None,
    image_format: str = "jpg", progress: bool = True,
) -> Path:
    """Write a data set as a YOLO folder (images, normalised labels, ``obj.names``).

    Parameters
    ----------
    dataset : Dataset
    out_dir : path
    classes : sequence of str, optional
        Class order (index = line of ``obj.names``); default the sorted class names.
        A box of a class not listed raises WorkbenchError.
    image_format : {"jpg", "png"}
    progress : bool

    Returns
    -------
    Path
        ``out_dir``.
    """
    out = Path(out_dir)
    names = list(classes) if classes is not None else dataset.classes
    index = {c: i for i, c in enumerate(names)}
    fmt = image_format.lower().lstrip(".")
    for i in tqdm(range(len(dataset)), desc="writing YOLO", disable=not progress, unit="img"):
        a = dataset.annotation(i)
        rel = Path(Path(a.file_name).name).with_suffix("." + fmt)
        lines = []
        for b in a.boxes:
            if b.label not in index:
                raise WorkbenchError(f"class {b.label!r} of {a.file_name} is not in classes "
                                     f"{names}", path=out)
            cx, cy = (b.x + b.w / 2) / a.width, (b.y + b.h / 2) / a.height
            lines.append(f"{index[b.label]} {cx:.6f} {cy:.6f} {b.w / a.width:.6f} "
                         f"{b.h / a.height:.6f}")
        write_image(out / "images" / rel, dataset.image(i))
        atomic_write_text((out / "labels" / rel).with_suffix(".txt"),
                          "".join(ln + "\n" for ln in lines), keep_previous=False)
    atomic_write_text(out / "obj.names", "".join(n + "\n" for n in names))
    return out
