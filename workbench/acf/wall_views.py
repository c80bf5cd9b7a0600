"""Wall views: the image as a virtual camera facing each wall would see it.

A door on a side wall is seen obliquely: a trapezoid, narrower than it is, its
top and bottom sloping toward a vanishing point. The detector's windows are
trained mostly on doors seen from the front. The room layout says which walls
the image shows, and the vanishing points with the focal length give each wall's
orientation in the camera frame (Hedau et al. 2009). So the image can be
re-projected for a camera at the same centre, turned to face one wall: a pure
rotation, the homography ``H = K_v R K^-1``. In that view the wall is
fronto-parallel, its doors are rectangles again, and the detector is run on it
as on any image; its boxes are mapped back by ``H^-1``
(``AcfOptions.wall_views``, :meth:`workbench.acf.Detector.detect`).

The rotation ``R`` has the rows ``x' = y' x z'``, ``y'`` the vertical vanishing
direction (pointing down) and ``z'`` the wall's normal turned toward the wall:
the lateral direction for the left and right walls, the depth direction for the
middle wall. ``K_v`` has a focal chosen so that the view has about
``area_factor`` times the pixels of the wall it shows, and a principal point that
puts the wall's part of the view at the origin. Rays more than ``max_angle_deg``
from the new optical axis are left out: there the wall is seen so obliquely that a
view would stretch a few pixels over hundreds.

The views are built from the surface-label confidences (which walls, and where)
and the vanishing points of the line channels (:func:`workbench.acf.prior.recover_vanishing`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["WallView", "wall_views", "warp_view", "boxes_to_image", "map_points",
           "map_segments", "WALL_FACES"]

#: The walls a view can face: name -> index in :data:`workbench.annotation.FACES`.
WALL_FACES: dict[str, int] = {"left": 1, "middle": 2, "right": 3}


@dataclass(frozen=True)
class WallView:
    """One wall seen by a virtual camera facing it.

    Attributes
    ----------
    face : str
        ``left``, ``middle`` or ``right`` (:data:`WALL_FACES`).
    H : (3, 3) float64 ndarray
        Homography from image pixels to view pixels.
    size : (int, int)
        ``(width, height)`` of the view in pixels.
    turn_deg : float
        Angle between the image's optical axis and the view's.
    """

    face: str
    H: np.ndarray
    size: tuple[int, int]
    turn_deg: float


def _facing_rotation(vertical: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """Rotation whose rows are the view's axes: x' = y' x z', y' down, z' along ``facing``."""
    y = vertical / np.linalg.norm(vertical)
    if y[1] < 0:
        y = -y
    z = facing - (facing @ y) * y
    z = z / np.linalg.norm(z)
    return np.stack([np.cross(y, z), y, z])


def wall_views(directions: np.ndarray, focal: float, principal_point: np.ndarray,
               conf: np.ndarray, *, max_angle_deg: float = 72.0, min_turn_deg: float = 20.0,
               min_fraction: float = 0.05, margin: float = 0.15, area_factor: float = 1.5,
               step: int = 4) -> list[WallView]:
    """The views of the walls an image shows obliquely.

    Parameters
    ----------
    directions : (3, 3) ndarray
        Unit vanishing directions in the camera frame (x right, y down, z forward), rows
        vertical, lateral, depth (:class:`workbench.layout.vanishing.VanishingPoints`).
    focal : float
        Focal length in pixels of the image.
    principal_point : (2,) ndarray
        ``(cx, cy)`` in pixels.
    conf : (H, W, 6) ndarray
        Surface-label confidences in FACES order; a wall has a view when it is the
        most likely face (of floor, walls, ceiling) of at least ``min_fraction`` of
        the pixels.
    max_angle_deg : float
        Rays farther than this from the view's axis are left out (see the module).
    min_turn_deg : float
        A wall the camera already faces within this angle gets no view: the image
        itself shows it nearly frontally.
    margin : float
        Context around the wall's part of the view, as a fraction of its extent.
    area_factor : float
        The view has about this many times the pixels of its wall (at most the
        image's focal length: a view never magnifies the wall's nearest part).
    step : int
        Pixel step at which the wall's extent is sampled.

    Returns
    -------
    list of WallView, at most one per wall

    Examples
    --------
    A corridor seen along its axis: the left wall is at 90 degrees, so it gets a view.

    >>> conf = np.zeros((240, 320, 6), np.float32)
    >>> conf[:, :100, 1] = 1; conf[:, 100:, 2] = 1
    >>> d = np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, 1.0]])
    >>> [(v.face, round(v.turn_deg)) for v in wall_views(d, 300.0, np.array([160, 120]), conf)]
    [('left', 90)]
    """
    h, w = conf.shape[:2]
    k_inv = np.linalg.inv(np.array([[focal, 0, principal_point[0]],
                                    [0, focal, principal_point[1]], [0, 0, 1.0]]))
    label = np.argmax(conf[::step, ::step, :5], axis=2)
    ys, xs = np.mgrid[0:h:step, 0:w:step]
    tan_max = np.tan(np.radians(max_angle_deg))
    lateral, depth = np.asarray(directions[1], float), np.asarray(directions[2], float)
    views = []
    for face, code in WALL_FACES.items():
        on = label == code
        if on.mean() < min_fraction:
            continue
        if face == "middle":
            normal = depth if depth[2] >= 0 else -depth
        else:  # the left wall is faced by turning left (-x), the right one by turning right
            normal = lateral if (lateral[0] >= 0) == (face == "right") else -lateral
        rot = _facing_rotation(np.asarray(directions[0], float), normal)
        turn = float(np.degrees(np.arccos(np.clip(rot[2, 2], -1.0, 1.0))))
        if turn < min_turn_deg:
            continue
        rays = np.stack([xs[on], ys[on], np.ones(int(on.sum()))], 1) @ (rot @ k_inv).T
        front = rays[:, 2] > 1e-6
        xn, yn = rays[front, 0] / rays[front, 2], rays[front, 1] / rays[front, 2]
        inside = (np.abs(xn) <= tan_max) & (np.abs(yn) <= tan_max)
        if inside.sum() < 16:
            continue
        x0, x1 = np.percentile(xn[inside], [0.5, 99.5])
        y0, y1 = np.percentile(yn[inside], [0.5, 99.5])
        if x1 - x0 < 1e-3 or y1 - y0 < 1e-3:  # the wall is a line from here
            continue
        mx, my = margin * (x1 - x0), margin * (y1 - y0)
        x0, x1 = max(x0 - mx, -tan_max), min(x1 + mx, tan_max)
        y0, y1 = y0 - my, y1 + my
        wall_px = on.sum() * step * step
        fv = min(focal, float(np.sqrt(area_factor * wall_px / ((x1 - x0) * (y1 - y0)))))
        k_view = np.array([[fv, 0, -x0 * fv], [0, fv, -y0 * fv], [0, 0, 1.0]])
        size = (int(np.ceil((x1 - x0) * fv)), int(np.ceil((y1 - y0) * fv)))
        views.append(WallView(face, k_view @ rot @ k_inv, size, turn))
    return views


def warp_view(array: np.ndarray, view: WallView) -> np.ndarray:
    """An image or a stack of channels (H, W[, C]) re-projected into ``view`` (bilinear).

    Pixels of the view that see no pixel of the image are 0.
    """
    import cv2

    a = np.ascontiguousarray(array)
    if a.ndim == 3 and a.shape[2] > 4:  # OpenCV warps at most four channels at a time
        return np.concatenate([warp_view(a[..., i:i + 4], view)
                               for i in range(0, a.shape[2], 4)], axis=2)
    out = cv2.warpPerspective(a, view.H, view.size, flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out[..., None] if a.ndim == 3 and out.ndim == 2 else out


def map_points(points: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) through a homography: the mapped points and their homogeneous w.

    A point with ``w <= 0`` lies behind the camera of the target frame.
    """
    p = np.c_[np.asarray(points, float).reshape(-1, 2), np.ones(len(points))] @ H.T
    w = p[:, 2]
    safe = np.where(np.abs(w) < 1e-12, 1e-12, w)
    return p[:, :2] / safe[:, None], w


