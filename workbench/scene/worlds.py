"""Built-in floor plans for the simulated TurtleBot3 and for rendered data sets.

Three worlds, each a :class:`~workbench.scene.plan.FloorPlan` in metres (x east,
y north), saved and loaded as JSON with :meth:`FloorPlan.save` / :meth:`FloorPlan.load`:

``house``
    About 15 x 10 m like ROBOTIS' ``turtlebot3_house``: six rooms either side of an
    east-west corridor, each joined to it by an open door with a name plate
    ("Room 1", "Kitchen", ...), direction and exit signs in the corridor, and
    furniture in the rooms (the Gazebo world of thesis 6.4.1).
``corridor-loop``
    A rectangular loop of 2 m wide corridors round a closed block: long, similar
    looking walls with regularly spaced closed doors and pilasters. Odometry drift accumulates
    over a lap, so the robot must recognise where it started (loop closure); the
    door plates carry distinct numbers and serve as landmarks (thesis 4.6).
``turtlebot3-world``
    The hexagonal arena of ``turtlebot3_world`` with a 3 x 3 grid of pillars.

Examples
--------
>>> plan = house()
>>> xmin, ymin, xmax, ymax = plan.bounds()
>>> (xmax - xmin, ymax - ymin)
(15.0, 10.0)
>>> sorted(p.text for p in plan.plates)[:3]
['Bathroom', 'Kitchen', 'Office']
>>> sorted(WORLDS)
['corridor-loop', 'house', 'turtlebot3-world']
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from workbench.errors import WorkbenchError
from workbench.scene.plan import Clutter, Door, FloorPlan, Room, Sign, TextPlate, Wall

__all__ = ["house", "corridor_loop", "turtlebot3_world", "WORLDS", "world", "SPAWNS",
           "ROUTES"]

_WALL = (225, 222, 210)
_CORRIDOR = (205, 210, 200)
_OUTER = (215, 205, 190)
_HOUSE_PLATE = {"elevation_m": 1.3, "width_m": 0.4, "height_m": 0.16}
_END_PLATE_COLORS = ((30, 60, 140), (120, 30, 40), (20, 90, 60), (40, 40, 40))


def _rect_ccw(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def house() -> FloorPlan:
    """A 15 x 10 m house: six rooms off an east-west corridor, doors with name plates.

    The corridor spans ``4 <= y <= 6`` m over the whole width. Rooms south of it
    (``y < 4``) and north of it (``y > 6``) are 5 m wide; each opens onto the
    corridor through an open 0.9 m door whose plate hangs beside it on the corridor
    side. The robot's default spawn is the corridor's west end, facing east.

    Returns
    -------
    FloorPlan
        Named ``"house"``; walls 0-3 are the outer walls (counter-clockwise, their
        left side facing in), 4 and 5 the corridor walls (left side facing the
        corridor), 6-9 the partitions between rooms.
    """
    walls = [
        Wall((0.0, 0.0), (15.0, 0.0), color=_OUTER),     # 0 south
        Wall((15.0, 0.0), (15.0, 10.0), color=_OUTER),   # 1 east
        Wall((15.0, 10.0), (0.0, 10.0), color=_OUTER),   # 2 north
        Wall((0.0, 10.0), (0.0, 0.0), color=_OUTER),     # 3 west
        Wall((0.0, 4.0), (15.0, 4.0), color=_CORRIDOR),  # 4 corridor south wall, faces north
        Wall((15.0, 6.0), (0.0, 6.0), color=_CORRIDOR),  # 5 corridor north wall, faces south
        Wall((5.0, 0.0), (5.0, 4.0), material="wood", color=(200, 180, 150)),   # 6
        Wall((10.0, 0.0), (10.0, 4.0)),                                          # 7
        Wall((5.0, 6.0), (5.0, 10.0), material="wood", color=(200, 180, 150)),  # 8
        Wall((10.0, 6.0), (10.0, 10.0)),                                         # 9
    ]
    south = [("Room 1", 2.5), ("Room 2", 7.5), ("Room 3", 12.5)]
    # name plates 0.4 x 0.16 m centred 1.3 m high: legible for the 0.18 m high camera
    # from 2.7-3.5 m (the default 0.3 x 0.12 m at 1.6 m enters its field of view only
    # beyond 3.3 m, where it is 40 px wide at best)
    north = [("Kitchen", 2.5), ("Room 4", 7.5), ("Office", 12.5)]
    doors: list[Door] = []
    plates: list[TextPlate] = []
    door_colors = [(150, 100, 60), (120, 80, 50), (170, 120, 70)]
    for k, (name, x) in enumerate(south):
        off = x  # wall 4 runs west -> east from x = 0
        doors.append(Door(4, off, state="open", side=1, color=door_colors[k % 3]))
        plates.append(TextPlate(4, off + 0.85, name, side=1, font=k % 2, **_HOUSE_PLATE))
    for k, (name, x) in enumerate(north):
        off = 15.0 - x  # wall 5 runs east -> west from x = 15
        doors.append(Door(5, off, state="open", side=1, color=door_colors[(k + 1) % 3],
                          style="flush" if k == 1 else "panel"))
        plates.append(TextPlate(5, off + 0.85, name, side=1, font=(k + 1) % 2,
                                **_HOUSE_PLATE))
    # the bathroom is reached from the office through an inner door in partition 9
    doors.append(Door(9, 2.0, state="open", side=1, width_m=0.8))
    plates.append(TextPlate(9, 2.8, "Bathroom", side=1, elevation_m=1.5))
    signs = [
        Sign(3, 5.0, "exit", side=1, elevation_m=2.1),                  # west end of corridor
        Sign(4, 5.0, "arrow-right", side=1, color=(20, 60, 150)),
        Sign(5, 10.0, "arrow-left", side=1, color=(20, 60, 150)),
        Sign(1, 5.0, "exit", side=1, elevation_m=2.1),                  # east end
        Sign(4, 10.0, "restroom-men", side=1, color=(20, 60, 150)),
        Sign(5, 5.0, "accessible", side=1, color=(20, 60, 150)),
    ]
    clutter = [
        Clutter((1.2, 1.0), (1.9, 0.9, 0.5), material="wood", color=(150, 110, 90)),  # bed
        Clutter((4.2, 3.1), (0.5, 0.5, 0.8)),                                          # nightstand
        Clutter((7.5, 1.4), (1.2, 0.8, 0.75)),                                         # desk
        Clutter((13.8, 1.0), (0.6, 1.6, 1.9), material="wood", color=(100, 70, 40)),  # wardrobe
        Clutter((11.2, 2.8), (0.8, 0.8, 0.45), material="carpet", color=(80, 90, 120)),
        Clutter((2.5, 8.2), (1.4, 0.9, 0.75), color=(140, 100, 70)),                   # table
        Clutter((0.45, 9.3), (0.8, 0.6, 0.9), material="metal", color=(190, 190, 195)),
        Clutter((7.5, 9.2), (2.0, 0.8, 0.8), material="carpet", color=(90, 60, 60)),   # sofa
        Clutter((12.6, 9.2), (1.4, 0.7, 0.75)),                                        # office desk
        Clutter((14.4, 7.3), (0.6, 0.5, 1.8), material="metal", color=(120, 120, 130)),
        Clutter((6.0, 5.6), (0.4, 0.35, 0.9), material="metal", color=(60, 90, 60)),   # bin
    ]
    rooms = [
        Room("Corridor", _rect_ccw(0, 4, 15, 6)),
        Room("Room 1", _rect_ccw(0, 0, 5, 4)),
        Room("Room 2", _rect_ccw(5, 0, 10, 4)),
        Room("Room 3", _rect_ccw(10, 0, 15, 4)),
        Room("Kitchen", _rect_ccw(0, 6, 5, 10)),
        Room("Room 4", _rect_ccw(5, 6, 10, 10)),
        Room("Office", _rect_ccw(10, 6, 15, 10)),
    ]
    return FloorPlan(walls=walls, doors=doors, plates=plates, signs=signs, clutter=clutter,
                     rooms=rooms, floor_material="tiles", name="house").validate()


def corridor_loop(*, width_m: float = 20.0, depth_m: float = 12.0,
                  corridor_m: float = 2.0, door_spacing_m: float = 4.0) -> FloorPlan:
    """A rectangular loop of corridors round a closed block, with numbered closed doors.

    Parameters
    ----------
    width_m, depth_m : float
        Outer size of the loop, metres (default 20 x 12).
    corridor_m : float
        Corridor width, metres (default 2).
    door_spacing_m : float
        Distance between doors along the inner block's walls, metres.

    Returns
    -------
    FloorPlan
        Walls 0-3: the outer rectangle (counter-clockwise, left side facing in);
        walls 4-7: the inner block (clockwise, left side facing the corridor). Doors
        sit on the inner walls, each with a plate ``"Room 1NN"`` beside it.
    """
    if min(width_m, depth_m) <= 2 * corridor_m + 1.0 or corridor_m <= 0.5:
        raise WorkbenchError(
            f"corridor_loop: width_m={width_m} and depth_m={depth_m} must exceed "
            f"2 * corridor_m + 1 = {2 * corridor_m + 1}, and corridor_m > 0.5")
    W, D, c = float(width_m), float(depth_m), float(corridor_m)
    outer = _rect_ccw(0, 0, W, D)
    walls = [Wall(outer[i], outer[(i + 1) % 4], color=_CORRIDOR) for i in range(4)]
    inner = [(c, c), (c, D - c), (W - c, D - c), (W - c, c)]  # clockwise
    walls += [Wall(inner[i], inner[(i + 1) % 4], color=_CORRIDOR) for i in range(4)]
    doors: list[Door] = []
    plates: list[TextPlate] = []
    number = 101
    for wi in range(4, 8):
        length = walls[wi].length_m
        n = int((length - 1.0) // door_spacing_m)
        for k in range(n):
            off = 1.5 + k * door_spacing_m
            if off + 1.2 > length:
                break
            doors.append(Door(wi, off, state="closed", side=1, style="flush",
                              color=(140, 110, 80)))
            plates.append(TextPlate(wi, off + 0.8, f"Room {number}", side=1))
            number += 1
    # wayfinding plates on the end wall of every corridor, facing down it: the only
    # plates a 0.18 m high camera sees head-on (the door plates beside the doors are seen
    # at a grazing angle from the corridor's centre line, 4-8 px wide, unreadable). Big
    # lettering (0.6 x 0.25 m) with its centre at 1.2 m, the low end of the ADA
    # mounting band, so that it enters the camera's 48 degree vertical field of view
    # from 2.6 m, inside the LDS-01's 3.5 m range. Distinct names: the places a robot
    # can recognise after a lap (thesis 4.6).
    ends = [(1, 1.0, "Library"), (1, D - 1.0, "Lifts"), (2, 1.0, "Stairs"),
            (2, W - 1.0, "Offices"), (3, 1.0, "Archive"), (3, D - 1.0, "Cafe"),
            (0, 1.0, "Labs"), (0, W - 1.0, "Garden")]
    for k, (wi, off, name) in enumerate(ends):
        plates.append(TextPlate(wi, off, name, elevation_m=1.2, width_m=0.6, height_m=0.25,
                                side=1, font=k % 2, color=_END_PLATE_COLORS[k % 4]))
    signs = [Sign(0, W / 2, "exit", side=1), Sign(2, W / 2, "arrow-left", side=1,
                                                    color=(20, 60, 150))]
    # pilasters on the outer walls every 3 m: the corridors look alike (a LIDAR alone
    # cannot tell them apart), but a flat 20 m corridor would also defeat scan matching
    clutter = []
    for x in np.arange(3.0, W - 1.0, 3.0):
        clutter.append(Clutter((float(x), 0.125), (0.3, 0.15, 2.6), material="concrete",
                               color=(200, 200, 195)))
        clutter.append(Clutter((float(W - x), D - 0.125), (0.3, 0.15, 2.6),
                               material="concrete", color=(200, 200, 195)))
    for y in np.arange(3.0, D - 1.0, 3.0):
        clutter.append(Clutter((0.125, float(y)), (0.15, 0.3, 2.6), material="concrete",
                               color=(200, 200, 195)))
        clutter.append(Clutter((W - 0.125, float(D - y)), (0.15, 0.3, 2.6),
                               material="concrete", color=(200, 200, 195)))
    clutter.append(Clutter((W - c / 2, D / 2 + 1.5), (0.5, 0.5, 0.9), material="metal",
                           color=(70, 100, 70)))
    rooms = [Room("Loop", outer)]
    return FloorPlan(walls=walls, doors=doors, plates=plates, signs=signs, clutter=clutter,
                     rooms=rooms, floor_material="carpet", name="corridor-loop").validate()


def turtlebot3_world(*, radius_m: float = 2.2, pillar_spacing_m: float = 1.1) -> FloorPlan:
    """The hexagonal ``turtlebot3_world`` arena with a 3 x 3 grid of pillars.

    Parameters
    ----------
    radius_m : float
        Circumradius of the hexagon, metres; the centre is the origin.
    pillar_spacing_m : float
        Distance between neighbouring pillars, metres.
    """
    if radius_m <= 1.5 * pillar_spacing_m:
        raise WorkbenchError(f"turtlebot3_world: radius_m={radius_m} must exceed "
                             f"1.5 * pillar_spacing_m = {1.5 * pillar_spacing_m}")
    ang = np.deg2rad(np.arange(6) * 60.0 + 30.0)
    corners = [(round(float(radius_m * np.cos(a)), 6), round(float(radius_m * np.sin(a)), 6))
               for a in ang]
    walls = [Wall(corners[i], corners[(i + 1) % 6], height_m=0.5, color=(120, 160, 120))
             for i in range(6)]
    s = pillar_spacing_m
    clutter = [Clutter((i * s, j * s), (0.24, 0.24, 0.5), material="metal",
                       color=(180, 180, 180))
               for i in (-1, 0, 1) for j in (-1, 0, 1)]
    return FloorPlan(walls=walls, clutter=clutter, rooms=[Room("Arena", corners)],
                     ceiling_height_m=2.6, floor_material="concrete",
                     name="turtlebot3-world").validate()


#: World name -> builder (no arguments).
WORLDS: dict[str, Callable[[], FloorPlan]] = {
    "house": house,
    "corridor-loop": corridor_loop,
    "turtlebot3-world": turtlebot3_world,
}

#: Default spawn pose ``(x_m, y_m, yaw_rad)`` of the robot in each built-in world.
SPAWNS: dict[str, tuple[float, float, float]] = {
    "house": (1.0, 5.0, 0.0),
    "corridor-loop": (2.0, 1.0, 0.0),
    "turtlebot3-world": (-0.55, -1.6, float(np.pi / 2)),
}


#: Patrol routes ``[(x_m, y_m), ...]`` (the ``patrol`` task of :mod:`sim2d.runner`): the
#: corridor loop's corners, counter-clockwise from the spawn.
ROUTES: dict[str, list[tuple[float, float]]] = {
    "corridor-loop": [(18.9, 1.0), (18.9, 11.0), (1.1, 11.0), (1.1, 1.0)],
}


def world(name_or_path: str) -> FloorPlan:
    """A built-in world by name (:data:`WORLDS`) or a floor plan JSON file by path.

    Raises
    ------
    WorkbenchError
        If the name is neither a built-in world nor a readable plan file.
    """
    if name_or_path in WORLDS:
        return WORLDS[name_or_path]()
    if name_or_path.endswith(".json"):
        return FloorPlan.load(name_or_path)
    import difflib

    close = difflib.get_close_matches(name_or_path, list(WORLDS), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise WorkbenchError(f"unknown world {name_or_path!r}: expected one of {sorted(WORLDS)} "
                         f"or a floor plan .json file{hint}")
