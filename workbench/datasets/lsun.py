"""LSUN room layout ground truth: room type (0..10), key points and face polygons.

The LSUN toolkit ships one MATLAB file per split (``training.mat``,
``validation.mat``, ``testing.mat``) holding a 1 x N struct array named like the
split, with fields

``image``       image name (``ROOT/images/NAME.jpg``)
``scene``       scene category (``bedroom``, ``living_room``, ...)
``type``        layout type 0..10 (absent in the test split)
``point``       (K, 2) key points ``(x, y)`` in pixels, in the type's fixed order
``resolution``  image size ``[height, width]``

We also read and write a JSON variant with the same fields, used by the tests
and for exchange::

    {"format": "lsun-room-layout", "images": [{"image": "NAME", "scene": "bedroom",
      "type": 5, "point": [[x, y], ...], "resolution": [H, W]}]}

Key points are MATLAB 1-based pixels (the toolkit rounds them to matrix indices);
the reader shifts them to our 0-based pixel-centre coordinates and the writer back.
They go to ``LayoutAnnotation.corners`` in the type's order (which the ordered
corner error needs), the type to ``LayoutAnnotation.room_type``, the scene to
``Annotation.tags``, and the face polygons derived from type and key points
(:func:`lsun_face_polygons`) to ``LayoutAnnotation.polygons``, so
``LayoutAnnotation.face_map`` gives the toolkit's segmentation with our
:data:`~workbench.annotation.FACE_CODES`. :func:`lsun_type_and_keypoints` goes the
other way, from the face polygons of any box layout (renderer, Hedau) to an LSUN
record.

References
----------
Y. Zhang et al., "Large-scale Scene Understanding Challenge: Room Layout
Estimation", LSUN workshop, CVPR 2015/2016.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.annotation import Annotation, LayoutAnnotation
from workbench.datasets._common import FileDataset, image_size
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_json, read_json

__all__ = ["load_lsun", "write_lsun_json", "lsun_face_polygons", "lsun_type_and_keypoints",
           "LSUN_N_TYPES", "LSUN_TYPE_FACES", "LSUN_N_POINTS"]

#: LSUN layout types are 0..10.
LSUN_N_TYPES = 11


def _records_from_mat(p: Path) -> list[dict[str, Any]]:
    import scipy.io as sio

    try:
        d = sio.loadmat(p)
    except Exception as e:  # scipy raises many types for corrupt files
        raise WorkbenchError(f"not a readable MATLAB .mat file: {e}", path=p) from e
    structs = {k: v for k, v in d.items() if not k.startswith("__")
               and isinstance(v, np.ndarray) and v.dtype.names and "image" in v.dtype.names}
    if len(structs) != 1:
        have = sorted(k for k in d if not k.startswith("__"))
        raise WorkbenchError(f"unexpected variables {have}: expected one struct array "
                             "(training/validation/testing) with an 'image' field", path=p)
    (arr,) = structs.values()
    out = []
    for s in arr.ravel():
        rec: dict[str, Any] = {}
        for f in arr.dtype.names:
            v = s[f]
            if f in ("image", "scene"):
                rec[f] = str(np.asarray(v).ravel()[0]) if np.size(v) else ""
            elif f == "type":
                rec[f] = int(np.asarray(v).ravel()[0]) if np.size(v) else None
            elif f in ("point", "resolution"):
                rec[f] = np.asarray(v, float).tolist() if np.size(v) else []
        out.append(rec)
    return out


def _records_from_json(p: Path) -> list[dict[str, Any]]:
    doc = read_json(p)
    recs = doc.get("images") if isinstance(doc, dict) else doc
    if not isinstance(recs, list):
        raise WorkbenchError("expected a list of LSUN records or {'images': [...]}", path=p)
    return recs


def load_lsun(path: str | PathLike[str], *, image_root: str | PathLike[str] | None = None,
              ) -> FileDataset:
    """Read an LSUN room-layout split (toolkit ``.mat`` or our ``.json`` variant).

    Parameters
    ----------
    path : path
        ``training.mat`` / ``validation.mat`` / ``testing.mat`` or ``.json``.
    image_root : path, optional
        Folder of ``NAME.jpg``; default ``images/`` beside the file, else its folder.

    Returns
    -------
    FileDataset
        Image sizes from the image headers when the images are present, else from
        ``resolution``.
    """
    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("LSUN annotation file not found", path=p)
    recs = _records_from_mat(p) if p.suffix.lower() == ".mat" else _records_from_json(p)
    if image_root is None:
        root = p.parent / "images" if (p.parent / "images").is_dir() else p.parent
    else:
        root = Path(image_root)
    anns, paths = [], []
    for i, r in enumerate(recs):
        where = f"record {i}"
        if not isinstance(r, dict) or not r.get("image"):
            raise WorkbenchError(f"{where}: lacks 'image' (the image name)", path=p)
        name = str(r["image"])
        img = root / (name if Path(name).suffix else name + ".jpg")
        t = r.get("type")
        if t is not None and not 0 <= int(t) < LSUN_N_TYPES:
            raise WorkbenchError(f"{where} ({name}): layout type {t} is not in 0..10", path=p)
        try:
            pts = np.asarray(r.get("point") or [], float).reshape(-1, 2)
        except ValueError as e:
            raise WorkbenchError(f"{where} ({name}): 'point' must be (K, 2) numbers",
                                 path=p) from e
        res = r.get("resolution") or []
        if img.is_file():
            w, h = image_size(img)
        elif len(np.ravel(res)) == 2:
            h, w = (int(v) for v in np.ravel(res))
        else:
            raise WorkbenchError(f"{where} ({name}): image {img} not found and no "
                                 "'resolution' [height, width] given", path=p)
        pts = pts - 1.0  # MATLAB 1-based -> 0-based pixel centres
        polys = {}
        if t is not None:
            if len(pts) != LSUN_N_POINTS[int(t)]:
                raise WorkbenchError(f"{where} ({name}): layout type {t} needs "
                                     f"{LSUN_N_POINTS[int(t)]} key points, got {len(pts)}; "
                                     "fix 'point' or 'type'", path=p)
            try:
                polys = lsun_face_polygons(int(t), pts, w, h)
            except WorkbenchError as e:  # a degenerate record: keep its points, no faces
                warnings.warn(f"{p}: {where} ({name}): {e}; no face polygons", stacklevel=2)
        lay = LayoutAnnotation(polygons=polys, corners=pts,
                               room_type=None if t is None else int(t))
        tags = [str(r["scene"])] if r.get("scene") else []
        anns.append(Annotation(img.name if img.parent == root else str(img), w, h, layout=lay,
                               tags=tags))
        paths.append(img)
    return FileDataset(anns, paths, name=f"lsun:{p}")


def write_lsun_json(annotations: Sequence[Annotation], path: str | PathLike[str]) -> Path:
    """Write annotations as our LSUN JSON variant (key points 1-based, as the toolkit).

    A layout whose ``room_type`` is set and whose corners are that type's key points
    (as :func:`load_lsun` gives) is written as it is; otherwise type and key points
    are inferred from its face polygons (:func:`lsun_type_and_keypoints`). A layout
    that is no LSUN type is written with ``type`` null and no points, with a warning.
    """
    recs = []
    for a in annotations:
        lay = a.layout or LayoutAnnotation()
        t, pts = lay.room_type, np.asarray(lay.corners, float).reshape(-1, 2)
        if t is None or t not in LSUN_N_POINTS or len(pts) != LSUN_N_POINTS[t]:
            if lay.polygons:
                try:
                    t, pts = lsun_type_and_keypoints(lay, a.width, a.height)
                except WorkbenchError as e:
                    warnings.warn(f"{a.file_name}: {e}; written without an LSUN type",
                                  stacklevel=2)
                    t, pts = None, np.zeros((0, 2))
            else:
                t, pts = None, np.zeros((0, 2))
        recs.append({"image": Path(a.file_name).stem,
                     "scene": a.tags[0] if a.tags else "",
                     "type": t,
                     "point": (pts + 1.0).round(3).tolist(),
                     "resolution": [int(a.height), int(a.width)]})
    return atomic_write_json(Path(path), {"format": "lsun-room-layout", "images": recs})


# ------------------------------------------------------------------ layout geometry
# The 11 LSUN layout types (Zhang et al. 2016). Source: the LSUN room-layout toolkit,
# ``RoomLayoutTypes.m`` (``type(k).region``, ``type(k).lines``) and ``getSegmentation.m``,
# as kept in github.com/leVirve/lsun-room (lib/lsun_toolkit/); the table below is
# written out anew from it. Each face is the cycle of its key points (1-based, in the
# type's key-point order); an edge ``a -> b`` that another face has as ``b -> a`` is a
# boundary line (the toolkit's ``lines``) and the face lies on its side where
# ``cross(b - a, p - a) > 0`` (x right, y down); the other edges run along the image
# border. The toolkit numbers regions as Hedau's gtPolyg:
# 1 floor, 2 middle, 3 right, 4 left, 5 ceiling. Two-wall types call the walls
# middle (left in the image) and right. Key points of type 0: 1, 3, 5, 7 are the
# front wall's corners (top-left, bottom-left, bottom-right, top-right) and 2, 4,
# 6, 8 where the ceiling-left, floor-left, floor-right, ceiling-right edges leave
# the image; the other types keep the order of the toolkit's ``cornermap``.
LSUN_TYPE_FACES: dict[int, dict[str, tuple[int, ...]]] = {
    0: {"floor": (4, 3, 5, 6), "middle": (3, 1, 7, 5), "right": (6, 5, 7, 8),
        "left": (2, 1, 3, 4), "ceiling": (8, 7, 1, 2)},
    1: {"floor": (3, 1, 4, 6), "middle": (5, 4, 1, 2), "right": (6, 4, 5),
        "left": (2, 1, 3)},
    2: {"middle": (3, 1, 4, 6), "right": (6, 4, 5), "left": (2, 1, 3),
        "ceiling": (5, 4, 1, 2)},
    3: {"middle": (2, 1, 3), "right": (3, 1, 4), "ceiling": (4, 1, 2)},
    4: {"floor": (2, 1, 4), "middle": (3, 1, 2), "right": (4, 1, 3)},
    5: {"floor": (5, 4, 6), "middle": (2, 1, 4, 5), "right": (6, 4, 1, 3),
        "ceiling": (3, 1, 2)},
    6: {"floor": (3, 4), "middle": (3, 1, 2, 4), "ceiling": (2, 1)},
    7: {"middle": (2, 1, 3, 4), "right": (4, 3), "left": (1, 2)},
    8: {"middle": (1, 2), "ceiling": (2, 1)},
    9: {"floor": (1, 2), "middle": (2, 1)},
    10: {"middle": (1, 2), "right": (2, 1)},
}
#: Number of key points of each type.
LSUN_N_POINTS: dict[int, int] = {t: max(max(c) for c in f.values())
                                 for t, f in LSUN_TYPE_FACES.items()}


def _face_edges(chain: tuple[int, ...]) -> list[tuple[int, int]]:
    """Directed edges (0-based) of a face's key-point chain, closed cyclically."""
    c = [k - 1 for k in chain]
    if len(c) == 2:
        return [(c[0], c[1])]
    return list(zip(c, c[1:] + c[:1]))


