"""A pinhole camera in the world of a floor plan: intrinsics, pose, projection.

Frames and conventions
----------------------
World: metres, ``x`` east, ``y`` north, ``z`` up (see :mod:`workbench.scene.plan`).
Camera: ``x`` right, ``y`` down, ``z`` forward (the OpenCV / Hartley-Zisserman
convention), so ``p_cam = R (p_world - C)`` with ``R`` the world->camera rotation
and ``C`` the camera centre. Pixels are continuous ``(x, y)`` coordinates with the
origin at the top-left corner of the image: pixel ``(col, row)`` covers
``[col, col + 1) x [row, row + 1)`` and its centre is ``(col + 0.5, row + 0.5)``;
a point on the optical axis projects to ``(cx, cy)``.

Pose angles (radians): ``yaw`` about world ``z`` measured from ``+x`` towards ``+y``
(the heading of the optical axis), ``pitch`` positive when looking up, ``roll``
about the optical axis, positive turning the image clockwise (the camera's ``x``
axis towards its ``y`` axis).

References
----------
.. [1] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision",
   2nd ed., Cambridge University Press, 2004, ch. 6 (the pinhole camera) and 8.6
   (vanishing points).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from workbench.errors import WorkbenchError

__all__ = ["Camera", "MICHIGAN_HEIGHT_M", "TURTLEBOT3_CAMERA_HEIGHT_M", "TURTLEBOT3_HFOV_DEG"]

#: Camera height of the Michigan Indoor Corridor data set, metres (zero tilt and roll).
MICHIGAN_HEIGHT_M = 0.47
#: Height of the Raspberry Pi camera on a TurtleBot3 Burger, metres (approximate).
TURTLEBOT3_CAMERA_HEIGHT_M = 0.18
#: Horizontal field of view of the Raspberry Pi camera v2, degrees.
TURTLEBOT3_HFOV_DEG = 62.2


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise WorkbenchError(f"camera `{name}` must be a number, got {value!r}") from e
    if not math.isfinite(v):
        raise WorkbenchError(f"camera `{name}` must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Camera:
    """A pinhole camera with pose in the plan's world frame.

    Attributes
    ----------
    width, height : int
        Image size, pixels (> 0).
    fx, fy : float
        Focal lengths, pixels (> 0).
    cx, cy : float
        Principal point, pixels (continuous coordinates, see the module notes).
    position : (float, float, float)
        Camera centre ``(x, y, z)`` in world metres.
    yaw, pitch, roll : float
        Orientation, radians (module notes).

    Examples
    --------
    >>> cam = Camera.from_fov(640, 480, 90.0, position=(0.0, 0.0, 1.0))
    >>> round(cam.fx, 6), cam.cx, cam.cy
    (320.0, 320.0, 240.0)
    >>> uv, depth = cam.project([[2.0, 0.0, 1.0]])   # on the optical axis
    >>> uv.round(6).tolist(), depth.tolist()
    ([[320.0, 240.0]], [2.0])
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    position: tuple[float, float, float] = (0.0, 0.0, 1.5)
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise WorkbenchError(f"camera `{name}` must be a positive integer number of "
                                     f"pixels, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("fx", "fy"):
            v = _finite(name, getattr(self, name))
            if v <= 0:
                raise WorkbenchError(f"camera `{name}` must be > 0 pixels, got {v}")
            object.__setattr__(self, name, v)
        for name in ("cx", "cy", "yaw", "pitch", "roll"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        pos = tuple(self.position) if np.ndim(self.position) == 1 else ()
        if len(pos) != 3:
            raise WorkbenchError(f"camera `position` must be (x, y, z) metres, got "
                                 f"{self.position!r}")
        object.__setattr__(self, "position", tuple(_finite("position", p) for p in pos))

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, *,
                 position: tuple[float, float, float] = (0.0, 0.0, 1.5), yaw: float = 0.0,
                 pitch: float = 0.0, roll: float = 0.0) -> Camera:
        """A camera with square pixels and the principal point at the image centre.

        Parameters
        ----------
        width, height : int
            Image size, pixels.
        hfov_deg : float
            Horizontal field of view, degrees, in (0, 180).
        position, yaw, pitch, roll
            Pose (see :class:`Camera`).
        """
        hfov = _finite("hfov_deg", hfov_deg)
        if not 0 < hfov < 180:
            raise WorkbenchError(f"`hfov_deg` must be in (0, 180) degrees, got {hfov}")
        if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or width < 1:
            raise WorkbenchError(f"camera `width` must be a positive integer, got {width!r}")
        f = (width / 2.0) / math.tan(math.radians(hfov) / 2.0)
        return cls(width, height, f, f, width / 2.0, height / 2.0, position=position,
                   yaw=yaw, pitch=pitch, roll=roll)

    @classmethod
    def michigan(cls, x: float = 0.0, y: float = 0.0, yaw: float = 0.0, *,
                 width: int = 640, height: int = 480, hfov_deg: float = 60.0) -> Camera:
        """The Michigan Indoor Corridor camera: 0.47 m above the floor, zero tilt and roll.

        The data set documents the height and the level camera; the field of view
        (60 degrees here) is our assumption.
        """
        return cls.from_fov(width, height, hfov_deg, position=(x, y, MICHIGAN_HEIGHT_M),
                            yaw=yaw)

    @classmethod
    def turtlebot3(cls, x: float = 0.0, y: float = 0.0, yaw: float = 0.0, *,
                   width: int = 640, height: int = 480,
                   height_m: float = TURTLEBOT3_CAMERA_HEIGHT_M) -> Camera:
        """The Raspberry Pi camera (62.2 degrees horizontal FOV) on a TurtleBot3 Burger.

        ``(x, y)`` is the camera position on the floor plan in metres and ``yaw`` the
        robot heading in radians; the camera looks straight ahead, level.
        """
        return cls.from_fov(width, height, TURTLEBOT3_HFOV_DEG, position=(x, y, height_m),
                            yaw=yaw)

    def with_pose(self, *, position: tuple[float, float, float] | None = None,
                  yaw: float | None = None, pitch: float | None = None,
                  roll: float | None = None) -> Camera:
        """The same intrinsics with a new pose (unspecified parts kept)."""
        return replace(self, position=self.position if position is None else tuple(position),
                       yaw=self.yaw if yaw is None else yaw,
                       pitch=self.pitch if pitch is None else pitch,
                       roll=self.roll if roll is None else roll)

    # ------------------------------------------------------------ matrices
    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the field's name
        """(3, 3) intrinsic matrix, pixels."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre ``C`` in world metres."""
        return np.asarray(self.position, dtype=float)

    @property
    def R(self) -> np.ndarray:  # noqa: N802 - the field's name
        """(3, 3) world->camera rotation; its rows are the camera's x (right), y (down)
        and z (forward) axes expressed in world coordinates."""
        cy_, sy_ = math.cos(self.yaw), math.sin(self.yaw)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        forward = np.array([cy_ * cp, sy_ * cp, sp])
        right0 = np.array([sy_, -cy_, 0.0])
        down0 = np.cross(forward, right0)
        cr, sr = math.cos(self.roll), math.sin(self.roll)
        right = cr * right0 + sr * down0
        down = -sr * right0 + cr * down0
        return np.stack([right, down, forward])

    @property
    def t(self) -> np.ndarray:
        """(3,) translation ``-R C`` so that ``p_cam = R p_world + t``."""
        return -self.R @ self.center

    @property
    def P(self) -> np.ndarray:  # noqa: N802 - the field's name
        """(3, 4) projection matrix ``K [R | t]``."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view, degrees."""
        return math.degrees(2 * math.atan2(self.width / 2.0, self.fx))

    # ------------------------------------------------------------ projection
    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """World points ``(N, 3)`` metres -> camera-frame points ``(N, 3)`` metres."""
        p = _points(points_world)
        return (p - self.center) @ self.R.T

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points to pixels.

        Parameters
        ----------
        points_world : (N, 3) array_like
            World points, metres.

        Returns
        -------
        pixels : (N, 2) ndarray
            ``(x, y)`` pixel coordinates; ``nan`` for points with depth <= 0.
        depth : (N,) ndarray
            ``z`` in the camera frame, metres (negative: behind the camera).
        """
        pc = self.to_camera(points_world)
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * pc[:, 0] / z + self.cx
            v = self.fy * pc[:, 1] / z + self.cy
        uv = np.stack([u, v], axis=1)
        uv[z <= 0] = np.nan
        return uv, z

    def unproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels ``(N, 2)`` with camera-frame depths ``(N,)`` metres -> world ``(N, 3)``."""
        uv = np.asarray(pixels, dtype=float).reshape(-1, 2)
        z = np.asarray(depth, dtype=float).reshape(-1)
        if len(z) != len(uv):
            raise WorkbenchError(f"`depth` must have one value per pixel: {len(uv)} pixels, "
                                 f"{len(z)} depths")
        pc = np.stack([(uv[:, 0] - self.cx) / self.fx * z, (uv[:, 1] - self.cy) / self.fy * z,
                       z], axis=1)
        return pc @ self.R + self.center

    def ray_directions(self, pixels: np.ndarray) -> np.ndarray:
        """World directions ``(N, 3)`` of the rays through ``(N, 2)`` pixels, scaled so
        that their camera-frame ``z`` is 1 (a ray parameter equals the depth)."""
        uv = np.asarray(pixels, dtype=float).reshape(-1, 2)
        pc = np.stack([(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy,
                       np.ones(len(uv))], axis=1)
        return pc @ self.R

    # ------------------------------------------------------------ vanishing points
    def vanishing_points(self, directions: np.ndarray | None = None) -> np.ndarray:
        """Vanishing directions of world directions, in the camera frame.

        Parameters
        ----------
        directions : (M, 3) array_like, optional
            World directions; default the world axes ordered ``z, x, y`` (vertical
            first, the convention of :class:`~workbench.annotation.LayoutAnnotation`).

        Returns
        -------
        vp : (M, 3) ndarray
            Rows are unit directions in the camera frame (x right, y down, z forward).
            A vanishing direction is defined up to sign; the sign returned is the
            world direction's.

        Examples
        --------
        >>> cam = Camera.from_fov(640, 480, 90.0)           # level, looking along +x
        >>> cam.vanishing_points().round(6).tolist()
        [[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]
        """
        d = (np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
             if directions is None else np.asarray(directions, dtype=float).reshape(-1, 3))
        norms = np.linalg.norm(d, axis=1, keepdims=True)
        if np.any(norms < 1e-12):
            raise WorkbenchError("vanishing directions must be non-zero vectors")
        v = (d / norms) @ self.R.T
        return v + 0.0  # no negative zeros

    def vanishing_pixels(self, directions: np.ndarray | None = None) -> np.ndarray:
        """Image points ``(M, 2)`` of the vanishing points (``inf`` when a direction is
        parallel to the image plane); see :meth:`vanishing_points`."""
        v = self.vanishing_points(directions) @ self.K.T
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = v[:, :2] / v[:, 2:3]
        uv[np.abs(v[:, 2]) < 1e-12] = np.inf
        return uv


def _points(points_world: np.ndarray) -> np.ndarray:
    p = np.asarray(points_world, dtype=float)
    if p.ndim == 1 and p.shape[0] == 3:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 3:
        raise WorkbenchError(f"`points_world` must be (N, 3) metres, got shape {p.shape}")
    return p