def map_segments(segments: np.ndarray, membership: np.ndarray, view: WallView
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (S, 4) of the image in view pixels, with their vanishing directions.

    A homography maps lines to lines and keeps which vanishing point they meet, so
    the line channels of a view are the image's segments drawn again. Segments with
    an end behind the view's camera are dropped.
    """
    s = np.asarray(segments, float).reshape(-1, 4)
    a, wa = map_points(s[:, :2], view.H)
    b, wb = map_points(s[:, 2:], view.H)
    ok = (wa > 0) & (wb > 0)
    return np.c_[a, b][ok], np.asarray(membership)[ok]


def boxes_to_image(boxes_xywh: np.ndarray, view: WallView, shape: tuple[int, int]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of a view as boxes of the image: the bounding box of each mapped-back corner.

    A rectangle on the wall maps back to the quadrilateral the image shows of it,
    and an image box is the bounding box of that.

    Returns
    -------
    boxes : (N, 4) ndarray, ``(x, y, w, h)`` in image pixels, clipped to the image
    ok : (N,) bool ndarray, False where a corner falls behind the camera or the
        clipped box is under 2 pixels wide or high
    """
    b = np.asarray(boxes_xywh, float).reshape(-1, 4)
    x0, y0, x1, y1 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    corners = np.stack([np.c_[x0, y0], np.c_[x1, y0], np.c_[x1, y1], np.c_[x0, y1]], 1)
    p, w = map_points(corners.reshape(-1, 2), np.linalg.inv(view.H))
    p, w = p.reshape(-1, 4, 2), w.reshape(-1, 4)
    h_img, w_img = shape
    lo = np.clip(p.min(1), 0, [w_img, h_img])
    hi = np.clip(p.max(1), 0, [w_img, h_img])
    out = np.c_[lo, hi - lo]
    ok = (w > 1e-9).all(1) & (out[:, 2] >= 2) & (out[:, 3] >= 2)
    return out, ok
