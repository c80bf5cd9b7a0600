"""The indoor world model: a floor plan of walls with doors, plates, signs and clutter.

One plan feeds both the synthetic data sets (rendered by :mod:`workbench.scene.render`)
and the simulated TurtleBot3 world (:mod:`sim2d.world` builds pymunk segments from the
same walls), so what the detector is trained on is what the robot sees.

Frames and units
----------------
World coordinates are metres: ``x`` east, ``y`` north on the floor plane, ``z`` up,
the floor at ``z = 0``. A wall runs from ``a`` to ``b``; its *left* side (``side=+1``)
is the side of the normal ``n = (-dy, dx) / |d|`` where ``d = b - a``. Items on a wall
are placed by ``offset_m``: the distance of their centre from ``a`` along the wall.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_text

__all__ = [
    "MATERIALS",
    "DOOR_STATES",
    "SIGN_KINDS",
    "Wall",
    "Opening",
    "Door",
    "TextPlate",
    "Sign",
    "Clutter",
    "Room",
    "FloorPlan",
]

#: Procedural surface materials the renderer knows.
MATERIALS = ("paint", "wood", "tiles", "carpet", "concrete", "metal", "glass")
DOOR_STATES = ("closed", "ajar", "open")
SIGN_KINDS = (
    "arrow-left",
    "arrow-right",
    "arrow-up",
    "arrow-down",
    "restroom-men",
    "restroom-women",
    "accessible",
    "exit",
)

Color = tuple[int, int, int]
FORMAT_VERSION = 1


@dataclass
class Wall:
    """A vertical wall segment.

    Attributes
    ----------
    a, b : (float, float)
        End points on the floor plane, metres.
    height_m : float
        Height, metres (default 2.6).
    material : str
        One of :data:`MATERIALS`.
    color : (int, int, int)
        Base RGB colour of the material.
    thickness_m : float
        Thickness used for physics, metres.
    """

    a: tuple[float, float]
    b: tuple[float, float]
    height_m: float = 2.6
    material: str = "paint"
    color: Color = (225, 222, 210)
    thickness_m: float = 0.1

    @property
    def length_m(self) -> float:
        return float(np.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1]))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from ``a`` to ``b``."""
        d = np.subtract(self.b, self.a, dtype=float)
        return d / max(np.linalg.norm(d), 1e-12)

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the left side (``side=+1``)."""
        d = self.direction
        return np.array([-d[1], d[0]])

    def point_at(self, offset_m: float) -> np.ndarray:
        """World point ``(x, y)`` at ``offset_m`` metres from ``a`` along the wall."""
        return np.asarray(self.a, dtype=float) + offset_m * self.direction


@dataclass
class Opening:
    """A gap in a wall (a passage with no door leaf): nothing is drawn or collides there.

    ``offset_m`` is the centre of the gap along the wall; the gap spans the floor
    up to ``height_m``.
    """

    wall: int
    offset_m: float
    width_m: float = 1.0
    height_m: float = 2.1


@dataclass
class Door:
    """A door in a wall: frame, leaf and handle.

    Attributes
    ----------
    wall : int
        Index of the wall in :attr:`FloorPlan.walls`.
    offset_m : float
        Centre of the door along the wall from ``a``, metres.
    width_m, height_m : float
        Size of the door leaf, metres (default 0.9 x 2.05).
    state : str
        ``closed``, ``ajar`` (leaf turned ~25 degrees) or ``open`` (~85 degrees).
        An ajar or open door also opens the wall for physics.
    side : int
        +1 / -1: the side of the wall the door is seen from (and opens towards).
    style : str
        ``panel``, ``flush``, ``glass`` or ``double``.
    color, frame_color : (int, int, int)
        RGB of leaf and frame.
    handle : str
        ``lever`` or ``knob``; on the ``handle_side`` (``left`` / ``right``).
    """

    wall: int
    offset_m: float
    width_m: float = 0.9
    height_m: float = 2.05
    state: str = "closed"
    side: int = 1
    style: str = "panel"
    color: Color = (150, 100, 60)
    frame_color: Color = (90, 70, 50)
    handle: str = "lever"
    handle_side: str = "right"


@dataclass
class TextPlate:
    """A plate with text (room name or number) on a wall.

    ``elevation_m`` is the height of the plate's centre above the floor.
    """

    wall: int
    offset_m: float
    text: str
    elevation_m: float = 1.6
    width_m: float = 0.3
    height_m: float = 0.12
    side: int = 1
    font: int = 0
    color: Color = (30, 60, 140)
    text_color: Color = (255, 255, 255)


@dataclass
class Sign:
    """A pictogram sign on a wall: arrows, restroom, accessible, exit (:data:`SIGN_KINDS`)."""

    wall: int
    offset_m: float
    kind: str = "exit"
    elevation_m: float = 2.1
    width_m: float = 0.3
    height_m: float = 0.3
    side: int = 1
    color: Color = (0, 140, 60)
    symbol_color: Color = (255, 255, 255)


@dataclass
class Clutter:
    """A furniture box standing on the floor.

    ``center`` is ``(x, y)`` metres, ``size_m`` is ``(sx, sy, sz)`` along the box's own
    axes before the ``yaw_rad`` rotation about z.
    """

    center: tuple[float, float]
    size_m: tuple[float, float, float] = (0.8, 0.5, 0.8)
    yaw_rad: float = 0.0
    material: str = "wood"
    color: Color = (120, 85, 55)


@dataclass
class Room:
    """A named region of the plan (for navigation goals and reports)."""

    name: str
    polygon: list[tuple[float, float]]


@dataclass
class FloorPlan:
    """An indoor world: walls with doors, plates and signs, furniture, floor and ceiling.

    Examples
    --------
    >>> plan = FloorPlan.box_room(4.0, 3.0)
    >>> len(plan.walls), plan.walls[0].length_m
    (4, 4.0)
    >>> FloorPlan.from_json(plan.to_json()) == plan
    True
    """

    walls: list[Wall] = field(default_factory=list)
    openings: list[Opening] = field(default_factory=list)
    doors: list[Door] = field(default_factory=list)
    plates: list[TextPlate] = field(default_factory=list)
    signs: list[Sign] = field(default_factory=list)
    clutter: list[Clutter] = field(default_factory=list)
    rooms: list[Room] = field(default_factory=list)
    ceiling_height_m: float = 2.6
    floor_material: str = "tiles"
    floor_color: Color = (170, 160, 150)
    ceiling_material: str = "paint"
    ceiling_color: Color = (240, 240, 235)
    name: str = "plan"

    # ----------------------------------------------------------------- builders
    @classmethod
    def box_room(
        cls, width_m: float, depth_m: float, *, height_m: float = 2.6, name: str = "room"
    ) -> FloorPlan:
        """A rectangular room ``[0, width] x [0, depth]``; walls wound counter-clockwise
        so their left side (``side=+1``) faces the inside."""
        c = [(0.0, 0.0), (width_m, 0.0), (width_m, depth_m), (0.0, depth_m)]
        walls = [Wall(c[i], c[(i + 1) % 4], height_m=height_m) for i in range(4)]
        return cls(walls=walls, ceiling_height_m=height_m, name=name,
                   rooms=[Room(name, list(c))])

    # ----------------------------------------------------------------- checks
    def validate(self, *, source: str | None = None) -> FloorPlan:
        """Check indices, sizes and names; raise WorkbenchError naming the problem."""
        n = len(self.walls)
        for i, w in enumerate(self.walls):
            if w.length_m <= 1e-6:
                raise WorkbenchError(f"wall {i} has zero length", path=source)
            if w.height_m <= 0:
                raise WorkbenchError(f"wall {i} height_m must be > 0, got {w.height_m}",
                                     path=source)
            if w.material not in MATERIALS:
                raise WorkbenchError(
                    f"wall {i} material {w.material!r} unknown; expected one of {MATERIALS}",
                    path=source)
        for kind in ("openings", "doors", "plates", "signs"):
            for j, item in enumerate(getattr(self, kind)):
                if not 0 <= item.wall < n:
                    raise WorkbenchError(
                        f"{kind}[{j}] refers to wall {item.wall}, but the plan has {n} walls",
                        path=source)
                length = self.walls[item.wall].length_m
                if not 0 <= item.offset_m <= length:
                    raise WorkbenchError(
                        f"{kind}[{j}] offset_m={item.offset_m} is outside wall {item.wall} "
                        f"(length {length:.2f} m)", path=source)
        for j, d in enumerate(self.doors):
            if d.state not in DOOR_STATES:
                raise WorkbenchError(f"doors[{j}] state {d.state!r} unknown; expected one of "
                                     f"{DOOR_STATES}", path=source)
        for j, s in enumerate(self.signs):
            if s.kind not in SIGN_KINDS:
                raise WorkbenchError(f"signs[{j}] kind {s.kind!r} unknown; expected one of "
                                     f"{SIGN_KINDS}", path=source)
        return self

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of all wall end points, metres."""
        if not self.walls:
            return (0.0, 0.0, 0.0, 0.0)
        pts = np.array([w.a for w in self.walls] + [w.b for w in self.walls], dtype=float)
        return (*pts.min(axis=0).tolist(), *pts.max(axis=0).tolist())

    def wall_gaps(self, wall: int) -> list[tuple[float, float]]:
        """Intervals ``(start_m, end_m)`` along a wall with no solid wall: openings, and
        doors that are ajar or open."""
        gaps = [(o.offset_m - o.width_m / 2, o.offset_m + o.width_m / 2)
                for o in self.openings if o.wall == wall]
        gaps += [(d.offset_m - d.width_m / 2, d.offset_m + d.width_m / 2)
                 for d in self.doors if d.wall == wall and d.state != "closed"]
        return sorted(gaps)

    def solid_segments(self) -> list[tuple[np.ndarray, np.ndarray, int]]:
        """The walls cut at their gaps: a list of ``(a, b, wall_index)`` in metres.

        This is what collides and what a LIDAR sees (closed doors are solid).
        """
        out = []
        for i, w in enumerate(self.walls):
            start = 0.0
            for g0, g1 in self.wall_gaps(i):
                g0, g1 = max(g0, 0.0), min(g1, w.length_m)
                if g0 > start + 1e-6:
                    out.append((w.point_at(start), w.point_at(g0), i))
                start = max(start, g1)
            if w.length_m > start + 1e-6:
                out.append((w.point_at(start), w.point_at(w.length_m), i))
        return out

    # ----------------------------------------------------------------- JSON
    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["format_version"] = FORMAT_VERSION
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str | None = None) -> FloorPlan:
        if not isinstance(d, dict):
            raise WorkbenchError("a floor plan must be a JSON object", path=source)
        version = d.get("format_version", FORMAT_VERSION)
        if version > FORMAT_VERSION:
            raise WorkbenchError(
                f"floor plan format version {version} is newer than this workbench "
                f"supports ({FORMAT_VERSION}); upgrade scene-workbench", path=source)
        kinds = {"walls": Wall, "openings": Opening, "doors": Door, "plates": TextPlate,
                 "signs": Sign, "clutter": Clutter, "rooms": Room}
        known = {f.name for f in fields(cls)} | {"format_version"}
        unknown = set(d) - known
        if unknown:
            raise WorkbenchError(f"unknown floor plan keys {sorted(unknown)}", path=source)
        kw: dict[str, Any] = {}
        for key, value in d.items():
            if key == "format_version":
                continue
            if key in kinds:
                typ = kinds[key]
                names = {f.name for f in fields(typ)}
                items = []
                for j, item in enumerate(value or []):
                    if not isinstance(item, dict):
                        raise WorkbenchError(f"{key}[{j}] must be an object", path=source)
                    bad = set(item) - names
                    if bad:
                        raise WorkbenchError(f"{key}[{j}] has unknown keys {sorted(bad)}",
                                             path=source)
                    try:
                        items.append(typ(**_tuples(item)))
                    except TypeError as e:
                        raise WorkbenchError(f"{key}[{j}]: {e}", path=source) from e
                kw[key] = items
            else:
                kw[key] = tuple(value) if isinstance(value, list) else value
        return cls(**kw).validate(source=source)

    @classmethod
    def from_json(cls, text: str, *, source: str | None = None) -> FloorPlan:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise WorkbenchError(f"malformed JSON at line {e.lineno}: {e.msg}",
                                 path=source) from e
        return cls.from_dict(d, source=source)

    def save(self, path: str | PathLike[str]) -> Path:
        return atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | PathLike[str]) -> FloorPlan:
        p = Path(path)
        if not p.is_file():
            raise WorkbenchError("floor plan file not found", path=p)
        return cls.from_json(p.read_text(encoding="utf-8"), source=str(p))


def _tuples(item: dict[str, Any]) -> dict[str, Any]:
    """JSON lists back to tuples (points, colours, sizes); lists of points stay lists."""
    out = {}
    for k, v in item.items():
        if isinstance(v, list) and v and isinstance(v[0], list):
            out[k] = [tuple(p) for p in v]
        elif isinstance(v, list):
            out[k] = tuple(v)
        else:
            out[k] = v
    return out
