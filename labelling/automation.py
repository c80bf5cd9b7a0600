"""Automations of the labelling app: pre-fill surfaces, propagate boxes, box layouts.

* :func:`prefill_layout` asks :func:`workbench.layout.recover` (Hedau et al.
  2009) for the room's box layout and stores its faces as the frame's surfaces.
* :func:`propagate` carries a frame's boxes to the next ``n`` frames with the KLT
  point tracker of :mod:`workbench.tracking` (MATLAB Ground Truth Labeler's
  *Point Tracker* automation); the boxes are marked ``propagated`` until a
  person accepts them (:meth:`~labelling.session.LabelSession.accept_propagated`).
* :func:`box_layout` builds the five faces of a box layout from its vanishing
  points and middle-wall corners, and :func:`drag_corner` moves a corner the way
  a person drags it: with vanishing points known, the middle wall's edges stay
  on their vanishing lines (the opposite corner stays put and the other two
  slide along the lines); without them, every face vertex at that place moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labelling.session import LabelSession
from workbench.annotation import BOX_FACES, LayoutAnnotation
from workbench.errors import WorkbenchError
from workbench.tracking import TrackerOptions, propagate_boxes

__all__ = [
    "PropagationResult",
    "propagate",
    "prefill_layout",
    "box_layout",
    "default_box_layout",
    "drag_corner",
]


@dataclass
class PropagationResult:
    """What :func:`propagate` did.

    Attributes
    ----------
    frames : list of int
        Frames that received propagated boxes.
    n_boxes : int
        Propagated boxes stored (lost tracks are not stored).
    n_lost : int
        Box tracks lost on the way (summed over frames).
    """

    frames: list[int]
    n_boxes: int
    n_lost: int


def propagate(session: LabelSession, frame: int, n: int, *, detector: str = "mineigen",
              options: TrackerOptions | None = None) -> PropagationResult:
    """Propagate the boxes of ``frame`` to the next ``n`` frames (one undo step).

    Parameters
    ----------
    session : LabelSession
    frame : int
        The frame whose boxes are carried forward.
    n : int
        How many following frames receive boxes (stops at the last frame).
    detector : {'mineigen', 'harris', 'fast', 'orb', 'sift'}
        Corner detector of the point tracker (display names accepted).
    options : TrackerOptions, optional
        Tracker options (default ``TrackerOptions()``).

    Returns
    -------
    PropagationResult
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise WorkbenchError(f"n must be a positive number of frames, got {n!r}")
    i0 = session._idx(frame)
    last = min(len(session) - 1, i0 + int(n))
    boxes = [b for b in session.boxes(i0) if not b.extra.get("lost")]
    if not boxes:
        raise WorkbenchError(f"frame {i0} has no boxes to propagate; draw boxes first")
    if last == i0:
        return PropagationResult([], 0, 0)
    frames = [session.image(j) for j in range(i0, last + 1)]
    out = propagate_boxes(frames, boxes, detector=detector,
                          options=options if options is not None else TrackerOptions())
    results = {i0 + t: out[t] for t in range(1, len(out))}
    n_lost = sum(1 for bs in results.values() for b in bs if b.extra.get("lost"))
    session.set_propagated(results, what=f"propagate {len(boxes)} boxes to {len(results)} "
                                         f"frames ({detector})")
    n_boxes = sum(len(bs) for bs in results.values()) - n_lost
    return PropagationResult(sorted(results), n_boxes, n_lost)


