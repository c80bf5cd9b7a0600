"""Counts that describe a data set: boxes per class and visibility, faces, layouts."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from workbench.annotation import BOX_FACES, FACE_CODES, FACES
from workbench.datasets.base import Dataset
from workbench.datasets.folds import dataset_groups

__all__ = ["DatasetSummary", "summarize"]


@dataclass
class DatasetSummary:
    """What a data set holds, from its annotations only (no image decoding).

    Attributes
    ----------
    name : str
    n_images : int
    n_boxes : int
    classes : dict[str, int]
        Boxes per class (ignore regions excluded).
    visibility : dict[str, dict[str, int]]
        Per class, boxes ``full`` / ``partial`` (truncated or occluded).
    n_ignore : int
        Ignore regions.
    n_layouts : int
        Images with a room layout (polygons, face maps, corners or vanishing points).
    faces : dict[str, int]
        Images in which each face is visible (a polygon or label-map pixels).
    face_pixels : dict[str, float]
        Mean fraction of image pixels of each face in the visible label maps.
    n_vp : int
        Images with vanishing directions.
    room_types : dict[str, int]
        LSUN room types when known.
    sizes : dict[str, int]
        Image sizes ``WxH`` and how many images have each (the 5 most common).
    tags : dict[str, int]
        Scene tags.
    groups : dict[str, Any]
        With a ``groups=`` rule (cross-validation groups): the rule, how many groups
        and their smallest and largest size in images; empty otherwise.
    """

    name: str
    n_images: int
    n_boxes: int = 0
    classes: dict[str, int] = field(default_factory=dict)
    visibility: dict[str, dict[str, int]] = field(default_factory=dict)
    n_ignore: int = 0
    n_layouts: int = 0
    faces: dict[str, int] = field(default_factory=dict)
    face_pixels: dict[str, float] = field(default_factory=dict)
    n_vp: int = 0
    room_types: dict[str, int] = field(default_factory=dict)
    sizes: dict[str, int] = field(default_factory=dict)
    tags: dict[str, int] = field(default_factory=dict)
    groups: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lines(self) -> list[str]:
        """A readable report, one line per fact."""
        out = [f"data set   {self.name}", f"images     {self.n_images}"]
        if self.sizes:
            out.append("sizes      " + ", ".join(f"{k} ({v})" for k, v in self.sizes.items()))
        if self.tags:
            out.append("tags       " + ", ".join(f"{k} {v}" for k, v in self.tags.items()))
        if self.groups:
            g = self.groups
            out.append(f"groups     {g['n']} by {g['rule']} ({g['smallest']} to {g['largest']} "
                       "images each; cross-validation keeps each in one fold)")
        out.append(f"boxes      {self.n_boxes}" + (f" (+{self.n_ignore} ignore regions)"
                                                   if self.n_ignore else ""))
        for c, n in self.classes.items():
            v = self.visibility.get(c, {})
            out.append(f"  {c:<18} {n:>6}   full {v.get('full', 0):>6}   "
                       f"partial {v.get('partial', 0):>6}")
        if self.n_layouts:
            out.append(f"layouts    {self.n_layouts}")
            for f, n in self.faces.items():
                px = self.face_pixels.get(f)
                out.append(f"  {f:<18} {n:>6} images" +
                           (f"   {100 * px:5.1f} % of pixels" if px is not None else ""))
        if self.n_vp:
            out.append(f"vanishing  {self.n_vp} images with 3 directions")
        if self.room_types:
            out.append("room types " + ", ".join(f"{k}: {v}" for k, v in self.room_types.items()))
        return out


def summarize(dataset: Dataset) -> DatasetSummary:
    """Count classes, visibility, faces and layouts of a data set.

    Examples
    --------
    >>> from workbench.annotation import Annotation, Box
    >>> from workbench.datasets import ListDataset
    >>> a = Annotation("a.png", 4, 3, boxes=[Box(0, 0, 2, 2, "door", partial=True)])
    >>> s = summarize(ListDataset([a], [np.zeros((3, 4, 3), np.uint8)]))
    >>> s.classes, s.visibility
    ({'door': 1}, {'door': {'full': 0, 'partial': 1}})
    """
    classes: Counter[str] = Counter()
    vis: dict[str, Counter[str]] = {}
    faces: Counter[str] = Counter()
    pix: dict[str, list[float]] = {f: [] for f in FACES}
    sizes: Counter[str] = Counter()
    tags: Counter[str] = Counter()
    types: Counter[str] = Counter()
    n_ignore = n_layouts = n_vp = 0
    anns = dataset.annotations()
    for a in anns:
        sizes[f"{a.width}x{a.height}"] += 1
        tags.update(a.tags)
        for b in a.boxes:
            if b.ignore:
                n_ignore += 1
                continue
            classes[b.label] += 1
            vis.setdefault(b.label, Counter())["partial" if b.partial else "full"] += 1
        lay = a.layout
        if lay is None:
            continue
        has = bool(lay.polygons) or lay.fields is not None or lay.label_map is not None \
            or len(lay.corners) > 0 or lay.vp is not None
        n_layouts += has
        n_vp += lay.vp is not None
        if lay.room_type is not None:
            types[str(lay.room_type)] += 1
        visible = set(lay.polygons)
        if lay.label_map is not None:
            counts = np.bincount(np.asarray(lay.label_map).ravel(), minlength=8)
            total = lay.label_map.size
            for f in FACES:
                share = counts[FACE_CODES[f]] / total
                pix[f].append(float(share))
                if share > 0:
                    visible.add(f)
        faces.update(f for f in FACES if f in visible)
    keys = dataset_groups(dataset)
    sizes_of = Counter(keys or [])
    groups = {} if keys is None else {
        "rule": str(dataset.group_rule) if dataset.group_rule else "the parts' rules",
        "n": len(sizes_of),
        "smallest": min(sizes_of.values(), default=0), "largest": max(sizes_of.values(), default=0)}
    return DatasetSummary(
        name=dataset.name, n_images=len(anns), n_boxes=sum(classes.values()),
        classes=dict(sorted(classes.items())),
        visibility={c: {"full": v["full"], "partial": v["partial"]}
                    for c, v in sorted(vis.items())},
        n_ignore=n_ignore, n_layouts=n_layouts,
        faces={f: faces[f] for f in FACES if faces[f] or f in BOX_FACES and n_layouts
               and faces[f]},
        face_pixels={f: float(np.mean(v)) for f, v in pix.items() if v},
        n_vp=n_vp, room_types=dict(sorted(types.items(), key=lambda kv: int(kv[0]))),
        sizes=dict(sizes.most_common(5)), tags=dict(tags.most_common()), groups=groups)
