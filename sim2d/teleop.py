"""Keyboard teleoperation of a :class:`~sim2d.base.Base` from a notebook.

The key map is the one of ROBOTIS' ``turtlebot3_teleop_key``::

    w / x : linear velocity  +/- 0.01 m/s     (up / down arrows too)
    a / d : angular velocity +/- 0.1 rad/s    (left / right arrows too)
    s / space : stop

Buttons do the same for mouse users. The widget is an ``anywidget`` whose small
ES module (inline below, no CDN) listens for keys while the widget has focus and
sends them to Python as custom messages; Python keeps the command, clamps it to
the Burger's limits, and calls ``base.drive(v, w)``.
"""

from __future__ import annotations

from collections.abc import Callable

import anywidget
import traitlets

from sim2d.base import BURGER, Base
from workbench.errors import WorkbenchError

__all__ = ["TeleopWidget", "KEYMAP"]

LIN_STEP_MPS = 0.01
ANG_STEP_RADPS = 0.1

#: Key -> (linear step, angular step) or "stop".
KEYMAP: dict[str, tuple[float, float] | str] = {
    "w": (LIN_STEP_MPS, 0.0), "ArrowUp": (LIN_STEP_MPS, 0.0),
    "x": (-LIN_STEP_MPS, 0.0), "ArrowDown": (-LIN_STEP_MPS, 0.0),
    "a": (0.0, ANG_STEP_RADPS), "ArrowLeft": (0.0, ANG_STEP_RADPS),
    "d": (0.0, -ANG_STEP_RADPS), "ArrowRight": (0.0, -ANG_STEP_RADPS),
    "s": "stop", " ": "stop",
}

_ESM = r"""
function render({ model, el }) {
  const box = document.createElement("div");
  box.tabIndex = 0;
  box.style.cssText = "display:inline-block;padding:8px;border:1px solid #888;" +
                      "border-radius:6px;outline:none;font-family:sans-serif";
  const label = document.createElement("div");
  const grid = document.createElement("div");
  grid.style.cssText = "display:grid;grid-template-columns:repeat(3,48px);gap:4px;margin:6px 0";
  const keys = [["", ""], ["w", "\u2191"], ["", ""], ["a", "\u2190"], ["s", "\u25a0"],
                ["d", "\u2192"], ["", ""], ["x", "\u2193"], ["", ""]];
  for (const [k, t] of keys) {
    const b = document.createElement("button");
    b.textContent = t;
    b.style.height = "36px";
    if (k) { b.onclick = () => { model.send({ type: "key", key: k }); box.focus(); }; }
    else { b.style.visibility = "hidden"; }
    grid.appendChild(b);
  }
  const help = document.createElement("div");
  help.style.cssText = "font-size:11px;color:#666";
  help.textContent = "click here, then w/x: faster/slower, a/d: turn, s or space: stop";
  const show = () => {
    label.textContent = `v = ${model.get("v").toFixed(2)} m/s, ` +
                        `w = ${model.get("w").toFixed(2)} rad/s`;
  };
  box.addEventListener("keydown", (e) => {
    const k = e.key.length === 1 ? e.key.toLowerCase() : e.key;
    if (["w", "a", "s", "d", "x", " ", "ArrowUp", "ArrowDown", "ArrowLeft",
         "ArrowRight"].includes(k)) {
      e.preventDefault();
      model.send({ type: "key", key: k });
    }
  });
  model.on("change:v", show);
  model.on("change:w", show);
  show();
  box.append(label, grid, help);
  el.appendChild(box);
}
export default { render };
"""


class TeleopWidget(anywidget.AnyWidget):
    """Buttons and key bindings that drive a base.

    Parameters
    ----------
    base : Base
        The robot (simulated or real).
    on_command : callable, optional
        Called as ``on_command(v, w)`` after each change (e.g. to step a simulation
        or refresh a 3D view).

    Attributes
    ----------
    v, w : float
        The current command, m/s and rad/s (synced to the view).

    Examples
    --------
    >>> from sim2d.robot import SimBase
    >>> from sim2d.world import World
    >>> from workbench.scene.plan import FloorPlan
    >>> base = SimBase(World(FloorPlan.box_room(4.0, 3.0)), (2.0, 1.5, 0.0))
    >>> tw = TeleopWidget(base)
    >>> for k in "www":
    ...     tw.press(k)
    >>> round(tw.v, 2), tw.w
    (0.03, 0.0)
    >>> tw.press("s"); tw.v
    0.0
    """

    _esm = _ESM
    v = traitlets.Float(0.0).tag(sync=True)
    w = traitlets.Float(0.0).tag(sync=True)

    def __init__(self, base: Base, *, on_command: Callable[[float, float], None] | None = None,
                 **kwargs: object) -> None:
        if not isinstance(base, Base):
            raise WorkbenchError(f"TeleopWidget: base must be a sim2d.base.Base, got "
                                 f"{type(base).__name__}")
        super().__init__(**kwargs)
        self.base = base
        self.on_command = on_command
        self.on_msg(self._on_msg)

    def _on_msg(self, widget: object, content: dict, buffers: list) -> None:
        if isinstance(content, dict) and content.get("type") == "key":
            self.press(str(content.get("key", "")))

    def press(self, key: str) -> None:
        """Apply one key of :data:`KEYMAP` (unknown keys are ignored)."""
        action = KEYMAP.get(key if len(key) != 1 else key.lower())
        if action is None:
            return
        if action == "stop":
            v, w = 0.0, 0.0
        else:
            dv, dw = action
            v = min(max(self.v + dv, -BURGER.max_linear_mps), BURGER.max_linear_mps)
            w = min(max(self.w + dw, -BURGER.max_angular_radps), BURGER.max_angular_radps)
        self.v, self.w = round(v, 4), round(w, 4)
        self.base.drive(self.v, self.w)
        if self.on_command is not None:
            self.on_command(self.v, self.w)
