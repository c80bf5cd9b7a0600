"""Jupyter controls for a physical base: an emergency-stop button and a status display.

:class:`EStopPanel` shows a large red STOP button (engages
:meth:`~sim2d.hardware.driver.DynamixelBase.emergency_stop`: wheels stopped, torque off,
commands refused), a Release button, and a status line (port, backend, emulated or real,
connection, pose, wheel command, watchdog trips). Call :meth:`EStopPanel.refresh` to update
the status line.

Jupyter delivers a click only when no cell is running. Run long drives with
:func:`sim2d.hardware.drills.in_background` so the button acts at once (the stopped base makes
the drill's next ``drive()`` raise); while a blocking cell runs, the kernel's interrupt button
is the stop: the cell raises ``KeyboardInterrupt`` and the post-cell hook of
:mod:`sim2d.hardware.safety` stops every open base (and the 0.5 s watchdog would anyway).
"""

from __future__ import annotations

import html

import ipywidgets as widgets

__all__ = ["EStopPanel", "status_html"]


def status_html(status: dict[str, object]) -> str:
    """HTML of a :meth:`DynamixelBase.status` snapshot.

    Examples
    --------
    >>> from sim2d.base import Odometry
    >>> s = {"port": "/dev/pts/3", "backend": "opencr", "emulated": True, "connected": True,
    ...      "estop": False, "lost": None, "odometry": Odometry(1.0, 2.0, 0.5),
    ...      "command": (0.1, 0.0), "watchdog_trips": 0}
    >>> "EMULATOR" in status_html(s) and "x 1.000 m" in status_html(s)
    True
    """
    odo = status["odometry"]
    v, w = status["command"]
    if status.get("estop"):
        state, colour = "EMERGENCY STOP engaged", "#b00020"
    elif status.get("lost"):
        state, colour = f"LOST: {status['lost']}", "#b00020"
    elif status.get("connected"):
        state, colour = "connected", "#1b5e20"
    else:
        state, colour = "closed", "#555555"
    where = "EMULATOR" if status.get("emulated") else "ROBOT"
    return (
        f"<div style='font-family:monospace'>"
        f"<b>{where}</b> {html.escape(str(status['backend']))} on "
        f"{html.escape(str(status['port']))} &mdash; "
        f"<span style='color:{colour}'>{html.escape(state)}</span><br>"
        f"pose x {odo.x_m:.3f} m, y {odo.y_m:.3f} m, theta {odo.theta_rad:.3f} rad; "
        f"command v {v:.3f} m/s, w {w:.3f} rad/s; "
        f"watchdog trips {status.get('watchdog_trips', 0)}</div>"
    )


class EStopPanel(widgets.VBox):
    """Emergency stop, release and status for one base.

    Parameters
    ----------
    base : DynamixelBase
        Anything with ``emergency_stop()``, ``release()`` and ``status()``.
    """

    def __init__(self, base) -> None:
        self.base = base
        self.stop_button = widgets.Button(
            description="EMERGENCY STOP", button_style="danger", icon="stop",
            layout=widgets.Layout(width="260px", height="64px"),
            tooltip="Stop the wheels and turn the torque off",
        )
        self.release_button = widgets.Button(
            description="Release", button_style="", icon="play",
            tooltip="Torque on again; commands accepted",
        )
        self.status = widgets.HTML()
        self.message = widgets.HTML()
        self.stop_button.on_click(self._on_stop)
        self.release_button.on_click(self._on_release)
        super().__init__([widgets.HBox([self.stop_button, self.release_button]),
                          self.status, self.message])
        self.refresh()

    def _on_stop(self, _button=None) -> None:
        self.base.emergency_stop()
        self.message.value = "<b style='color:#b00020'>Stopped: torque off.</b>"
        self.refresh()

    def _on_release(self, _button=None) -> None:
        try:
            self.base.release()
            self.message.value = "Released: torque on, wheels stopped."
        except Exception as e:  # noqa: BLE001 - shown to the user
            self.message.value = f"<span style='color:#b00020'>{html.escape(str(e))}</span>"
        self.refresh()

    def refresh(self) -> None:
        """Update the status line from the base."""
        self.status.value = status_html(self.base.status())
