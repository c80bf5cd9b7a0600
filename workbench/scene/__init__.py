"""Indoor world model and renderer."""

from workbench.scene.plan import (
    DOOR_STATES,
    MATERIALS,
    SIGN_KINDS,
    Clutter,
    Door,
    FloorPlan,
    Opening,
    Room,
    Sign,
    TextPlate,
    Wall,
)

__all__ = [
    "DOOR_STATES",
    "MATERIALS",
    "SIGN_KINDS",
    "Clutter",
    "Door",
    "FloorPlan",
    "Opening",
    "Room",
    "Sign",
    "TextPlate",
    "Wall",
]