def _type_lines(t: int) -> list[tuple[int, int, str, str]]:
    """Boundary lines ``(i, j, F, G)`` (0-based key points) of type ``t``: face F has
    the edge i -> j, face G the edge j -> i. Chain edges without a partner run along
    the image border and are not lines; the result is the toolkit's ``lines``."""
    directed = {e: f for f, chain in LSUN_TYPE_FACES[t].items() for e in _face_edges(chain)}
    return sorted((i, j, f, directed[(j, i)]) for (i, j), f in directed.items()
                  if (j, i) in directed and i < j)


def _cross(d: np.ndarray, v: np.ndarray) -> np.ndarray:
    return d[..., 0] * v[..., 1] - d[..., 1] * v[..., 0]


def _rect(width: int, height: int) -> np.ndarray:
    """The image as a polygon in pixel-centre coordinates: ``[0, W-1] x [0, H-1]``."""
    w, h = float(width - 1), float(height - 1)
    return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])


def _clip_half_plane(poly: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of convex ``poly`` where ``cross(b - a, p - a) >= 0``."""
    if len(poly) == 0:
        return poly
    d = b - a
    s = _cross(d, poly - a) / np.hypot(*d)
    out = []
    n = len(poly)
    for k in range(n):
        p, q, sp, sq = poly[k], poly[(k + 1) % n], s[k], s[(k + 1) % n]
        if sp >= 0:
            out.append(p)
        if (sp >= 0) != (sq >= 0):
            out.append(p + sp / (sp - sq) * (q - p))
    return np.array(out, float).reshape(-1, 2)


def lsun_face_polygons(room_type: int, points: np.ndarray, width: int, height: int,
                       ) -> dict[str, np.ndarray]:
    """Face polygons of an LSUN layout, clipped to the image.

    Each face is the image rectangle cut by its boundary lines (see
    :data:`LSUN_TYPE_FACES`); the faces of a box are convex, so this is the region
    the toolkit's ``getSegmentation.m`` fills between its drawn segments. Lines run
    through the key points unclamped, so points on, inside or just outside the
    border give the same edge direction.

    Parameters
    ----------
    room_type : int
        LSUN type 0..10.
    points : (K, 2) ndarray
        Key points ``(x, y)``, 0-based pixels (pixel centres at integers), in the
        type's order; ``K = LSUN_N_POINTS[room_type]``.
    width, height : int
        Image size in pixels.

    Returns
    -------
    dict[str, (N, 2) ndarray]
        Face name (:data:`~workbench.annotation.BOX_FACES`) -> polygon inside
        ``[0, W-1] x [0, H-1]``; faces with no area in the image are left out.

    Examples
    --------
    >>> p = lsun_face_polygons(9, np.array([[0.0, 5.0], [9.0, 5.0]]), 10, 10)
    >>> sorted(p), p["floor"].min(axis=0).tolist(), p["floor"].max(axis=0).tolist()
    (['floor', 'middle'], [0.0, 5.0], [9.0, 9.0])
    """
    if room_type not in LSUN_TYPE_FACES:
        raise WorkbenchError(f"LSUN layout type must be 0..10, got {room_type!r}")
    if width < 2 or height < 2:
        raise WorkbenchError(f"image size must be at least 2 x 2 pixels, got {width}x{height}")
    pts = np.asarray(points, float).reshape(-1, 2)
    k = LSUN_N_POINTS[room_type]
    if len(pts) != k or not np.isfinite(pts).all():
        raise WorkbenchError(f"LSUN type {room_type} needs {k} finite key points, got "
                             f"{len(pts)}; fix the record's 'point' or 'type'")
    cuts: dict[str, list[tuple[int, int]]] = {}
    for i, j, f, g in _type_lines(room_type):
        cuts.setdefault(f, []).append((i, j))
        cuts.setdefault(g, []).append((j, i))
    out = {}
    for face in LSUN_TYPE_FACES[room_type]:
        poly = _rect(width, height)
        for a, b in cuts[face]:
            pa, pb = pts[a], pts[b]
            if np.hypot(*(pb - pa)) < 1e-6:
                raise WorkbenchError(f"LSUN type {room_type}: key points {a + 1} and {b + 1} "
                                     "coincide, so their boundary line is undefined")
            poly = _clip_half_plane(poly, pa, pb)
        if len(poly) >= 3 and _area(poly) > 1e-6:
            out[face] = poly
    return out


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def _centroid(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    c = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = c.sum() / 2.0
    if abs(a) < 1e-12:
        return poly.mean(axis=0)
    return np.array([((x + np.roll(x, -1)) * c).sum(), ((y + np.roll(y, -1)) * c).sum()]) / (
        6.0 * a)


def _seg_dist(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance from point ``p`` to the boundary of ``poly``."""
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    L2 = np.maximum((d * d).sum(axis=1), 1e-12)
    t = np.clip(((p - a) * d).sum(axis=1) / L2, 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * d - p).T)))


