"""Landmark observations (doors, text plates, signs) and the landmark map.

A landmark is seen by the camera detector (``workbench.acf``) at a bearing and
located with the LIDAR range along it; it is *identified* by the text on its
plate (OCR) or, without text, by an appearance descriptor. Identity is what
lets the robot recognise a place it has visited (the thesis's argument, 1.2 and
6.4): two observations with the same identity are a loop-closure hypothesis, to
be checked (:class:`sim2d.slam.Slam`) before it may move the map.

Positions are not stored in the world frame: each observation is kept in the
frame of the keyframe it was made from, so the landmark map follows the
trajectory when the pose graph is optimised.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from workbench.errors import WorkbenchError

__all__ = ["LandmarkObservation", "Landmark", "LandmarkMap", "normalize_text"]


@dataclass(frozen=True)
class LandmarkObservation:
    """One detection of a landmark, in the robot (sensor) frame.

    Attributes
    ----------
    kind : str
        Detector class, e.g. "door", "plate", "sign".
    bearing_rad : float
        Direction of the landmark, radians, counter-clockwise from the robot's
        x axis (forward).
    range_m : float
        Distance, metres (LIDAR range along the bearing).
    text : str or None
        Recognised plate text (identity); None when there is none.
    descriptor : (D,) ndarray or None
        Appearance descriptor (identity when there is no text), compared by
        cosine similarity.
    confidence : float
        Detector score in [0, 1].
    stamp_s : float
        Time of the camera frame, seconds.
    """

    kind: str
    bearing_rad: float
    range_m: float
    text: str | None = None
    descriptor: np.ndarray | None = None
    confidence: float = 1.0
    stamp_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or not self.kind:
            raise WorkbenchError(f"LandmarkObservation: `kind` must be a non-empty str, "
                                 f"got {self.kind!r}")
        if not (np.isfinite(self.range_m) and self.range_m > 0):
            raise WorkbenchError(f"LandmarkObservation: `range_m` must be finite and > 0, "
                                 f"got {self.range_m}")
        if not np.isfinite(self.bearing_rad):
            raise WorkbenchError(f"LandmarkObservation: `bearing_rad` must be finite, "
                                 f"got {self.bearing_rad}")

    def local_xy(self) -> np.ndarray:
        """Position ``(x, y)`` in the sensor frame, metres."""
        return np.array([self.range_m * np.cos(self.bearing_rad),
                         self.range_m * np.sin(self.bearing_rad)])


def normalize_text(text: str | None) -> str | None:
    """Case- and space-insensitive form of plate text; None for empty text.

    Examples
    --------
    >>> normalize_text("  Room   3 ")
    'room 3'
    """
    if text is None:
        return None
    t = re.sub(r"\s+", " ", text).strip().casefold()
    return t or None


@dataclass
class Landmark:
    """A mapped landmark.

    Attributes
    ----------
    id : int
    kind : str
    text : str or None
        Plate text as first read.
    descriptor : (D,) ndarray or None
        Mean appearance descriptor.
    observations : list of (int, (2,) ndarray)
        ``(keyframe index, position in that keyframe's frame)``.
    position : (2,) ndarray
        World position, metres, from the current keyframe poses.
    observer_xy : (2,) ndarray
        Mean world position the robot saw it from (to approach it from the
        right side of a wall).
    last_seen_keyframe : int
    """

    id: int
    kind: str
    text: str | None
    descriptor: np.ndarray | None
    observations: list[tuple[int, np.ndarray]] = field(default_factory=list)
    position: np.ndarray = field(default_factory=lambda: np.zeros(2))
    observer_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    last_seen_keyframe: int = -1
    travelled_at_last_seen_m: float = 0.0

    @property
    def n_observations(self) -> int:
        return len(self.observations)


@dataclass
class LandmarkMap:
    """Landmarks and the identity test used for data association.

    Parameters
    ----------
    descriptor_min_similarity : float
        Cosine similarity at or above which two descriptors are the same landmark.
    """

    descriptor_min_similarity: float = 0.9
    landmarks: list[Landmark] = field(default_factory=list)

    def same_identity(self, lm: Landmark, obs: LandmarkObservation) -> bool:
        """Whether an observation carries the identity of a landmark (kind and text/descriptor)."""
        if lm.kind != obs.kind:
            return False
        t_lm, t_obs = normalize_text(lm.text), normalize_text(obs.text)
        if t_lm is not None or t_obs is not None:
            return t_lm == t_obs
        if lm.descriptor is None or obs.descriptor is None:
            return False
        a = np.asarray(lm.descriptor, dtype=float).ravel()
        b = np.asarray(obs.descriptor, dtype=float).ravel()
        if a.shape != b.shape:
            return False
        den = np.linalg.norm(a) * np.linalg.norm(b)
        return bool(den > 0 and float(a @ b) / den >= self.descriptor_min_similarity)

    def candidates(self, obs: LandmarkObservation) -> list[Landmark]:
        """Landmarks with the identity of ``obs``."""
        return [lm for lm in self.landmarks if self.same_identity(lm, obs)]

    def add(self, obs: LandmarkObservation) -> Landmark:
        """A new landmark from an observation (no observation attached yet)."""
        desc = None if obs.descriptor is None else np.asarray(obs.descriptor, dtype=float)
        lm = Landmark(len(self.landmarks), obs.kind, obs.text, desc)
        self.landmarks.append(lm)
        return lm

    def observe(self, lm: Landmark, keyframe: int, local_xy: np.ndarray,
                travelled_m: float) -> None:
        """Attach an observation in the frame of ``keyframe``."""
        lm.observations.append((int(keyframe), np.asarray(local_xy, dtype=float).copy()))
        lm.last_seen_keyframe = int(keyframe)
        lm.travelled_at_last_seen_m = float(travelled_m)

    def refresh(self, keyframe_poses: np.ndarray) -> None:
        """Recompute world positions from keyframe poses ``(K, 3)``."""
        for lm in self.landmarks:
            if not lm.observations:
                continue
            pts, obs_xy = [], []
            for k, xy in lm.observations:
                x, y, t = keyframe_poses[k]
                c, s = np.cos(t), np.sin(t)
                pts.append([x + c * xy[0] - s * xy[1], y + s * xy[0] + c * xy[1]])
                obs_xy.append([x, y])
            lm.position = np.mean(pts, axis=0)
            lm.observer_xy = np.mean(obs_xy, axis=0)

    def find(self, *, text: str | None = None, kind: str | None = None) -> list[Landmark]:
        """Mapped landmarks matching a plate text and/or kind (text case-insensitive)."""
        t = normalize_text(text)
        return [
            lm for lm in self.landmarks
            if lm.observations
            and (kind is None or lm.kind == kind)
            and (t is None or normalize_text(lm.text) == t)
        ]
