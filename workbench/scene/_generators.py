"""Random floor plans and camera poses for the synthetic data sets.

Corridors (Michigan-like: long straight corridors with doors, plates, signs, side
openings, small rooms behind open doors) and Hedau-like box rooms with furniture
clutter. Every function takes a :class:`numpy.random.Generator` and is
deterministic given it.
"""

from __future__ import annotations

import math

import numpy as np

from workbench.scene.plan import (
    Clutter,
    Door,
    FloorPlan,
    Opening,
    Room,
    Sign,
    TextPlate,
    Wall,
)

__all__ = ["random_corridor", "random_room", "look_at_yaw", "ROOM_NAMES"]

_WALL_COLORS = [(225, 222, 210), (235, 232, 222), (210, 212, 208), (220, 210, 185),
                (200, 215, 220), (215, 225, 205), (235, 225, 200), (190, 190, 195),
                (230, 215, 215)]
_FLOOR = [("tiles", (170, 160, 150)), ("tiles", (200, 195, 185)), ("tiles", (120, 120, 125)),
          ("carpet", (90, 100, 120)), ("carpet", (120, 95, 80)), ("carpet", (95, 110, 90)),
          ("wood", (160, 115, 75)), ("wood", (190, 150, 105)), ("concrete", (150, 150, 145))]
_DOOR_COLORS = [(150, 100, 60), (120, 80, 45), (180, 140, 90), (200, 200, 195),
                (60, 80, 120), (140, 40, 35), (150, 155, 160), (100, 120, 100), (210, 180, 130)]
_FRAME_COLORS = [(90, 70, 50), (200, 200, 200), (120, 120, 125), (60, 60, 60), (160, 130, 90)]
_PLATES = [((30, 60, 140), (255, 255, 255)), ((20, 20, 20), (255, 255, 255)),
           ((245, 245, 245), (20, 20, 20)), ((185, 185, 180), (15, 15, 15)),
           ((150, 20, 25), (255, 255, 255)), ((30, 100, 60), (255, 255, 255)),
           ((220, 200, 120), (30, 30, 30))]
_FURNITURE = {  # name: (size_m ranges), material, colours
    "bed": ((1.9, 2.1), (1.0, 1.6), (0.45, 0.6)),
    "table": ((1.0, 1.6), (0.7, 0.9), (0.72, 0.78)),
    "cabinet": ((0.8, 1.2), (0.4, 0.6), (1.6, 2.0)),
    "sofa": ((1.6, 2.2), (0.8, 0.95), (0.75, 0.9)),
    "chair": ((0.45, 0.55), (0.45, 0.55), (0.85, 1.0)),
    "desk": ((1.2, 1.6), (0.6, 0.8), (0.72, 0.76)),
    "shelf": ((0.8, 1.2), (0.3, 0.4), (1.8, 2.1)),
    "bin": ((0.35, 0.45), (0.35, 0.45), (0.6, 0.9)),
    "bench": ((1.2, 1.8), (0.4, 0.5), (0.42, 0.48)),
}
_FURNITURE_LOOK = [("wood", (120, 85, 55)), ("wood", (170, 130, 90)), ("metal", (150, 155, 160)),
                   ("carpet", (80, 90, 120)), ("carpet", (140, 60, 50)), ("paint", (60, 60, 65)),
                   ("paint", (220, 220, 215)), ("concrete", (140, 140, 135))]
ROOM_NAMES = ("Office", "Kitchen", "Library", "Meeting Room", "Seminar", "Storage", "Restroom",
              "Lecture Hall", "Server Room", "Print Room", "Lab", "Archive", "Reception",
              "Staff Only", "Workshop", "Studio")


def _pick(rng: np.random.Generator, seq):
    return seq[int(rng.integers(len(seq)))]


def _text(rng: np.random.Generator) -> str:
    r = rng.random()
    if r < 0.35:
        return f"{_pick(rng, 'ABCDEFGHK')}{int(rng.integers(1, 5))}{int(rng.integers(0, 40)):02d}"
    if r < 0.55:
        return f"Room {int(rng.integers(1, 5))}.{int(rng.integers(1, 40)):02d}"
    if r < 0.65:
        return f"{int(rng.integers(100, 500))}"
    if r < 0.75:
        return f"Lab {int(rng.integers(1, 20))}"
    return _pick(rng, ROOM_NAMES)


def _plate(rng, wall: int, offset: float, *, side: int = 1, text: str | None = None
           ) -> TextPlate:
    bg, fg = _pick(rng, _PLATES)
    if rng.random() < 0.5:
        bg, fg = fg, bg
    txt = text or _text(rng)
    w = float(np.clip(0.07 * len(txt) * rng.uniform(0.8, 1.2), 0.15, 0.45))
    return TextPlate(wall, offset, txt, elevation_m=float(rng.uniform(1.35, 1.75)),
                     width_m=w, height_m=float(rng.uniform(0.08, 0.16)), side=side,
                     font=int(rng.integers(0, 8)), color=bg, text_color=fg)


