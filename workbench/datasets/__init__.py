"""Data sets: synthetic presets and readers/writers of the field's formats.

Every loader returns a :class:`Dataset`; :func:`load` takes a spec string such as
``synth:doors?n=900&seed=0``, ``hedau:PATH``, ``yolo:PATH?classes=door`` or
``coco:FILE`` (see :mod:`workbench.datasets.spec`).
"""

from workbench.datasets._common import BoxCheck, FileDataset
from workbench.datasets.base import Dataset, ListDataset
from workbench.datasets.coco import (
    CocoDataset,
    load_coco,
    load_detections,
    save_dataset,
    write_coco,
    write_detections,
)

__all__ = [
    "Dataset",
    "ListDataset",
    "FileDataset",
    "BoxCheck",
    "CocoDataset",
    "load_coco",
    "write_coco",
    "save_dataset",
    "write_detections",
    "load_detections",
]
