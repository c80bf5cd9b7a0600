"""Data sets: synthetic presets and readers/writers of the field's formats.

Every loader returns a :class:`Dataset`; :func:`load` takes a spec string such as
``synth:doors?n=900&seed=0``, ``hedau:PATH``, ``yolo:PATH?classes=door`` or
``coco:FILE`` (see :mod:`workbench.datasets.spec`).
"""

from workbench.datasets._common import BoxCheck, FileDataset
from workbench.datasets.base import Dataset, ListDataset, concat
from workbench.datasets.coco import (
    CocoDataset,
    load_coco,
    load_detections,
    save_dataset,
    write_coco,
    write_detections,
)
from workbench.datasets.csv_boxes import load_csv_boxes, write_csv_boxes
from workbench.datasets.folder import load_folder
from workbench.datasets.hedau import HedauDataset, load_hedau
from workbench.datasets.lsun import (
    load_lsun,
    lsun_face_polygons,
    lsun_type_and_keypoints,
    write_lsun_json,
)
from workbench.datasets.spec import SCHEMES, load, parse_spec
from workbench.datasets.yolo import load_yolo, write_yolo
from workbench.datasets.yorkurban import load_yorkurban

__all__ = [
    "Dataset",
    "ListDataset",
    "concat",
    "FileDataset",
    "BoxCheck",
    "CocoDataset",
    "load_coco",
    "write_coco",
    "save_dataset",
    "write_detections",
    "load_detections",
    "load_yolo",
    "write_yolo",
    "load_csv_boxes",
    "write_csv_boxes",
    "HedauDataset",
    "load_hedau",
    "load_yorkurban",
    "load_lsun",
    "write_lsun_json",
    "lsun_face_polygons",
    "lsun_type_and_keypoints",
    "load_folder",
    "load",
    "parse_spec",
    "SCHEMES",
]
