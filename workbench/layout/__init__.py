"""Room layout recovery from one image (Hedau, Hoiem, Forsyth 2009).

``recover(image)`` returns a :class:`RoomLayout`: the best box's face polygons
and corners, ranked candidates, a per-pixel face map, surface-label confidences
(floor, left, middle, right, ceiling, object), the vanishing points and focal
length, the free floor polygon and per-stage timings. ``load_model()`` loads the
shipped default model (``.npz`` + ``.json``, no pickle).
"""

from workbench.layout.candidates import CandidateOptions, generate_candidates
from workbench.layout.lines import LineOptions, LineSegments, detect_lines
from workbench.layout.model_io import LayoutModel, load_model, save_model
from workbench.layout.options import LayoutOptions
from workbench.layout.recover import RankedCandidate, RoomLayout, recover
from workbench.layout.scoring import ScoringOptions
from workbench.layout.surface import SurfaceOptions
from workbench.layout.vanishing import (
    VanishingOptions,
    VanishingPoints,
    estimate_vanishing_points,
)

__all__ = [
    "recover",
    "RoomLayout",
    "RankedCandidate",
    "load_model",
    "save_model",
    "LayoutModel",
    "LayoutOptions",
    "LineOptions",
    "LineSegments",
    "detect_lines",
    "VanishingOptions",
    "VanishingPoints",
    "estimate_vanishing_points",
    "CandidateOptions",
    "generate_candidates",
    "SurfaceOptions",
    "ScoringOptions",
]
