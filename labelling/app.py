"""The ``Labeler`` app: composed ipywidgets around the labelling canvas.

It replaces MATLAB's Ground Truth Labeler for the thesis's data: rectangles
(door, text, sign and user classes), room surfaces (polygons or a draggable box
layout), scene labels, the Point Tracker automation, and export of training
data. Every edit goes through a :class:`~labelling.session.LabelSession`, so it
is autosaved at once, can be undone, and survives a killed kernel.

Examples
--------
In a notebook::

    from labelling import Labeler
    app = Labeler("frames/", "frames/labels.json")
    app          # shows the app; draw boxes with the mouse, keys under the canvas
"""

from __future__ import annotations

import html
import time
import weakref
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import ipywidgets as W
import numpy as np

from labelling.automation import (
    default_box_layout,
    drag_corner,
    prefill_layout,
    propagate,
)
from labelling.session import DEFAULT_CLASSES, DEFAULT_TAGS, LabelSession
from labelling.widget import LabelCanvas
from workbench.annotation import BOX_FACES, FACES, Box
from workbench.errors import WorkbenchError
from workbench.tracking import DETECTOR_NAMES

__all__ = ["Labeler"]

#: Labelers open in this kernel, by session file: re-running a notebook cell
#: replaces the earlier app of the same file instead of failing on its lock.
_OPEN_APPS: weakref.WeakValueDictionary[str, Labeler] = weakref.WeakValueDictionary()


def _box_dict(b: Box) -> dict[str, Any]:
    return {"x": b.x, "y": b.y, "w": b.w, "h": b.h, "label": b.label,
            "partial": bool(b.partial), "propagated": bool(b.extra.get("propagated"))}