def _on_border(p: np.ndarray, q: np.ndarray, width: int, height: int, tol: float) -> bool:
    for axis, bound in ((0, 0.0), (0, width - 1.0), (1, 0.0), (1, height - 1.0)):
        if abs(p[axis] - bound) <= tol and abs(q[axis] - bound) <= tol:
            return True
    # renderers that clip to [0, W] x [0, H]
    return any(abs(p[ax] - bd) <= tol and abs(q[ax] - bd) <= tol
               for ax, bd in ((0, float(width)), (1, float(height))))


def _boundary_edges(polys: dict[str, np.ndarray], width: int, height: int, tol: float,
                    max_gap: float) -> dict[frozenset, list[tuple[np.ndarray, np.ndarray]]]:
    """Polygon edges inside the image, grouped by the pair of faces they separate (the
    neighbour is the face whose boundary is nearest the edge's midpoint)."""
    out: dict[frozenset, list[tuple[np.ndarray, np.ndarray]]] = {}
    for f, poly in polys.items():
        for k in range(len(poly)):
            p, q = poly[k], poly[(k + 1) % len(poly)]
            if np.hypot(*(q - p)) < 1e-9 or _on_border(p, q, width, height, tol):
                continue
            m = (p + q) / 2.0
            dist = {g: _seg_dist(m, other) for g, other in polys.items() if g != f}
            if not dist:
                continue
            g = min(dist, key=dist.get)
            if dist[g] <= max_gap:
                out.setdefault(frozenset((f, g)), []).append((p, q))
    return out