def _sign(rng, wall: int, offset: float, kind: str, *, elevation: float, side: int = 1
          ) -> Sign:
    if kind == "exit":
        color, sym = ((0, 140, 60), (255, 255, 255)) if rng.random() < 0.8 else \
            ((200, 30, 30), (255, 255, 255))
        w, h = float(rng.uniform(0.3, 0.45)), float(rng.uniform(0.15, 0.25))
    elif kind.startswith("arrow"):
        color, sym = _pick(rng, [((0, 140, 60), (255, 255, 255)), ((20, 70, 160), (255, 255, 255)),
                                 ((250, 250, 250), (20, 20, 20))])
        w = h = float(rng.uniform(0.15, 0.3))
    else:
        color, sym = _pick(rng, [((20, 70, 160), (255, 255, 255)), ((240, 240, 240), (20, 20, 20)),
                                 ((60, 60, 60), (255, 255, 255))])
        w = h = float(rng.uniform(0.15, 0.3))
    return Sign(wall, offset, kind=kind, elevation_m=elevation, width_m=w, height_m=h,
                side=side, color=color, symbol_color=sym)


def _door(rng, wall: int, offset: float, *, states=(0.7, 0.15, 0.15), side: int = 1) -> Door:
    style = _pick(rng, ["panel", "panel", "flush", "flush", "glass", "double"])
    width = float(rng.uniform(1.4, 1.8)) if style == "double" else float(rng.uniform(0.8, 1.0))
    state = str(rng.choice(["closed", "ajar", "open"], p=list(states)))
    return Door(wall, offset, width_m=width, height_m=float(rng.uniform(1.95, 2.15)), state=state,
                side=side, style=style, color=_pick(rng, _DOOR_COLORS),
                frame_color=_pick(rng, _FRAME_COLORS), handle=_pick(rng, ["lever", "knob"]),
                handle_side=_pick(rng, ["left", "right"]))


def _materials(rng) -> dict:
    wall_mat = str(rng.choice(["paint", "concrete", "wood", "tiles"], p=[0.75, 0.12, 0.08, 0.05]))
    floor_mat, floor_color = _pick(rng, _FLOOR)
    return dict(wall_material=wall_mat, wall_color=_pick(rng, _WALL_COLORS),
                floor_material=floor_mat, floor_color=floor_color,
                ceiling_material=str(rng.choice(["paint", "tiles"], p=[0.6, 0.4])),
                ceiling_color=_pick(rng, [(240, 240, 235), (225, 225, 220), (245, 242, 230)]))


def _jitter(color, rng, amount: float = 0.05):
    f = rng.uniform(1 - amount, 1 + amount)
    return tuple(int(np.clip(c * f, 0, 255)) for c in color)


def _back_room(walls: list[Wall], rooms: list[Room], x0: float, x1: float, y: float,
               depth: float, sign: int, height: float, color) -> None:
    """A small room behind a wall at ``y`` (beyond it in the ``sign`` direction), walls
    wound so their left side faces in."""
    y1 = y + sign * depth
    if sign > 0:   # north of the wall: CCW (x0,y) (x1,y) (x1,y1) (x0,y1); skip the shared wall
        pts = [(x1, y), (x1, y1), (x0, y1), (x0, y)]
    else:          # south: CCW is (x0,y1) (x1,y1) (x1,y) (x0,y)
        pts = [(x0, y), (x0, y1), (x1, y1), (x1, y)]
    for a, b in zip(pts[:-1], pts[1:]):
        walls.append(Wall(a, b, height_m=height, color=color))
    rooms.append(Room(f"room {len(rooms)}", [(x0, min(y, y1)), (x1, min(y, y1)),
                                            (x1, max(y, y1)), (x0, max(y, y1))]))