def prefill_layout(session: LabelSession, frame: int, *, recover=None) -> LayoutAnnotation:
    """Pre-fill frame ``frame``'s surfaces with the recovered room layout.

    Parameters
    ----------
    session : LabelSession
    frame : int
    recover : callable, optional
        ``image -> RoomLayout`` (``.found``, ``.faces`` polygons, ``.corners``,
        ``.vp_image``, ``.best.corners``, ``.image_scale``); default
        :func:`workbench.layout.recover`.

    Returns
    -------
    LayoutAnnotation
        What was stored (one undo step).
    """
    if recover is None:
        try:
            from workbench.layout import recover
            if not callable(recover):  # the package may expose the module only
                recover = recover.recover
        except (ImportError, AttributeError) as e:
            raise WorkbenchError("room layout recovery (workbench.layout.recover) is not "
                                 "available in this installation; draw the faces with the "
                                 "polygon tool or start from a default box layout") from e
    i = session._idx(frame)
    result = recover(session.image(i))
    if not getattr(result, "found", True):
        raise WorkbenchError(f"layout recovery found no room box in frame {i} "
                             f"({session.names[i]}): {getattr(result, 'reason', '')}; draw "
                             "the faces with the polygon tool or start from a default box")
    k = 1.0 / float(getattr(result, "image_scale", 1.0) or 1.0)  # result px -> frame px
    faces = getattr(result, "faces", None) or {}
    polygons = {f: np.asarray(p, float).reshape(-1, 2) * k for f, p in faces.items()
                if f in BOX_FACES and len(np.asarray(p).reshape(-1, 2)) >= 3}
    if not polygons:
        raise WorkbenchError(f"layout recovery found no room faces in frame {i} "
                             f"({session.names[i]}); draw them with the polygon tool")
    corners = np.asarray(getattr(result, "corners", np.zeros((0, 2))), float).reshape(-1, 2)
    layout = LayoutAnnotation(polygons=polygons, corners=corners * k,
                              vp=getattr(result, "vp", None),
                              focal=(float(result.focal) * k if getattr(result, "focal", 0)
                                     else None))
    vp = getattr(result, "vp_image", None)
    if vp is not None:
        vp = np.asarray(vp, float).reshape(3, 3).copy()
        vp[:, :2] *= k
    best = getattr(result, "best", None)
    box = None if best is None else np.asarray(best.corners, float).reshape(4, 2) * k
    if box is None:
        box = _middle_corners(polygons)
    session.set_layout(i, layout, what="pre-fill layout", vp_image=vp, box_corners=box)
    return layout


def _middle_corners(polygons: dict[str, np.ndarray]) -> np.ndarray | None:
    """The middle wall's four corners TL, TR, BR, BL when its polygon is a quad."""
    c = polygons.get("middle")
    if c is None or len(c) != 4:
        return None
    s = c.sum(1)
    d = c[:, 0] - c[:, 1]
    tl, br = c[np.argmin(s)], c[np.argmax(s)]
    tr, bl = c[np.argmax(d)], c[np.argmin(d)]
    out = np.array([tl, tr, br, bl], float)
    return out if len({tuple(p) for p in out.tolist()}) == 4 else None


def _h(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, float).ravel()
    return p if p.size == 3 else np.array([p[0], p[1], 1.0])