def _fit_line(edges: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Total least squares line ``(point, unit direction)`` through edges, weighted by
    length."""
    pts = np.array([e for pq in edges for e in pq])
    wts = np.repeat([np.hypot(*(q - p)) for p, q in edges], 2)
    c = (pts * wts[:, None]).sum(axis=0) / wts.sum()
    X = (pts - c) * np.sqrt(wts)[:, None]
    _, _, vt = np.linalg.svd(X, full_matrices=False)
    return c, vt[0]


def _line_rect(c: np.ndarray, d: np.ndarray, width: int, height: int,
               ) -> tuple[float, float] | None:
    """Parameters ``(t_enter, t_exit)`` of line ``c + t d`` inside ``[0, W-1] x [0, H-1]``."""
    lo, hi = -np.inf, np.inf
    for axis, bound in ((0, width - 1.0), (1, height - 1.0)):
        if abs(d[axis]) < 1e-12:
            if not 0.0 <= c[axis] <= bound:
                return None
            continue
        t0, t1 = (0.0 - c[axis]) / d[axis], (bound - c[axis]) / d[axis]
        lo, hi = max(lo, min(t0, t1)), min(hi, max(t0, t1))
    return (lo, hi) if lo <= hi else None


def lsun_type_and_keypoints(layout: LayoutAnnotation, width: int, height: int, *,
                            min_area_frac: float = 0.001,
                            ) -> tuple[int, np.ndarray]:
    """The LSUN type and key points of a box layout given as face polygons.

    The walls present are renamed by their order from left to right in the image
    (three walls: left, middle, right; two: middle, right; one: middle), the type
    follows from which faces are present, each boundary line of the type is fitted
    (total least squares) to the polygon edges the two faces share, room corners
    are the least-squares intersections of their lines, and the other key points
    are where the lines leave the image ``[0, W-1] x [0, H-1]``, ordered by the
    type's face orientation (:data:`LSUN_TYPE_FACES`).

    Parameters
    ----------
    layout : LayoutAnnotation
        ``polygons`` of the faces (0-based pixels; from :func:`lsun_face_polygons`,
        the renderer or Hedau's ``gtPolyg``).
    width, height : int
        Image size in pixels.
    min_area_frac : float
        Faces smaller than this fraction of the image are ignored.

    Returns
    -------
    room_type : int
    points : (K, 2) ndarray
        Key points ``(x, y)``, 0-based pixels, in the type's order.

    Raises
    ------
    WorkbenchError
        When the faces are not one of the 11 LSUN configurations, or two faces
        that must meet share no edge.

    Examples
    --------
    >>> lay = LayoutAnnotation(polygons=lsun_face_polygons(
    ...     9, np.array([[0.0, 5.0], [9.0, 7.0]]), 10, 10))
    >>> t, p = lsun_type_and_keypoints(lay, 10, 10); t, p.round(6).tolist()
    (9, [[0.0, 5.0], [9.0, 7.0]])
    """
    if width < 2 or height < 2:
        raise WorkbenchError(f"image size must be at least 2 x 2 pixels, got {width}x{height}")
    polys = {f: np.asarray(p, float).reshape(-1, 2) for f, p in layout.polygons.items()}
    polys = {f: p for f, p in polys.items()
             if len(p) >= 3 and _area(p) >= min_area_frac * width * height}
    walls = sorted((f for f in ("left", "middle", "right") if f in polys),
                   key=lambda f: _centroid(polys[f])[0])
    names = {3: ("left", "middle", "right"), 2: ("middle", "right"), 1: ("middle",)}
    if not walls:
        raise WorkbenchError(f"layout has no wall face (faces {sorted(polys)}): no LSUN type")
    canon = {new: polys[old] for old, new in zip(walls, names[len(walls)])}
    canon.update({f: polys[f] for f in ("floor", "ceiling") if f in polys})
    present = set(canon)
    t = next((t for t, fs in LSUN_TYPE_FACES.items() if set(fs) == present), None)
    if t is None:
        raise WorkbenchError(f"faces {sorted(present)} are not one of the 11 LSUN layout types")
    diag = float(np.hypot(width, height))
    groups = _boundary_edges(canon, width, height, tol=1.5, max_gap=0.05 * diag)
    cents = {f: _centroid(p) for f, p in canon.items()}
    pts = np.full((LSUN_N_POINTS[t], 2), np.nan)
    lines = {}
    type_lines = _type_lines(t)
    degree = np.bincount([k for i, j, _, _ in type_lines for k in (i, j)],
                         minlength=len(pts))
    lines, missing = {}, []
    for i, j, f, g in type_lines:
        edges = groups.get(frozenset((f, g)))
        if not edges:
            if degree[i] == 1 and degree[j] == 1:
                raise WorkbenchError(f"LSUN type {t}: faces {f} and {g} share no edge in the "
                                     "layout polygons")
            missing.append((i, j, f, g))
            continue
        c, d = _fit_line(edges)
        if _cross(d, cents[f] - c) < 0:  # face f must lie left of i -> j (y down)
            d = -d
        lines[(i, j)] = (c, d)
    for k in range(len(pts)):
        mine = [cd for ij, cd in lines.items() if k in ij]
        if degree[k] >= 2:  # a room corner: least-squares meeting point of its lines
            if len(mine) < 2:
                raise WorkbenchError(f"LSUN type {t}: room corner {k + 1} is fixed by fewer "
                                     "than two face boundaries in the layout polygons")
            A = np.zeros((2, 2))
            b = np.zeros(2)
            for c, d in mine:
                n = np.array([-d[1], d[0]])
                A += np.outer(n, n)
                b += np.outer(n, n) @ c
            pts[k] = np.linalg.lstsq(A, b, rcond=None)[0]
    for (i, j), (c, d) in lines.items():
        for k in (i, j):
            if degree[k] == 1:
                span = _line_rect(c, d, width, height)
                if span is None:
                    raise WorkbenchError(f"LSUN type {t}: the boundary of key point {k + 1} "
                                         "misses the image")
                pts[k] = c + (span[0] if k == i else span[1]) * d
    if missing:
        _place_hidden_edges(t, pts, missing, degree, canon, width, height)
    return t, pts


def _place_hidden_edges(t: int, pts: np.ndarray, missing: list, degree: np.ndarray,
                        canon: dict[str, np.ndarray], width: int, height: int) -> None:
    """Key points of boundaries that lie wholly outside the image (two faces that meet
    only outside it, e.g. a floor sliver seen past a wall corner): any direction from
    the room corner that keeps the line off the image gives the same faces, so each
    is chosen, one after the other, among 144 directions to best reproduce the face
    map of the input polygons; the point is put one image diagonal from the corner."""
    target = LayoutAnnotation(polygons=canon).face_map(width, height)
    diag = float(np.hypot(width, height))
    angles = np.deg2rad(np.arange(0.0, 360.0, 2.5))
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ends = [(j if degree[i] >= 2 else i, i if degree[i] >= 2 else j)
            for i, j, _, _ in missing]  # (border point, corner)
    for m, c in ends:  # start outside the image, away from its centre
        away = pts[c] - [width / 2, height / 2]
        pts[m] = pts[c] + diag * away / max(np.hypot(*away), 1e-9)
    for m, c in ends:
        best, best_score = pts[m].copy(), -1
        for u in dirs:
            pts[m] = pts[c] + diag * u
            try:
                fm = LayoutAnnotation(polygons=lsun_face_polygons(t, pts, width, height)
                                      ).face_map(width, height)
            except WorkbenchError:
                continue
            score = int(np.count_nonzero(fm == target))
            if score > best_score:
                best, best_score = pts[m].copy(), score
        pts[m] = best
