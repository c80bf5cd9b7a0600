"""Jupyter labelling app for boxes (door/text/sign) and room surfaces.

The thesis labelled its data with MATLAB's Ground Truth Labeler; this package
does the same in JupyterLab or Voila: :class:`Labeler` (the app),
:class:`LabelSession` (the autosaved COCO model with undo/redo), the sources it
reads (:func:`open_source`) and the automations (:func:`propagate`,
:func:`prefill_layout`). See ``docs/labelling.md``.
"""

from labelling.app import Labeler
from labelling.automation import (
    PropagationResult,
    box_layout,
    default_box_layout,
    drag_corner,
    prefill_layout,
    propagate,
)
from labelling.session import DEFAULT_CLASSES, DEFAULT_TAGS, Change, LabelSession
from labelling.sources import (
    ArraySource,
    DatasetSource,
    FolderSource,
    Source,
    VideoSource,
    open_source,
)
from labelling.widget import LabelCanvas

__all__ = [
    "Labeler",
    "LabelSession",
    "LabelCanvas",
    "Change",
    "DEFAULT_CLASSES",
    "DEFAULT_TAGS",
    "Source",
    "FolderSource",
    "VideoSource",
    "DatasetSource",
    "ArraySource",
    "open_source",
    "PropagationResult",
    "propagate",
    "prefill_layout",
    "box_layout",
    "default_box_layout",
    "drag_corner",
]