def random_corridor(rng: np.random.Generator, *, n_signs: tuple[int, int] = (1, 4),
                    plate_prob: float = 0.7) -> FloorPlan:
    """A straight east-west corridor ``[0, L] x [0, W]`` with doors on both long walls,
    plates beside them, signs, side openings with stubs, rooms behind open doors.

    Walls 0-3 are the corridor (south, east, north, west, left side facing in);
    ``rooms[0]`` is the corridor rectangle.
    """
    L = float(rng.uniform(14.0, 30.0))
    Wd = float(rng.uniform(1.8, 3.0))
    Hc = float(rng.uniform(2.45, 3.0))
    m = _materials(rng)
    col = m["wall_color"]
    end_col = _jitter(col, rng, 0.12)
    corners = [(0.0, 0.0), (L, 0.0), (L, Wd), (0.0, Wd)]
    walls = [Wall(corners[0], corners[1], height_m=Hc, material=m["wall_material"], color=col),
             Wall(corners[1], corners[2], height_m=Hc, color=end_col),
             Wall(corners[2], corners[3], height_m=Hc, material=m["wall_material"], color=col),
             Wall(corners[3], corners[0], height_m=Hc, color=end_col)]
    rooms = [Room("corridor", list(corners))]
    doors: list[Door] = []
    plates: list[TextPlate] = []
    signs: list[Sign] = []
    openings: list[Opening] = []

    # side openings with stub corridors (in wall coordinates: offset from the wall's a)
    used: dict[int, list[tuple[float, float]]] = {0: [], 2: []}
    for _ in range(int(rng.integers(0, 3))):
        wi = int(rng.choice([0, 2]))
        width = float(rng.uniform(1.5, 2.4))
        off = float(rng.uniform(2.5, L - 2.5))
        if any(abs(off - o) < (width + w) / 2 + 1.0 for o, w in used[wi]):
            continue
        used[wi].append((off, width))
        openings.append(Opening(wi, off, width_m=width, height_m=Hc))
        depth = float(rng.uniform(2.0, 4.0))
        # x range of the opening in world coordinates
        xc = off if wi == 0 else L - off
        x0, x1 = xc - width / 2, xc + width / 2
        sign = -1 if wi == 0 else 1
        y = 0.0 if wi == 0 else Wd
        _back_room(walls, rooms, x0, x1, y, depth, sign, Hc, col)
    # doors along both long walls
    for wi in (0, 2):
        off = float(rng.uniform(1.0, 3.0))
        while off < L - 1.2:
            d = _door(rng, wi, off)
            half = d.width_m / 2 + 0.6
            if off + half < L - 0.3 and not any(abs(off - o) < half + w / 2 + 0.3
                                               for o, w in used[wi]):
                used[wi].append((off, d.width_m + 0.6))
                doors.append(d)
                if d.state != "closed":
                    xc = off if wi == 0 else L - off
                    w_room = d.width_m + float(rng.uniform(1.0, 2.0))
                    sign = -1 if wi == 0 else 1
                    _back_room(walls, rooms, xc - w_room / 2, xc + w_room / 2,
                               0.0 if wi == 0 else Wd, float(rng.uniform(2.0, 3.5)), sign, Hc,
                               _pick(rng, _WALL_COLORS))
                if rng.random() < plate_prob:
                    side_sign = 1 if rng.random() < 0.5 else -1
                    po = off + side_sign * (d.width_m / 2 + float(rng.uniform(0.25, 0.45)))
                    if 0.3 < po < L - 0.3:
                        plates.append(_plate(rng, wi, po))
            off += float(rng.uniform(2.5, 6.5))
    # signs: exit on the end walls, others on the long walls
    for _ in range(int(rng.integers(n_signs[0], n_signs[1] + 1))):
        kind = str(rng.choice(["exit", "arrow-left", "arrow-right", "arrow-up", "arrow-down",
                               "restroom-men", "restroom-women", "accessible"],
                              p=[0.3, 0.12, 0.12, 0.08, 0.04, 0.12, 0.12, 0.1]))
        if kind == "exit" and rng.random() < 0.6:
            wi = int(rng.choice([1, 3]))
            off = float(rng.uniform(0.3, Wd - 0.3))
        else:
            wi = int(rng.choice([0, 2]))
            off = float(rng.uniform(0.5, L - 0.5))
            if any(abs(off - o) < w / 2 + 0.3 for o, w in used[wi]):
                continue
            used[wi].append((off, 0.4))
        elev = float(min(Hc - 0.25, rng.uniform(1.5, 2.3)))
        signs.append(_sign(rng, wi, off, kind, elevation=elev))
    # a little clutter along the long walls
    clutter = []
    for _ in range(int(rng.integers(0, 3))):
        kind = _pick(rng, ["bin", "bench", "cabinet", "chair"])
        size = tuple(float(rng.uniform(*r)) for r in _FURNITURE[kind])
        mat, c = _pick(rng, _FURNITURE_LOOK)
        x = float(rng.uniform(1.0, L - 1.0))
        south = rng.random() < 0.5
        y = size[1] / 2 + 0.02 if south else Wd - size[1] / 2 - 0.02
        clutter.append(Clutter((x, y), size, 0.0, material=mat, color=c))
    return FloorPlan(walls=walls, openings=openings, doors=doors, plates=plates, signs=signs,
                     clutter=clutter, rooms=rooms, ceiling_height_m=Hc,
                     floor_material=m["floor_material"], floor_color=m["floor_color"],
                     ceiling_material=m["ceiling_material"], ceiling_color=m["ceiling_color"],
                     name="corridor").validate()


