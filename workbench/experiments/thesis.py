"""The published numbers of the thesis's chapter 6, to print beside ours.

Values are read from the thesis text and figures (section in ``source``); ``None``
where the thesis gives no number (e.g. a LAMR shown only in a figure).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ThesisValue", "THESIS"]


@dataclass(frozen=True)
class ThesisValue:
    """One published result: AP and log-average miss rate of one configuration."""

    experiment: str
    row: str
    ap: float | None
    lamr: float | None
    n_train: int | None
    n_test: int | None
    source: str


THESIS: tuple[ThesisValue, ...] = (
    ThesisValue("feature_extractors", "mineigen", 0.1, None, 130, 50, "6.2.1, fig. 6.3"),
    ThesisValue("feature_extractors", "harris", 0.1, None, 130, 50, "6.2.1, fig. 6.2"),
    ThesisValue("feature_extractors", "surf", 0.0, 1.0, 130, 50, "6.2.1, fig. 6.1"),
    ThesisValue("training_size", "130", 0.1, None, 130, 50, "6.2.2, fig. 6.2"),
    ThesisValue("training_size", "170", 0.4, 0.8, 170, 50, "6.2.2, fig. 6.4"),
    ThesisValue("training_size", "300", 0.6, 0.5, 300, 50, "6.2.2, fig. 6.5"),
    ThesisValue("training_size", "900", 0.8, 0.4, 900, 50, "6.2.2, fig. 6.6"),
    ThesisValue("scene_analysis", "doors-full/raw", 0.8, 0.4, 900, 300, "6.2.2, fig. 6.6"),
    ThesisValue("scene_analysis", "doors-full/overlay", 1.0, 0.0, 900, 300,
                "6.3.1.1.1, fig. 6.7"),
    ThesisValue("scene_analysis", "doors-partial/overlay", 0.7, 0.4, 900, 300,
                "6.3.1.1.2, fig. 6.10"),
    ThesisValue("scene_analysis", "text-sign/overlay", 0.9, 0.2, 500, 150,
                "6.3.1.2, fig. 6.11"),
)


def thesis_value(experiment: str, row: str) -> ThesisValue | None:
    """The thesis's value for one row of an experiment, or None."""
    for v in THESIS:
        if v.experiment == experiment and v.row == row:
            return v
    return None
