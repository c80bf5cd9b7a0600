"""Hedau et al.'s room-layout ground truth (``NAME_labels.mat`` + ``Images/NAME.jpg``).

Each ``NAME_labels.mat`` holds (``ReadMe_data.txt`` of the authors, corrected
where the files say otherwise):

``gtPolyg``
    1 x 5 cell of polygons (some files have 1 x 4: the missing trailing faces are
    not visible), ``(N, 2)`` vertices ``(x, y)`` in MATLAB 1-based pixel
    coordinates, of the faces 1 floor, 2 middle wall, 3 right wall, 4 left wall,
    5 ceiling, as if the room were empty (an empty cell = face not visible).
``fields``
    ``(H, W)`` empty-room face mask with the same codes as ``gtPolyg``; value 6
    marks hand-drawn occlusion boundaries and openings (read as 0, no face).
``labels``
    ``(H, W)`` visible support regions. The ReadMe gives the ``gtPolyg`` order,
    but the files use **1 middle wall, 2 left wall, 3 right wall, 4 floor,
    5 ceiling**, 6 object, 7 unlabelled: in every third of the 209 training files
    (70 checked) the floor polygon's pixels are mostly 4 (or 6 under furniture),
    the middle wall's 1 and the left wall's 2; after this mapping the label map
    agrees with ``fields`` wherever both name a face (a test checks it on the
    real data when present).

The reader maps both to :data:`~workbench.annotation.FACE_CODES`
(1 floor, 2 left, 3 middle, 4 right, 5 ceiling, 6 object, 0 unlabelled) and
shifts polygons to 0-based pixel coordinates (pixel centres at integers, the
convention of :meth:`LayoutAnnotation.face_map`). Corners are the LSUN-style key
points of the ``fields`` map (:func:`corners_from_face_map`): points where three
regions meet, the outside of the image counting as one (room corners, and face
boundaries meeting the image border). Hand-drawn polygons of neighbouring faces
rarely share vertices exactly, so the map is more reliable than the vertices.

References
----------
V. Hedau, D. Hoiem, D. Forsyth, "Recovering the Spatial Layout of Cluttered
Rooms", ICCV 2009.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from workbench.annotation import FACE_CODES, Annotation, LayoutAnnotation
from workbench.datasets._common import split_names
from workbench.datasets._mat import load_mat
from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError
from workbench.imageio import read_image

__all__ = ["HedauDataset", "load_hedau", "read_hedau_labels", "HEDAU_FACES",
           "FIELDS_TO_CODE", "LABELS_TO_CODE", "corners_from_face_map"]

#: Hedau's gtPolyg order (cell index 1..5).
HEDAU_FACES: tuple[str, ...] = ("floor", "middle", "right", "left", "ceiling")
#: Hedau ``fields`` value -> our FACE_CODES value (6 = boundary/opening -> 0).
FIELDS_TO_CODE: dict[int, int] = {0: 0, 1: FACE_CODES["floor"], 2: FACE_CODES["middle"],
                                  3: FACE_CODES["right"], 4: FACE_CODES["left"],
                                  5: FACE_CODES["ceiling"], 6: 0, 7: 0}
#: Hedau ``labels`` value -> our FACE_CODES value (7 unlabelled -> 0).
LABELS_TO_CODE: dict[int, int] = {0: 0, 1: FACE_CODES["middle"], 2: FACE_CODES["left"],
                                  3: FACE_CODES["right"], 4: FACE_CODES["floor"],
                                  5: FACE_CODES["ceiling"], 6: FACE_CODES["object"], 7: 0}


def _lut(table: dict[int, int]) -> np.ndarray:
    lut = np.zeros(256, np.uint8)
    for k, v in table.items():
        lut[k] = v
    return lut


_FIELDS_LUT = _lut(FIELDS_TO_CODE)
_LABELS_LUT = _lut(LABELS_TO_CODE)


def corners_from_face_map(face_map: np.ndarray, *, merge_px: int = 3) -> np.ndarray:
    """Layout key points of an empty-room face map: where three regions meet.

    The image outside the border counts as a region, so the points are the room
    corners inside the image and the ends of face boundaries on the border (the
    key points of the LSUN layout types). Pixels of no face (0, or ``object``)
    take the face of their nearest face pixel first.

    Parameters
    ----------
    face_map : (H, W) uint8 ndarray
        :data:`~workbench.annotation.FACE_CODES` of the faces 1..5.
    merge_px : int
        Junction pixels closer than about this are one key point.

    Returns
    -------
    (K, 2) ndarray
        Key points ``(x, y)`` in pixels (pixel centres at integers), sorted by
        ``x`` then ``y``.

    Examples
    --------
    >>> m = np.ones((6, 8), np.uint8); m[:, 4:] = 3; m[4:, :] = 1; m[:4, :4] = 2
    >>> corners_from_face_map(m)
    array([[-0.5,  3.5],
           [ 3.5, -0.5],
           [ 3.5,  3.5],
           [ 7.5,  3.5]])
    """
    import cv2
    from scipy import ndimage

    m = np.asarray(face_map)
    valid = (m >= 1) & (m <= 5)
    if not valid.any():
        return np.zeros((0, 2))
    if not valid.all():  # nearest face pixel (labels number the valid pixels row-major)
        _, nearest = cv2.distanceTransformWithLabels((~valid).astype(np.uint8), cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        m = m[valid][nearest - 1]
    p = np.pad(m.astype(np.int16), 1, constant_values=-1)
    a, b, c, d = p[:-1, :-1], p[1:, :-1], p[:-1, 1:], p[1:, 1:]
    distinct = (1 + (b != a) + ((c != a) & (c != b))
                + ((d != a) & (d != b) & (d != c)))
    junction = distinct >= 3
    if not junction.any():
        return np.zeros((0, 2))
    groups, n = ndimage.label(ndimage.binary_dilation(junction, iterations=max(merge_px // 2, 1)),
                              structure=np.ones((3, 3)))
    rows, cols = np.nonzero(junction)
    g = groups[rows, cols]
    out = np.array([[cols[g == k].mean() - 0.5, rows[g == k].mean() - 0.5]
                    for k in range(1, n + 1) if np.any(g == k)])
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def read_hedau_labels(path: str | PathLike[str]) -> LayoutAnnotation:
    """Read one ``NAME_labels.mat`` as a :class:`LayoutAnnotation` (our face codes)."""
    p = Path(path)
    d = load_mat(p, ("gtPolyg", "fields", "labels"))
    fields, labels, g = d["fields"], d["labels"], d["gtPolyg"]
    if fields.ndim != 2 or labels.shape != fields.shape:
        raise WorkbenchError(f"'fields' {fields.shape} and 'labels' {labels.shape} must be "
                             "equal-sized 2D maps", path=p)
    for name, m in (("fields", fields), ("labels", labels)):
        if m.size and (m.min() < 0 or m.max() > 7):
            raise WorkbenchError(f"'{name}' has values outside 0..7 ({m.min()}..{m.max()})",
                                 path=p)
    if g.dtype != object or not 1 <= g.size <= 5:
        raise WorkbenchError(f"'gtPolyg' must be a 1x5 cell array (trailing empty faces may "
                             f"be missing), got {g.dtype} {g.shape}", path=p)
    polygons = {}
    for name, cell in zip(HEDAU_FACES, g.ravel()):
        a = np.asarray(cell, dtype=float)
        if a.size == 0:
            continue
        if a.ndim != 2 or a.shape[1] != 2:
            raise WorkbenchError(f"gtPolyg face {name!r} must be an (N, 2) array, got "
                                 f"{a.shape}", path=p)
        if len(a) >= 3:
            polygons[name] = a - 1.0
    h, w = fields.shape
    fm = _FIELDS_LUT[np.asarray(fields, np.uint8)]
    lm = _LABELS_LUT[np.asarray(labels, np.uint8)]
    return LayoutAnnotation(polygons=polygons, corners=corners_from_face_map(fm),
                            fields=fm, label_map=lm)


@dataclass
class HedauDataset(Dataset):
    """Hedau's layout data set: label files read on first use, images when indexed.

    Attributes
    ----------
    root : Path
    names : list of str
        Image names (``NAME`` of ``NAME_labels.mat``).
    """

    root: Path
    names: list[str]
    name: str = "hedau"
    _cache: dict[int, Annotation] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.names)

    def _image_path(self, index: int) -> Path:
        n = self.names[index]
        for folder in ("Images", "images", "."):
            for ext in (".jpg", ".JPG", ".jpeg", ".png"):
                p = self.root / folder / (n + ext)
                if p.is_file():
                    return p
        return self.root / "Images" / (n + ".jpg")

    def annotation(self, index: int) -> Annotation:
        if index not in self._cache:
            lay = read_hedau_labels(self.root / f"{self.names[index]}_labels.mat")
            h, w = lay.fields.shape
            rel = self._image_path(index).relative_to(self.root)
            self._cache[index] = Annotation(str(rel), w, h, layout=lay, tags=["room"])
        return self._cache[index]

    def image(self, index: int) -> np.ndarray:
        p = self._image_path(index)
        im = read_image(p)
        a = self.annotation(index)
        if im.shape[:2] != (a.height, a.width):
            raise WorkbenchError(f"image is {im.shape[1]}x{im.shape[0]} but its label maps are "
                                 f"{a.width}x{a.height}", path=p)
        return im


def load_hedau(root: str | PathLike[str], *, split: str | None = None) -> HedauDataset:
    """Open a folder of Hedau ``*_labels.mat`` files with images in ``Images/``.

    Parameters
    ----------
    root : path
    split : str, optional
        Name of a list in ``root/split.json`` (e.g. ``"images"``) giving the image
        names and their order; default: all label files, sorted.
    """
    r = Path(root)
    if not r.is_dir():
        raise WorkbenchError("Hedau folder not found", path=r)
    if split is not None:
        names = split_names(r, split)
    else:
        names = sorted(p.name[: -len("_labels.mat")] for p in r.glob("*_labels.mat"))
    if not names:
        raise WorkbenchError("no *_labels.mat files: is this Hedau's ground-truth folder?",
                             path=r)
    return HedauDataset(r, names, name=f"hedau:{r}")