def random_room(rng: np.random.Generator, *, max_clutter: int = 5,
                n_doors: tuple[int, int] = (0, 2), plate_prob: float = 0.4,
                sign_prob: float = 0.2) -> FloorPlan:
    """A Hedau-like box room ``[0, W] x [0, D]`` with furniture, doors, plates, signs."""
    W = float(rng.uniform(3.0, 7.0))
    D = float(rng.uniform(3.0, 7.0))
    Hc = float(rng.uniform(2.4, 3.2))
    m = _materials(rng)
    plan = FloorPlan.box_room(W, D, height_m=Hc, name="room")
    for k, w in enumerate(plan.walls):
        w.material = m["wall_material"] if rng.random() < 0.85 else "paint"
        w.color = _jitter(m["wall_color"], rng, 0.04 if k % 2 else 0.0)
    plan.floor_material, plan.floor_color = m["floor_material"], m["floor_color"]
    plan.ceiling_material, plan.ceiling_color = m["ceiling_material"], m["ceiling_color"]
    used: dict[int, list[tuple[float, float]]] = {i: [] for i in range(4)}
    for _ in range(int(rng.integers(n_doors[0], n_doors[1] + 1))):
        wi = int(rng.integers(4))
        ln = plan.walls[wi].length_m
        d = _door(rng, wi, 0.0, states=(0.85, 0.15, 0.0))
        off = float(rng.uniform(d.width_m / 2 + 0.2, ln - d.width_m / 2 - 0.2))
        if any(abs(off - o) < (d.width_m + w) / 2 + 0.3 for o, w in used[wi]):
            continue
        d.offset_m = off
        plan.doors.append(d)
        used[wi].append((off, d.width_m + 0.2))
        if rng.random() < plate_prob:
            po = off + (1 if rng.random() < 0.5 else -1) * (d.width_m / 2 + 0.3)
            if 0.3 < po < ln - 0.3:
                plan.plates.append(_plate(rng, wi, po))
    if rng.random() < sign_prob:
        wi = int(rng.integers(4))
        ln = plan.walls[wi].length_m
        off = float(rng.uniform(0.4, ln - 0.4))
        if not any(abs(off - o) < w / 2 + 0.3 for o, w in used[wi]):
            kind = _pick(rng, ["exit", "accessible", "restroom-men", "restroom-women"])
            plan.signs.append(_sign(rng, wi, off, kind, elevation=float(min(Hc - 0.3, 2.0))))
    # furniture: mostly against walls, rejection-sampled so boxes do not overlap
    placed: list[tuple[float, float, float, float]] = []
    for _ in range(int(rng.integers(1, max_clutter + 1)) if max_clutter > 0 else 0):
        kind = _pick(rng, list(_FURNITURE))
        sx, sy, sz = (float(rng.uniform(*r)) for r in _FURNITURE[kind])
        mat, col = _pick(rng, _FURNITURE_LOOK)
        for _try in range(10):
            if rng.random() < 0.75:  # against a wall, long side along it
                wi = int(rng.integers(4))
                if wi in (0, 2):
                    x = float(rng.uniform(sx / 2 + 0.05, W - sx / 2 - 0.05))
                    y = sy / 2 + 0.05 if wi == 0 else D - sy / 2 - 0.05
                    hx, hy, yaw = sx / 2, sy / 2, 0.0
                else:
                    y = float(rng.uniform(sx / 2 + 0.05, D - sx / 2 - 0.05))
                    x = W - sy / 2 - 0.05 if wi == 1 else sy / 2 + 0.05
                    hx, hy, yaw = sy / 2, sx / 2, math.pi / 2
            else:
                x = float(rng.uniform(1.0, W - 1.0))
                y = float(rng.uniform(1.0, D - 1.0))
                yaw = float(rng.uniform(-0.4, 0.4))
                r = math.hypot(sx, sy) / 2
                hx = hy = r
            if not (hx < x < W - hx + 1e-9 and hy < y < D - hy + 1e-9):
                continue
            if any(abs(x - px) < hx + qx and abs(y - py) < hy + qy for px, py, qx, qy in placed):
                continue
            placed.append((x, y, hx, hy))
            plan.clutter.append(Clutter((x, y), (sx, sy, sz), yaw, material=mat, color=col))
            break
    return plan.validate()


def look_at_yaw(eye_xy, target_xy) -> float:
    """Yaw (radians from +x) of the direction from ``eye_xy`` to ``target_xy``."""
    return math.atan2(target_xy[1] - eye_xy[1], target_xy[0] - eye_xy[0])
