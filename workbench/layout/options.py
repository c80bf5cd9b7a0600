"""All options of the layout pipeline in one frozen dataclass, with dict round trip."""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field
from typing import Any

from workbench.errors import WorkbenchError
from workbench.layout.candidates import CandidateOptions
from workbench.layout.lines import LineOptions
from workbench.layout.scoring import ScoringOptions
from workbench.layout.surface import SurfaceOptions
from workbench.layout.vanishing import VanishingOptions

__all__ = ["LayoutOptions", "options_from_dict"]


@dataclass(frozen=True)
class LayoutOptions:
    """Options of :func:`workbench.layout.recover`, grouped by stage.

    Attributes
    ----------
    lines : LineOptions
    vanishing : VanishingOptions
    candidates : CandidateOptions
    surface : SurfaceOptions
    scoring : ScoringOptions
    min_side_px : int
        Smaller images give ``found=False``. Default 64.
    max_side_px : int
        Larger images are downscaled (with a warning) to this longer side; the
        result then describes the downscaled image. Default 4000.
    refine_rounds : int
        Rounds of local search over the best candidate's four rays. Default 2.
    top_k : int
        Ranked candidates kept in the result. Default 25.
    reestimate : bool
        Run Hedau's re-estimation pass when the model has one (surface labels
        recomputed with the first box's faces as region features, then the best
        ``scoring.n_fine`` candidates re-scored). Default False: on Hedau's
        images (5-fold CV) it lowered the median pixel error (12.8 % -> 12.6 %)
        but not the mean (18.0 % -> 18.1 %), at about 10 % more time.
    """

    lines: LineOptions = field(default_factory=LineOptions)
    vanishing: VanishingOptions = field(default_factory=VanishingOptions)
    candidates: CandidateOptions = field(default_factory=CandidateOptions)
    surface: SurfaceOptions = field(default_factory=SurfaceOptions)
    scoring: ScoringOptions = field(default_factory=ScoringOptions)
    min_side_px: int = 64
    max_side_px: int = 4000
    refine_rounds: int = 2
    top_k: int = 25
    reestimate: bool = False


def _build(cls, d: dict[str, Any], where: str):
    if not isinstance(d, dict):
        raise WorkbenchError(f"options {where} must be a mapping, got {type(d).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kw = {}
    for k, v in d.items():
        if k not in fields:
            hint = difflib.get_close_matches(k, fields, n=1)
            extra = f"; did you mean {hint[0]!r}?" if hint else ""
            raise WorkbenchError(f"unknown option {where}{k!r}{extra}")
        sub = {"lines": LineOptions, "vanishing": VanishingOptions,
               "candidates": CandidateOptions, "surface": SurfaceOptions,
               "scoring": ScoringOptions}.get(k) if cls is LayoutOptions else None
        if sub is not None:
            kw[k] = _build(sub, v, f"{where}{k}.")
        elif isinstance(v, list):
            kw[k] = tuple(v)
        else:
            kw[k] = v
    return cls(**kw)


def options_from_dict(d: dict[str, Any]) -> LayoutOptions:
    """Inverse of ``dataclasses.asdict(LayoutOptions(...))``; unknown keys are errors.

    Examples
    --------
    >>> o = LayoutOptions()
    >>> options_from_dict(dataclasses.asdict(o)) == o
    True
    """
    return _build(LayoutOptions, d, "")
