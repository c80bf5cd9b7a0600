"""Helpers shared by the file-format readers: a lazy file-backed data set, image
sizes from file headers, and validation of boxes read from label files."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from workbench.annotation import Annotation
from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError
from workbench.imageio import read_image

__all__ = ["FileDataset", "image_size", "checked_box", "touches_border", "BoxCheck", "STRICT"]


@dataclass
class FileDataset(Dataset):
    """Annotations in memory, images decoded from files only when indexed.

    Parameters
    ----------
    annotations_ : list of Annotation
    paths : list of Path
        One image file per annotation.
    name : str
    extras_paths : list of (Path or None), optional
        ``.npz`` files of dense ground truth (depth, ...), one per sample.
    """

    annotations_: list[Annotation]
    paths: list[Path]
    name: str = "files"
    extras_paths: list[Path | None] | None = field(default=None)

    def __post_init__(self) -> None:
        if len(self.paths) != len(self.annotations_):
            raise ValueError("one image path per annotation is required")

    def __len__(self) -> int:
        return len(self.annotations_)

    def annotation(self, index: int) -> Annotation:
        return self.annotations_[index]

    def image(self, index: int) -> np.ndarray:
        return read_image(self.paths[index])

    def extras(self, index: int) -> dict[str, np.ndarray]:
        if self.extras_paths is None or self.extras_paths[index] is None:
            return {}
        p = self.extras_paths[index]
        try:
            with np.load(p, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError) as e:
            raise WorkbenchError(f"cannot read dense ground truth: {e}", path=p) from e


def image_size(path: str | PathLike[str]) -> tuple[int, int]:
    """``(width, height)`` of an image file from its header (no full decode).

    Raises
    ------
    WorkbenchError
        When the file is missing or not an image.
    """
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("image file not found; check the image folder", path=p)
    try:
        with Image.open(p) as im:
            return int(im.size[0]), int(im.size[1])
    except (UnidentifiedImageError, OSError) as e:
        raise WorkbenchError("not a readable image (corrupt or unsupported format)",
                             path=p) from e


@dataclass(frozen=True)
class BoxCheck:
    """How readers treat boxes that leave the image or are empty.

    Attributes
    ----------
    strict : bool
        True: a box of zero size or entirely outside the image raises
        WorkbenchError naming the file and the line/index. False: such boxes are
        dropped with a warning.
    tolerance_px : float
        A box may exceed the image by this much (pixels) before it is clipped and
        flagged ``partial``.
    """

    strict: bool = True
    tolerance_px: float = 1.0


#: The default: bad boxes are errors.
STRICT = BoxCheck()


def checked_box(
    x0: float, y0: float, x1: float, y1: float, *, width: int, height: int,
    source: str | PathLike[str], where: str, check: BoxCheck = STRICT,
) -> tuple[float, float, float, float, bool] | None:
    """Validate and clip a box given as corners ``(x0, y0, x1, y1)`` in pixels.

    Returns
    -------
    (x, y, w, h, clipped) or None
        The box inside the ``width`` x ``height`` image, and whether it was clipped
        by more than the tolerance; None when the box is dropped (non-strict mode).
    """
    vals = np.array([x0, y0, x1, y1], dtype=float)
    problem = None
    if not np.all(np.isfinite(vals)):
        problem = f"box at {where} has non-finite coordinates {vals.tolist()}"
    elif x1 <= x0 or y1 <= y0:
        problem = (f"box at {where} has zero or negative size "
                   f"(x0={x0:g}, y0={y0:g}, x1={x1:g}, y1={y1:g}); fix or delete it")
    else:
        cx0, cy0 = max(x0, 0.0), max(y0, 0.0)
        cx1, cy1 = min(x1, float(width)), min(y1, float(height))
        if cx1 <= cx0 or cy1 <= cy0:
            problem = (f"box at {where} lies outside the {width}x{height} image "
                       f"(x0={x0:g}, y0={y0:g}, x1={x1:g}, y1={y1:g}); fix or delete it")
    if problem is not None:
        if check.strict:
            raise WorkbenchError(problem, path=source)
        warnings.warn(f"{source}: {problem} (dropped)", stacklevel=3)
        return None
    t = check.tolerance_px
    clipped = x0 < -t or y0 < -t or x1 > width + t or y1 > height + t
    return cx0, cy0, cx1 - cx0, cy1 - cy0, bool(clipped)


def touches_border(x: float, y: float, w: float, h: float, *, width: int, height: int,
                   tol_px: float = 1.0) -> bool:
    """True when a box ``(x, y, w, h)`` reaches within ``tol_px`` of the image border.

    Formats without a truncation flag (YOLO, CSV) mark such boxes ``partial``: the
    object most likely continues outside the image.

    Examples
    --------
    >>> touches_border(0.5, 10, 5, 5, width=100, height=100), touches_border(10, 10, 5, 5,
    ...     width=100, height=100)
    (True, False)
    """
    return bool(x <= tol_px or y <= tol_px or x + w >= width - tol_px
                or y + h >= height - tol_px)


def split_names(root: Path, split: str) -> list[str]:
    """Sample names of one split listed in ``root/split.json`` (``{split: [names]}``)."""
    from workbench.fileio import read_json

    doc = read_json(root / "split.json")
    if split not in doc:
        raise WorkbenchError(f"split {split!r} not found; it has {sorted(doc)}",
                             path=root / "split.json")
    return [str(n) for n in doc[split]]
