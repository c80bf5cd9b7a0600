"""The labelling canvas: an anywidget view of one frame's boxes and surfaces.

The ES module and CSS sit in ``static/`` beside this file and are shipped in the
package (no CDN, no JupyterLab extension build): the widget works offline in
JupyterLab 4 and Voila. State is synced through traitlets; edits made with the
mouse and keyboard arrive as custom messages ``{"event": ...}`` that the
:class:`~labelling.app.Labeler` applies to its
:class:`~labelling.session.LabelSession`, then sends the result back.

Events sent by the view
-----------------------
``box_add {box}``, ``box_move {index, box}``, ``box_resize {index, box}``,
``box_relabel {index, label}``, ``box_partial {index}``, ``box_delete {index}``,
``polygon_add {face, points}``, ``polygon_delete {index}``,
``vertex_move {from, to}``, ``nav {delta}``, ``undo``, ``redo``, ``accept``.
Boxes are ``{x, y, w, h, label, partial, propagated}`` in image pixels; points
``[x, y]`` in image pixels.
"""

from __future__ import annotations

import base64
from collections.abc import Callable
from pathlib import Path
from typing import Any

import anywidget
import cv2
import numpy as np
import traitlets as t

from workbench.annotation import FACES
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8

__all__ = ["LabelCanvas", "encode_image", "KEYS"]

_STATIC = Path(__file__).parent / "static"

#: Keyboard shortcuts of the canvas (also shown under it).
KEYS: dict[str, str] = {
    "n / p": "next / previous frame",
    "b / g / l": "box / polygon / layout mode",
    "1-9": "class (box mode; relabels the selected box) or face (polygon mode)",
    "Delete": "delete the selected box or polygon (last vertex while drawing)",
    "f": "toggle partial visibility of the selected box",
    "a": "accept the frame's propagated boxes",
    "ctrl+z / ctrl+y": "undo / redo",
    "+ / - / 0": "zoom in / out / fit",
    "space + drag": "pan",
    "Enter / Esc": "close / cancel the polygon being drawn",
}


def encode_image(image: np.ndarray, *, fmt: str = "jpeg", quality: int = 90) -> str:
    """An RGB image as a ``data:`` URL (base64 JPEG or PNG).

    Examples
    --------
    >>> encode_image(np.zeros((2, 2, 3), np.uint8), fmt="png")[:22]
    'data:image/png;base64,'
    """
    rgb = as_rgb_uint8(image)
    fmt = fmt.lower()
    if fmt not in ("jpeg", "png"):
        raise WorkbenchError(f"fmt must be 'jpeg' or 'png', got {fmt!r}")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == "jpeg" else []
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", rgb[:, :, ::-1], params)
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 RGB
        raise WorkbenchError("could not encode the image")
    return f"data:image/{fmt};base64," + base64.b64encode(buf.tobytes()).decode("ascii")


class LabelCanvas(anywidget.AnyWidget):
    """Canvas for drawing boxes and polygons on one image.

    Attributes
    ----------
    image_src : str
        The frame as a ``data:`` URL (see :meth:`set_image`).
    image_width, image_height : int
        Frame size in pixels.
    boxes : list of dict
        ``{x, y, w, h, label, partial, propagated}`` in pixels.
    polygons : list of dict
        ``{face, points}``; ``face`` one of ``floor, left, middle, right,
        ceiling, object``; ``points`` ``[[x, y], ...]`` pixels.
    classes : list of str
        Box classes (keys 1-9 select them).
    current_class : str
    faces : list of str
        Faces offered in polygon mode.
    current_face : str
    mode : {'box', 'polygon', 'layout'}
    selected, selected_polygon : int
        Selected box / polygon index, -1 for none.
    status, frame_label : str
        Shown under the canvas.
    max_width : int
        Largest canvas width, CSS pixels.
    revision : int
        Bumped by :meth:`refreshed` after every answer to an edit, so the view
        drops its optimistic copy even when the edit was refused.
    """

    _esm = _STATIC / "widget.js"
    _css = _STATIC / "widget.css"

    image_src = t.Unicode("").tag(sync=True)
    image_width = t.Int(1).tag(sync=True)
    image_height = t.Int(1).tag(sync=True)
    boxes = t.List(t.Dict()).tag(sync=True)
    polygons = t.List(t.Dict()).tag(sync=True)
    classes = t.List(t.Unicode(), default_value=["door", "text", "sign"]).tag(sync=True)
    current_class = t.Unicode("door").tag(sync=True)
    faces = t.List(t.Unicode(), default_value=list(FACES)).tag(sync=True)
    current_face = t.Unicode("floor").tag(sync=True)
    mode = t.Enum(["box", "polygon", "layout"], default_value="box").tag(sync=True)
    selected = t.Int(-1).tag(sync=True)
    selected_polygon = t.Int(-1).tag(sync=True)
    status = t.Unicode("").tag(sync=True)
    frame_label = t.Unicode("").tag(sync=True)
    max_width = t.Int(960).tag(sync=True)
    revision = t.Int(0).tag(sync=True)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._handlers: list[Callable[[dict[str, Any]], None]] = []
        self.on_msg(self._on_msg)

    def set_image(self, image: np.ndarray, *, fmt: str = "jpeg", quality: int = 90,
                  max_side_px: int = 2048) -> None:
        """Show an ``(H, W, 3)`` uint8 RGB frame.

        Frames larger than ``max_side_px`` are sent downscaled (the view draws
        them at full size, so every coordinate stays in the frame's pixels).
        """
        rgb = as_rgb_uint8(image)
        h, w = rgb.shape[:2]
        shown = rgb
        if max(h, w) > max_side_px:
            k = max_side_px / float(max(h, w))
            shown = cv2.resize(rgb, (max(1, round(w * k)), max(1, round(h * k))),
                               interpolation=cv2.INTER_AREA)
        with self.hold_sync():
            self.image_width, self.image_height = int(w), int(h)
            self.image_src = encode_image(shown, fmt=fmt, quality=quality)

    def refreshed(self) -> None:
        """Tell the view that boxes/polygons are authoritative now (see ``revision``)."""
        self.revision += 1

    def on_event(self, handler: Callable[[dict[str, Any]], None]) -> None:
        """Call ``handler(message)`` for every edit/navigation event of the view."""
        self._handlers.append(handler)

    def _on_msg(self, _widget: Any, content: Any, _buffers: Any) -> None:
        if isinstance(content, dict) and "event" in content:
            self.dispatch(content)

    def dispatch(self, message: dict[str, Any]) -> None:
        """Handle an event as if the view had sent it (tests and scripting)."""
        for h in list(self._handlers):
            h(message)