class Labeler:
    """Label boxes and room surfaces of image folders, videos or data sets.

    Parameters
    ----------
    source : folder, video, data set spec, Dataset, Source or list of images
        The frames (see :func:`labelling.sources.open_source`).
    session_path : path
        The session's COCO JSON file (created or resumed).
    classes : sequence of str
        Box classes offered (keys 1-9).
    tag_choices : sequence of str
        Scene tags offered.
    force : bool
        Take over a file another session holds. (An earlier ``Labeler`` of the
        same file in this kernel, e.g. from re-running the cell, is closed
        first; any other holder is reported.)
    max_width : int
        Largest canvas width in CSS pixels.
    recover : callable, optional
        Layout recovery ``image -> RoomLayout`` for "Pre-fill layout"
        (default :func:`workbench.layout.recover`).

    Attributes
    ----------
    session : LabelSession
    canvas : LabelCanvas
    widget : ipywidgets.VBox
        The whole app (displayed when the Labeler is the cell's value).
    """

    def __init__(self, source: Any, session_path: str | PathLike[str], *,
                 classes: Sequence[str] = DEFAULT_CLASSES,
                 tag_choices: Sequence[str] = DEFAULT_TAGS, force: bool = False,
                 max_width: int = 960, recover: Any = None) -> None:
        key = str(Path(session_path).absolute())
        earlier = _OPEN_APPS.get(key)
        if earlier is not None and not earlier.session.closed:
            earlier.close()  # the same user re-ran the cell: the old app stops writing
        self.session = LabelSession(session_path, source, classes=classes,
                                    tag_choices=tag_choices, force=force)
        _OPEN_APPS[key] = self
        self._recover = recover
        s = self.session
        self.canvas = LabelCanvas(classes=list(s.classes), current_class=s.classes[0],
                                  faces=list(FACES), max_width=int(max_width))
        self.canvas.on_event(self._on_event)
        n = len(s)
        self.slider = W.IntSlider(value=s.frame, min=0, max=max(n - 1, 0), description="frame",
                                  continuous_update=False, layout=W.Layout(width="420px"))
        self.prev_btn = W.Button(description="◀ previous (p)", layout=W.Layout(width="130px"))
        self.next_btn = W.Button(description="next (n) ▶", layout=W.Layout(width="130px"))
        self.undo_btn = W.Button(description="undo (ctrl+z)", layout=W.Layout(width="120px"))
        self.redo_btn = W.Button(description="redo (ctrl+y)", layout=W.Layout(width="120px"))
        self.name_label = W.HTML()
        self.new_class = W.Text(placeholder="new class", layout=W.Layout(width="140px"))
        self.add_class_btn = W.Button(description="add class", layout=W.Layout(width="90px"))
        self.tags = W.TagsInput(value=[], allowed_tags=list(s.tag_choices),
                                allow_duplicates=False)
        self.new_tag = W.Text(placeholder="new tag", layout=W.Layout(width="120px"))
        self.add_tag_btn = W.Button(description="add tag", layout=W.Layout(width="80px"))
        self.done = W.Checkbox(value=False, description="frame done (reviewed)", indent=False)
        self.prefill_btn = W.Button(description="Pre-fill layout",
                                    tooltip="recover the room layout (Hedau et al. 2009)")
        self.boxlayout_btn = W.Button(description="Default box layout",
                                      tooltip="a box to drag in layout mode (l)")
        self.n_frames = W.BoundedIntText(value=5, min=1, max=10_000, description="N",
                                         layout=W.Layout(width="120px"))
        self.detector = W.Dropdown(options=list(DETECTOR_NAMES.items()), value="mineigen",
                                   description="corners", layout=W.Layout(width="240px"))
        self.propagate_btn = W.Button(description="Propagate N frames",
                                      tooltip="KLT point tracker from this frame's boxes")
        self.accept_btn = W.Button(description="Accept propagated (a)")
        self.export_path = W.Text(value=str(Path(s.path).with_suffix("")) + "_export",
                                  description="export to", layout=W.Layout(width="420px"))
        self.export_btn = W.Button(description="Export training data", button_style="success")
        self.import_spec = W.Text(placeholder="coco:FILE, yolo:DIR or hedau:DIR",
                                  description="import", layout=W.Layout(width="420px"))
        self.import_btn = W.Button(description="Import labels",
                                   tooltip="add the boxes, layouts and tags of other labels")
        self.status = W.HTML()

        self.prev_btn.on_click(lambda _b: self._step(-1))
        self.next_btn.on_click(lambda _b: self._step(+1))
        self.undo_btn.on_click(lambda _b: self._undo_redo(undo=True))
        self.redo_btn.on_click(lambda _b: self._undo_redo(undo=False))
        self.add_class_btn.on_click(lambda _b: self._add_class())
        self.add_tag_btn.on_click(lambda _b: self._add_tag())
        self.prefill_btn.on_click(lambda _b: self._guard(self._prefill))
        self.boxlayout_btn.on_click(lambda _b: self._guard(self._default_layout))
        self.propagate_btn.on_click(lambda _b: self._guard(self._propagate))
        self.accept_btn.on_click(lambda _b: self._guard(self._accept))
        self.export_btn.on_click(lambda _b: self._guard(self._export))
        self.import_btn.on_click(lambda _b: self._guard(self._import))
        self.slider.observe(self._on_slider, names="value")
        self.tags.observe(self._on_tags, names="value")
        self.done.observe(self._on_done, names="value")

        self.widget = W.VBox([
            W.HBox([self.prev_btn, self.slider, self.next_btn, self.name_label]),
            self.canvas,
            W.HBox([self.undo_btn, self.redo_btn, self.new_class, self.add_class_btn,
                    self.done]),
            W.HBox([W.Label("scene tags"), self.tags, self.new_tag, self.add_tag_btn]),
            W.HBox([self.prefill_btn, self.boxlayout_btn, self.n_frames, self.detector,
                    self.propagate_btn, self.accept_btn]),
            W.HBox([self.export_path, self.export_btn]),
            W.HBox([self.import_spec, self.import_btn]),
            self.status,
        ])
        self._updating = False
        self._show_frame(s.frame)
        skipped = s.source.skipped
        if skipped:
            listed = "; ".join(f"{n} ({r})" for n, r in skipped[:10])
            more = f" and {len(skipped) - 10} more" if len(skipped) > 10 else ""
            self._say(f"skipped {len(skipped)} file(s): {listed}{more}", error=True)
        else:
            self._say(f"opened {s.path.name}: {len(s)} frames of {s.source.description}")

    # ------------------------------------------------------------------ display
    def _repr_mimebundle_(self, **kwargs: Any):
        return self.widget._repr_mimebundle_(**kwargs)

    def close(self) -> None:
        """Save, release the session's lock and close the widgets."""
        self.session.close()
        self.widget.close()

    @property
    def frame(self) -> int:
        """The frame shown."""
        return self.session.frame

    def _say(self, text: str, *, error: bool = False) -> None:
        colour = "#b00" if error else "#333"
        self.status.value = f"<span style='color:{colour}'>{html.escape(text)}</span>"
        self.canvas.status = ("error: " if error else "") + text

    def _guard(self, fn, *args: Any) -> Any:
        try:
            return fn(*args)
        except WorkbenchError as e:
            self._say(str(e), error=True)
            return None

    # ------------------------------------------------------------------ frame state → widgets
    def _polygon_list(self, i: int) -> list[tuple[str, int]]:
        a = self.session.annotation(i)
        refs = []
        if a.layout is not None:
            refs += [(f, 0) for f in BOX_FACES if f in a.layout.polygons]
        refs += [("object", k) for k in range(len(a.extra.get("objects") or []))]
        return refs

    def _sync(self) -> None:
        """Send the current frame's boxes, polygons, tags and flags to the widgets."""
        s, i = self.session, self.session.frame
        a = s.annotation(i)
        polys = []
        for face, k in self._polygon_list(i):
            pts = (a.layout.polygons[face] if face != "object"
                   else np.asarray(a.extra["objects"][k], float))
            polys.append({"face": face, "points": np.asarray(pts, float).round(2).tolist()})
        n_prop = sum(1 for b in a.boxes if b.extra.get("propagated"))
        self._updating = True
        try:
            with self.canvas.hold_sync():
                self.canvas.boxes = [_box_dict(b) for b in a.boxes]
                self.canvas.polygons = polys
                if self.canvas.selected >= len(a.boxes):
                    self.canvas.selected = -1
                if self.canvas.selected_polygon >= len(polys):
                    self.canvas.selected_polygon = -1
                self.canvas.classes = list(s.classes)
                self.canvas.frame_label = f"frame {i + 1}/{len(s)} {a.file_name}"
                self.canvas.refreshed()
            self.tags.allowed_tags = list(s.tag_choices)
            self.tags.value = list(a.tags)
            self.done.value = bool(s.flags(i).get("done"))
            self.slider.value = i
        finally:
            self._updating = False
        self.name_label.value = (f"<code>{html.escape(a.file_name)}</code> · {len(a.boxes)} "
                                 f"boxes ({n_prop} propagated)")
        self.undo_btn.disabled = not s.can_undo
        self.redo_btn.disabled = not s.can_redo

    def _show_frame(self, i: int) -> None:
        s = self.session
        i = s.goto(i)
        try:
            self.canvas.set_image(s.image(i))
        except WorkbenchError as e:
            self._say(str(e), error=True)
        self.canvas.selected = -1
        self.canvas.selected_polygon = -1
        self._sync()

    def _saved(self, what: str) -> None:
        self._sync()
        self._say(f"{what} · saved {time.strftime('%H:%M:%S')} to {self.session.path.name}")

    # ------------------------------------------------------------------ widget callbacks
    def _step(self, delta: int) -> None:
        j = min(max(self.session.frame + int(delta), 0), len(self.session) - 1)
        if j != self.session.frame:
            self._show_frame(j)

    def _on_slider(self, change: dict[str, Any]) -> None:
        if not self._updating and change["new"] != self.session.frame:
            self._show_frame(int(change["new"]))

    def _on_tags(self, change: dict[str, Any]) -> None:
        if self._updating:
            return
        self._guard(self.session.set_tags, self.session.frame, list(change["new"]))
        self._saved("scene tags set")

    def _on_done(self, change: dict[str, Any]) -> None:
        if self._updating:
            return
        self._guard(self.session.set_flag, self.session.frame, "done", bool(change["new"]))
        self._saved("frame flag set")

    def _add_class(self) -> None:
        name = self.new_class.value.strip()
        if not name:
            self._say("type a class name first", error=True)
            return
        self._guard(self.session.add_class, name)
        self.new_class.value = ""
        self.canvas.current_class = name
        self._saved(f"class {name!r} added")

    def _add_tag(self) -> None:
        tag = self.new_tag.value.strip()
        if not tag:
            self._say("type a tag first", error=True)
            return
        self._guard(self.session.add_tag_choice, tag)
        self.new_tag.value = ""
        self._sync()
        self._say(f"tag {tag!r} offered")

    def _undo_redo(self, *, undo: bool) -> None:
        s = self.session
        stack = s._undo if undo else s._redo
        if not stack:
            self._say(f"nothing to {'undo' if undo else 'redo'}")
            return
        change = stack[-1]
        self._guard(s.undo if undo else s.redo)
        frames = [f for f, _, _ in change.frames]
        if s.frame not in frames:
            self._show_frame(frames[0])
        self._saved(f"{'undid' if undo else 'redid'} {change.what}")

    def _prefill(self) -> None:
        i = self.session.frame
        self._say("recovering the room layout ...")
        prefill_layout(self.session, i, recover=self._recover)
        self.canvas.mode = "layout"
        self._saved("layout pre-filled (drag corners in layout mode, l)")

    def _default_layout(self) -> None:
        i = self.session.frame
        a = self.session.annotation(i)
        lay, vp = default_box_layout(a.width, a.height)
        self.session.set_layout(i, lay, what="default box layout", vp_image=vp,
                                box_corners=lay.corners)
        self.canvas.mode = "layout"
        self._saved("default box layout (drag its corners in layout mode, l)")

    def _propagate(self) -> None:
        i = self.session.frame
        self._say(f"propagating with {self.detector.label} ...")
        r = propagate(self.session, i, int(self.n_frames.value), detector=self.detector.value)
        self._saved(f"propagated to {len(r.frames)} frames: {r.n_boxes} boxes, {r.n_lost} lost "
                    "(dashed until accepted)")

    def _accept(self) -> None:
        n = self.session.accept_propagated(self.session.frame)
        self._saved(f"accepted {n} propagated boxes")

    def _export(self) -> None:
        p = self.session.export(self.export_path.value)
        self._say(f"exported to {p}: train with `workbench train-detector --data coco:{p}`")

    def _import(self) -> None:
        spec = self.import_spec.value.strip()
        if not spec:
            self._say("type a label file or data set spec to import first", error=True)
            return
        n = self.session.import_labels(spec)
        self._saved(f"imported labels into {n} frames (one undo step)")

    # ------------------------------------------------------------------ canvas events
    def _on_event(self, msg: dict[str, Any]) -> None:
        try:
            self._handle(msg)
        except WorkbenchError as e:
            self._sync()
            self._say(str(e), error=True)
        except (KeyError, TypeError, ValueError) as e:
            self._sync()
            self._say(f"ignored a malformed event {msg.get('event')!r}: {e}", error=True)

    def _handle(self, msg: dict[str, Any]) -> None:
        s, i = self.session, self.session.frame
        ev = msg["event"]
        if ev == "nav":
            self._step(int(msg.get("delta", 1)))
            return
        if ev in ("undo", "redo"):
            self._undo_redo(undo=ev == "undo")
            return
        if ev == "accept":
            self._accept()
            return
        if ev == "box_add":
            b = msg["box"]
            k = s.add_box(i, float(b["x"]), float(b["y"]), float(b["w"]), float(b["h"]),
                          str(b.get("label") or self.canvas.current_class),
                          partial=bool(b.get("partial", False)))
            self.canvas.selected = k
            self._saved(f"added {s.boxes(i)[k].label} box")
        elif ev in ("box_move", "box_resize"):
            b = msg["box"]
            s.update_box(i, int(msg["index"]), x=float(b["x"]), y=float(b["y"]),
                         w=float(b["w"]), h=float(b["h"]),
                         what="move box" if ev == "box_move" else "resize box")
            self._saved(ev.replace("box_", "") + "d box")
        elif ev == "box_relabel":
            s.relabel_box(i, int(msg["index"]), str(msg["label"]))
            self._saved(f"relabelled box as {msg['label']}")
        elif ev == "box_partial":
            k = int(msg["index"])
            s.update_box(i, k, partial=not s.boxes(i)[k].partial, what="toggle partial")
            self._saved("toggled partial visibility")
        elif ev == "box_delete":
            s.delete_box(i, int(msg["index"]))
            self.canvas.selected = -1
            self._saved("deleted box")
        elif ev == "polygon_add":
            face = str(msg["face"])
            s.set_polygon(i, face, np.asarray(msg["points"], float))
            self._saved(f"set {face} polygon")
        elif ev == "polygon_delete":
            refs = self._polygon_list(i)
            face, k = refs[int(msg["index"])]
            s.delete_polygon(i, face, k)
            self.canvas.selected_polygon = -1
            self._saved(f"deleted {face} polygon")
        elif ev == "vertex_move":
            moved = drag_corner(s, i, tuple(msg["from"]), tuple(msg["to"]))
            self._sync()
            if moved:
                self._saved("moved layout corner")
        else:
            raise KeyError(f"unknown event {ev!r}")
