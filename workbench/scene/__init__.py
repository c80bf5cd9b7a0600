"""Indoor world model and renderer.

The floor plan (:mod:`workbench.scene.plan`), the pinhole camera
(:mod:`workbench.scene.camera`) and the renderer with exact ground truth
(:mod:`workbench.scene.render`: ``from workbench.scene.render import render``; the
package exports :class:`Renderer` and friends lazily, because the renderer's numba
kernels are compiled on first import, and cannot export the function ``render``
under the name of its own submodule).
"""

from workbench.scene.camera import Camera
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

_LAZY = {"Renderer", "Rendering", "RenderOptions", "REALISM"}

__all__ = [
    "DOOR_STATES",
    "MATERIALS",
    "SIGN_KINDS",
    "Camera",
    "Clutter",
    "Door",
    "FloorPlan",
    "Opening",
    "REALISM",
    "RenderOptions",
    "Renderer",
    "Rendering",
    "Room",
    "Sign",
    "TextPlate",
    "Wall",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module("workbench.scene.render"), name)
    raise AttributeError(f"module 'workbench.scene' has no attribute {name!r}")
