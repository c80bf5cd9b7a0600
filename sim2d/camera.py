"""The TurtleBot3's forward camera: the Raspberry Pi camera (62.2 degrees HFOV, 640 x 480).

Frames are rendered from the same floor plan as the physics by
:func:`workbench.scene.render` with :meth:`workbench.scene.camera.Camera.turtlebot3`
at the robot's *true* pose, so what the detector was trained on (rendered
corridors) is what the robot sees (thesis 6.4.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan

__all__ = ["CameraOptions", "SimCamera", "bearing_of_column"]


@dataclass(frozen=True)
class CameraOptions:
    """Camera options.

    Attributes
    ----------
    width, height : int
        Image size, pixels (640 x 480).
    rate_hz : float
        Frames per second rendered by the run loop (0 turns the camera off).
    mount_x_m : float
        Camera position ahead of the base centre, metres.
    """

    width: int = 640
    height: int = 480
    rate_hz: float = 5.0
    mount_x_m: float = 0.03

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise WorkbenchError(f"CameraOptions: image must be at least 16 x 16 pixels, got "
                                 f"{self.width} x {self.height}")
        if self.rate_hz < 0:
            raise WorkbenchError(f"CameraOptions: rate_hz must be >= 0, got {self.rate_hz}")


def bearing_of_column(u: float | np.ndarray, cx: float, fx: float) -> float | np.ndarray:
    """Bearing (radians, counter-clockwise, 0 = optical axis) of image column ``u`` (pixels).

    Examples
    --------
    >>> round(float(bearing_of_column(0.0, 320.0, 320.0)), 6)  # left edge of a 90 deg camera
    0.785398
    """
    return np.arctan2(cx - np.asarray(u, dtype=float), fx)


class SimCamera:
    """Renders the robot's camera view of a plan.

    Parameters
    ----------
    plan : FloorPlan
    options : CameraOptions, optional
    rng : int or numpy.random.Generator or None
        Seeds the textures (once) and the per-frame camera effects.
    realism : {"fast", "full"}
        ``fast`` (default) skips exposure, blur, noise and JPEG effects.

    Attributes
    ----------
    last : workbench.scene.render.Rendering or None
        The latest frame with its exact ground truth (boxes of doors, plates, signs).

    Raises
    ------
    WorkbenchError
        If the renderer (:mod:`workbench.scene.render`) is not available.
    """

    def __init__(self, plan: FloorPlan, *, options: CameraOptions | None = None,
                 rng: int | np.random.Generator | None = 0, realism: str = "fast") -> None:
        self.plan = plan
        self.options = options or CameraOptions()
        try:
            from workbench.scene.camera import Camera
            from workbench.scene.render import Renderer
        except ImportError as e:  # pragma: no cover - depends on the renderer's presence
            raise WorkbenchError(f"the scene renderer is not available ({e}); the camera "
                                 "needs workbench.scene.render") from e
        self.rng = np.random.default_rng(rng)
        self._camera_cls = Camera
        self.renderer = Renderer(plan, rng=int(self.rng.integers(2**63)), realism=realism)
        self.camera = self.camera_at((0.0, 0.0, 0.0))
        self.last = None

    def camera_at(self, pose: tuple[float, float, float]) -> object:
        """The :class:`~workbench.scene.camera.Camera` at base pose ``(x, y, yaw)``."""
        x, y, th = (float(v) for v in pose)
        m = self.options.mount_x_m
        return self._camera_cls.turtlebot3(x + m * np.cos(th), y + m * np.sin(th), th,
                                           width=self.options.width,
                                           height=self.options.height)

    def capture(self, pose: tuple[float, float, float]) -> np.ndarray:
        """The ``(H, W, 3)`` uint8 RGB image seen from base pose ``(x, y, yaw)``."""
        cam = self.camera_at(pose)
        self.camera = cam
        self.last = self.renderer.render(cam, rng=int(self.rng.integers(2**63)), layout=False)
        return self.last.image