def _params(vp_image: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Ray offsets ``(t_left, t_right, t_top, t_bottom)`` of a middle wall TL, TR, BR, BL."""
    v1, v2, e = (_h(v) for v in vp_image)
    if abs(e[2]) < 1e-12:
        raise WorkbenchError("the depth vanishing point (third) must be finite")
    e = e / e[2]
    a, c = _h(corners[0]), _h(corners[2])
    row = np.cross([e[0], e[1], 1.0], [e[0] + 1.0, e[1], 1.0])  # horizontal line through e
    col = np.cross([e[0], e[1], 1.0], [e[0], e[1] + 1.0, 1.0])  # vertical line through e

    def cross_at(line, ref, k):
        p = np.cross(line, ref)
        if abs(p[2]) < 1e-12:
            raise WorkbenchError("a middle-wall edge is parallel to its sampling line; "
                                 "move the corner")
        return p[k] / p[2] - e[k]
    t_left = cross_at(np.cross(v1, a), row, 0)
    t_right = cross_at(np.cross(v1, c), row, 0)
    t_top = cross_at(np.cross(v2, a), col, 1)
    t_bottom = cross_at(np.cross(v2, c), col, 1)
    return np.array([t_left, t_right, t_top, t_bottom])


def box_layout(vp_image: np.ndarray, corners: np.ndarray, width: int, height: int
               ) -> LayoutAnnotation:
    """The faces of a box layout, clipped to the image.

    Parameters
    ----------
    vp_image : (3, 3) ndarray
        Homogeneous vertical, lateral and depth vanishing points (pixels); the
        depth point, inside the middle wall, must be finite.
    corners : (4, 2) ndarray
        Middle-wall corners TL, TR, BR, BL ``(x, y)`` pixels (may lie outside
        the image). Only TL and BR are used: the other two follow from the
        vanishing lines.
    width, height : int
        Image size in pixels.

    Returns
    -------
    LayoutAnnotation
        ``polygons`` of the visible faces; ``corners`` the middle wall's corners.

    Examples
    --------
    >>> vp = np.array([[0., 1., 0.], [1., 0., 0.], [50., 40., 1.]])
    >>> lay = box_layout(vp, [[30, 20], [70, 20], [70, 60], [30, 60]], 100, 80)
    >>> sorted(lay.polygons)
    ['ceiling', 'floor', 'left', 'middle', 'right']
    """
    from workbench.layout.candidates import _corners, box_lines, face_polygons

    vp = np.asarray(vp_image, float)
    if vp.shape == (3, 2):
        vp = np.column_stack([vp, np.ones(3)])
    if vp.shape != (3, 3):
        raise WorkbenchError(f"vp_image must be (3, 3) homogeneous or (3, 2), got {vp.shape}")
    c = np.asarray(corners, float)
    if c.shape != (4, 2) or not np.isfinite(c).all():
        raise WorkbenchError(f"corners must be (4, 2) finite TL, TR, BR, BL, got {c.shape}")
    params = _params(vp, c)
    polys = face_polygons(vp, params, int(width), int(height))
    full = _corners(box_lines(vp, params[None]))[0]
    return LayoutAnnotation(polygons=polys, corners=full)


def default_box_layout(width: int, height: int) -> tuple[LayoutAnnotation, np.ndarray]:
    """A one-point-perspective box to start dragging from.

    Vertical and lateral vanishing points at infinity, the depth point at the
    image centre, the middle wall the central third of the image.

    Returns
    -------
    layout : LayoutAnnotation
    vp_image : (3, 3) ndarray
    """
    vp = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [width / 2.0, height / 2.0, 1.0]])
    x0, x1, y0, y1 = width / 3.0, 2 * width / 3.0, height / 3.0, 2 * height / 3.0
    return box_layout(vp, [[x0, y0], [x1, y0], [x1, y1], [x0, y1]], width, height), vp


def drag_corner(session: LabelSession, frame: int, start: tuple[float, float],
                end: tuple[float, float], *, tolerance_px: float = 1.5) -> bool:
    """Move the layout corner at ``start`` to ``end`` (pixels), one undo step.

    With the frame's vanishing points and middle-wall corners stored (a
    pre-filled or default box layout) and ``start`` at a middle-wall corner, the
    box is rebuilt with that corner at ``end``, the opposite corner fixed and
    the edges on their vanishing lines. Otherwise every face vertex within
    ``tolerance_px`` of ``start`` moves to ``end`` (faces stay glued together).
    Returns False when no vertex is near ``start``.
    """
    i = session._idx(frame)
    a = session.annotation(i)
    if a.layout is None:
        return False
    s, t = np.asarray(start, float), np.asarray(end, float)
    vp = session.vp_image(i)
    box = a.extra.get("box_corners")
    if vp is not None and box is not None:
        box = np.asarray(box, float)
        d = np.linalg.norm(box - s, axis=1)
        k = int(np.argmin(d))
        if d[k] <= tolerance_px:
            new = box.copy()
            new[k] = t
            opp = new[(k + 2) % 4]
            tl_br = _from_two(vp, k, t, opp)
            if tl_br is not None:
                try:
                    lay = box_layout(vp, tl_br, a.width, a.height)
                except WorkbenchError:
                    lay = None
                if lay is not None and lay.polygons:
                    session.set_layout(i, lay, what="drag layout corner", vp_image=vp,
                                       box_corners=lay.corners)
                    return True
    moved = False
    polys = {}
    for f, p in a.layout.polygons.items():
        p = p.copy()
        near = np.linalg.norm(p - s, axis=1) <= tolerance_px
        if near.any():
            p[near] = t
            moved = True
        polys[f] = p
    if not moved:
        return False
    lay = LayoutAnnotation(polygons=polys, corners=a.layout.corners, vp=a.layout.vp,
                           focal=a.layout.focal, room_type=a.layout.room_type)
    session.set_layout(i, lay, what="drag layout vertex")
    return True


def _from_two(vp: np.ndarray, k: int, p: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """Middle-wall corners TL, TR, BR, BL from corner ``k`` at ``p`` and its opposite ``q``."""
    v1, v2 = _h(vp[0]), _h(vp[1])
    ph, qh = _h(p), _h(q)
    hn = {0: 1, 1: 0, 2: 3, 3: 2}[k]   # shares the horizontal edge with k
    vn = {0: 3, 3: 0, 1: 2, 2: 1}[k]   # shares the vertical edge with k
    x_h = np.cross(np.cross(ph, v2), np.cross(qh, v1))
    x_v = np.cross(np.cross(ph, v1), np.cross(qh, v2))
    if abs(x_h[2]) < 1e-12 or abs(x_v[2]) < 1e-12:
        return None
    out = np.zeros((4, 2))
    out[k], out[(k + 2) % 4] = p, q
    out[hn], out[vn] = x_h[:2] / x_h[2], x_v[:2] / x_v[2]
    return out
