"""Pictures of data and results: box and layout overlays, face maps, vanishing
lines, precision-recall and miss-rate plots titled like the thesis, contact sheets.

Overlays work on ``(H, W, 3)`` uint8 RGB arrays and return a new array (the input
is not modified); plots return a :class:`matplotlib.figure.Figure` made without
pyplot (no global state, works headless) and optionally save it as PNG.

Face colours are fixed (:data:`FACE_COLOURS`) so every figure of the project
reads the same: floor blue, left wall green, middle wall red, right wall yellow,
ceiling magenta, object grey.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path

import cv2
import numpy as np

from workbench.annotation import BOX_FACES, FACE_CODES, FACES, Box, LayoutAnnotation
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8

__all__ = [
    "FACE_COLOURS",
    "CLASS_COLOURS",
    "VP_COLOURS",
    "draw_boxes",
    "draw_layout",
    "face_map_rgb",
    "overlay_face_map",
    "plot_face_map",
    "draw_vanishing_lines",
    "draw_vanishing_directions",
    "plot_precision_recall",
    "plot_miss_rate",
    "contact_sheet",
    "save_figure",
]

#: Face name -> RGB colour.
FACE_COLOURS: dict[str, tuple[int, int, int]] = {
    "floor": (40, 90, 230), "left": (40, 180, 60), "middle": (220, 40, 40),
    "right": (240, 200, 30), "ceiling": (200, 60, 200), "object": (130, 130, 130),
}
#: Class name -> RGB colour for the project's classes (others get a stable hash colour).
CLASS_COLOURS: dict[str, tuple[int, int, int]] = {
    "door": (0, 200, 255), "text": (255, 140, 0), "sign": (60, 230, 60),
}
#: Colours of vanishing-point groups 0, 1, 2 (vertical first) and of outliers.
VP_COLOURS: tuple[tuple[int, int, int], ...] = ((220, 40, 40), (40, 180, 60), (40, 90, 230))
_OUTLIER = (160, 160, 160)


def _colour(label: str) -> tuple[int, int, int]:
    if label in CLASS_COLOURS:
        return CLASS_COLOURS[label]
    h = zlib.crc32(label.encode("utf-8"))  # stable across runs, spread over hues
    hsv = np.uint8([[[h % 180, 200, 230]]])
    r, g, b = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0]
    return int(r), int(g), int(b)


def _image(image: np.ndarray) -> np.ndarray:
    return as_rgb_uint8(np.asarray(image)).copy()


def _label_text(b: Box, score_format: str) -> str:
    if b.score is None:
        return b.label + (" (partial)" if b.partial else "")
    return score_format.format(score=b.score, label=b.label)


def _put_label(out: np.ndarray, text: str, x: int, y: int, colour, scale: float) -> None:
    font = cv2.FONT_HERSHEY_SIMPLEX
    thick = max(1, int(round(scale * 2)))
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    y0 = max(y - th - base - 2, 0)
    cv2.rectangle(out, (x, y0), (x + tw + 4, y0 + th + base + 2), colour, -1)
    lum = 0.299 * colour[0] + 0.587 * colour[1] + 0.114 * colour[2]
    ink = (0, 0, 0) if lum > 140 else (255, 255, 255)
    cv2.putText(out, text, (x + 2, y0 + th + 1), font, scale, ink, thick, cv2.LINE_AA)


def _dashed_rect(out, p0, p1, colour, thickness, dash=8) -> None:
    (x0, y0), (x1, y1) = p0, p1
    for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                 ((x0, y1), (x0, y0))):
        length = int(np.hypot(b[0] - a[0], b[1] - a[1]))
        for s in range(0, max(length, 1), 2 * dash):
            t0, t1 = s / max(length, 1), min(s + dash, length) / max(length, 1)
            q0 = (int(a[0] + (b[0] - a[0]) * t0), int(a[1] + (b[1] - a[1]) * t0))
            q1 = (int(a[0] + (b[0] - a[0]) * t1), int(a[1] + (b[1] - a[1]) * t1))
            cv2.line(out, q0, q1, colour, thickness, cv2.LINE_AA)


def draw_boxes(
    image: np.ndarray, boxes: Sequence[Box], *, score_format: str = "Confidence = {score:.2f}",
    colours: Mapping[str, tuple[int, int, int]] | None = None, thickness: int | None = None,
    labels: bool = True,
) -> np.ndarray:
    """Draw boxes with their labels, as the thesis's figures do.

    Ground truth is labelled with its class (``door (partial)``); detections with
    their score, ``Confidence = 0.90`` by default. Partial boxes are dashed,
    ignore regions grey.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    boxes : sequence of Box
        ``(x, y, w, h)`` in pixels.
    score_format : str
        Format of a detection's label, with fields ``score`` and ``label``.
    colours : mapping, optional
        Class -> RGB colour (default :data:`CLASS_COLOURS`).
    thickness : int, optional
        Line width in pixels (default scales with the image).
    labels : bool
        Write the label text.

    Returns
    -------
    (H, W, 3) uint8 ndarray

    Examples
    --------
    >>> out = draw_boxes(np.zeros((40, 60, 3), np.uint8), [Box(5, 5, 20, 20, "door", score=.9)])
    >>> out.shape, bool(out.any())
    ((40, 60, 3), True)
    """
    out = _image(image)
    h, w = out.shape[:2]
    t = thickness or max(1, int(round(max(h, w) / 320)))
    scale = max(0.35, max(h, w) / 1400)
    for b in boxes:
        c = (150, 150, 150) if b.ignore else (colours or {}).get(b.label, _colour(b.label))
        p0 = (int(round(b.x)), int(round(b.y)))
        p1 = (int(round(b.x + b.w)), int(round(b.y + b.h)))
        if b.partial:
            _dashed_rect(out, p0, p1, c, t)
        else:
            cv2.rectangle(out, p0, p1, c, t, cv2.LINE_AA)
        if labels:
            _put_label(out, _label_text(b, score_format), p0[0], p0[1], c, scale)
    return out


def draw_layout(image: np.ndarray, layout: LayoutAnnotation, *, fill_alpha: float = 0.25,
                corners: bool = True) -> np.ndarray:
    """Draw a room layout: face polygons (filled lightly, outlined) and corners.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    layout : LayoutAnnotation
        Polygons ``(x, y)`` in pixels; corners drawn as white dots.
    fill_alpha : float
        Opacity of the face fill in [0, 1].
    corners : bool
        Draw the corner points.
    """
    out = _image(image)
    h, w = out.shape[:2]
    t = max(1, int(round(max(h, w) / 300)))
    fill = out.copy()
    for name in BOX_FACES:
        poly = layout.polygons.get(name)
        if poly is None or len(poly) < 3:
            continue
        pts = np.round(np.asarray(poly) * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillPoly(fill, [pts], FACE_COLOURS[name], cv2.LINE_AA, shift=4)
    out = cv2.addWeighted(fill, fill_alpha, out, 1 - fill_alpha, 0)
    for name in BOX_FACES:
        poly = layout.polygons.get(name)
        if poly is None or len(poly) < 3:
            continue
        pts = np.round(np.asarray(poly) * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(out, [pts], True, FACE_COLOURS[name], t, cv2.LINE_AA, shift=4)
    if corners:
        for x, y in np.asarray(layout.corners).reshape(-1, 2):
            if -1 <= x <= w and -1 <= y <= h:
                cv2.circle(out, (int(round(x)), int(round(y))), 2 * t + 1, (255, 255, 255), -1,
                           cv2.LINE_AA)
                cv2.circle(out, (int(round(x)), int(round(y))), 2 * t + 1, (0, 0, 0), 1,
                           cv2.LINE_AA)
    return out


def face_map_rgb(face_map: np.ndarray) -> np.ndarray:
    """Colour a face map (:data:`~workbench.annotation.FACE_CODES`; 0 black).

    Examples
    --------
    >>> face_map_rgb(np.array([[0, 1]], np.uint8))[0].tolist()
    [[0, 0, 0], [40, 90, 230]]
    """
    m = np.asarray(face_map)
    if m.ndim != 2 or not np.issubdtype(m.dtype, np.integer):
        raise WorkbenchError(f"face map must be a 2D integer array, got {m.dtype} {m.shape}")
    lut = np.zeros((256, 3), np.uint8)
    for name, code in FACE_CODES.items():
        lut[code] = FACE_COLOURS[name]
    return lut[np.clip(m, 0, 255).astype(np.uint8)]


def overlay_face_map(image: np.ndarray, face_map: np.ndarray, *, alpha: float = 0.5
                     ) -> np.ndarray:
    """Blend a coloured face map over an image (unlabelled pixels left as they are)."""
    out = _image(image)
    col = face_map_rgb(face_map)
    if col.shape[:2] != out.shape[:2]:
        raise WorkbenchError(f"face map {col.shape[:2]} and image {out.shape[:2]} differ in size")
    blend = cv2.addWeighted(col, alpha, out, 1 - alpha, 0)
    lab = np.asarray(face_map) > 0
    out[lab] = blend[lab]
    return out


def plot_face_map(face_map: np.ndarray, *, image: np.ndarray | None = None, alpha: float = 0.5,
                  title: str | None = None, path: str | PathLike[str] | None = None):
    """A figure of a face map (over an image if given) with a colour legend.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    shown = face_map_rgb(face_map) if image is None else overlay_face_map(image, face_map,
                                                                         alpha=alpha)
    h, w = shown.shape[:2]
    fig = Figure(figsize=(6.0, 6.0 * h / w + 0.6), layout="constrained")
    ax = fig.add_subplot()
    ax.imshow(shown)
    ax.set_axis_off()
    present = set(np.unique(np.asarray(face_map)).tolist())
    handles = [Patch(color=np.array(FACE_COLOURS[f]) / 255, label=f) for f in FACES
               if FACE_CODES[f] in present]
    if handles:
        ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, -0.12),
                  ncol=len(handles), frameon=False, fontsize=8)
    if title:
        ax.set_title(title)
    if path is not None:
        save_figure(fig, path)
    return fig


def draw_vanishing_lines(image: np.ndarray, segments: np.ndarray, membership: np.ndarray, *,
                         thickness: int = 2) -> np.ndarray:
    """Draw line segments coloured by the vanishing point they belong to.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    segments : (N, 4) ndarray
        ``(x0, y0, x1, y1)`` in pixels.
    membership : (N,) int ndarray
        Vanishing-point index 0, 1, 2 (vertical first) or -1 for outliers (grey).
    """
    out = _image(image)
    s = np.asarray(segments, float).reshape(-1, 4)
    m = np.asarray(membership, int).ravel()
    if len(m) != len(s):
        raise WorkbenchError(f"membership has {len(m)} entries for {len(s)} segments")
    for (x0, y0, x1, y1), k in zip(s, m):
        c = VP_COLOURS[k % len(VP_COLOURS)] if k >= 0 else _OUTLIER
        cv2.line(out, (int(round(x0)), int(round(y0))), (int(round(x1)), int(round(y1))), c,
                 thickness, cv2.LINE_AA)
    return out


def draw_vanishing_directions(image: np.ndarray, vp: np.ndarray, focal: float,
                              pp: tuple[float, float] | None = None, *,
                              thickness: int = 2) -> np.ndarray:
    """Draw where three vanishing directions point, and the horizon.

    From the principal point a ray goes towards each vanishing point (to the image
    border when the point lies outside), in :data:`VP_COLOURS` (vertical first);
    the horizon ``K^-T d_vertical`` is drawn dashed in white.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    vp : (3, 3) ndarray
        Rows are directions in the camera frame (x right, y down, z forward),
        vertical first (``LayoutAnnotation.vp``).
    focal : float
        Focal length in pixels.
    pp : (x, y), optional
        Principal point in pixels; default the image centre.
    """
    out = _image(image)
    h, w = out.shape[:2]
    if focal is None or focal <= 0:
        raise WorkbenchError(f"`focal` must be > 0 pixels, got {focal}")
    cx, cy = (w / 2.0, h / 2.0) if pp is None else (float(pp[0]), float(pp[1]))
    D = np.asarray(vp, float).reshape(-1, 3)
    reach = 2.0 * np.hypot(w, h)
    for k, d in enumerate(D):
        # image direction of the ray from the principal point towards the VP
        if abs(d[2]) > 1e-9:
            vx, vy = cx + focal * d[0] / d[2], cy + focal * d[1] / d[2]
            u = np.array([vx - cx, vy - cy]) * np.sign(d[2])
        else:
            u = d[:2].copy()
        n = np.hypot(*u)
        if n < 1e-9:
            cv2.circle(out, (int(cx), int(cy)), 4 * thickness, VP_COLOURS[k % 3], -1)
            continue
        end = np.array([cx, cy]) + u / n * min(reach, n if abs(d[2]) > 1e-9 and d[2] > 0
                                              else reach)
        cv2.arrowedLine(out, (int(round(cx)), int(round(cy))),
                        (int(np.clip(end[0], -4 * w, 5 * w)), int(np.clip(end[1], -4 * h, 5 * h))),
                        VP_COLOURS[k % 3], thickness, cv2.LINE_AA, tipLength=0.02)
    a, b, c = np.array([[1 / focal, 0, 0], [0, 1 / focal, 0],
                        [-cx / focal, -cy / focal, 1.0]]) @ D[0]
    if abs(b) > 1e-12:
        y0, y1 = -c / b, -(a * w + c) / b
        if max(abs(y0), abs(y1)) < 10 * h:
            _dashed_line(out, (0, int(round(y0))), (w - 1, int(round(y1))), (255, 255, 255),
                         thickness)
    return out


def _dashed_line(out, a, b, colour, thickness, dash=10) -> None:
    length = int(np.hypot(b[0] - a[0], b[1] - a[1]))
    for s in range(0, max(length, 1), 2 * dash):
        t0, t1 = s / max(length, 1), min(s + dash, length) / max(length, 1)
        q0 = (int(a[0] + (b[0] - a[0]) * t0), int(a[1] + (b[1] - a[1]) * t0))
        q1 = (int(a[0] + (b[0] - a[0]) * t1), int(a[1] + (b[1] - a[1]) * t1))
        cv2.line(out, q0, q1, colour, thickness, cv2.LINE_AA)


def _evals(evals) -> list:
    return list(evals.values()) if isinstance(evals, Mapping) else (
        list(evals) if isinstance(evals, (list, tuple)) else [evals])


def plot_precision_recall(evals, *, ap: str = "matlab",
                          path: str | PathLike[str] | None = None):
    """Precision-recall curve titled "Average Precision = 0.90" (as MATLAB's figures).

    Parameters
    ----------
    evals : DetectionEval, list or dict of them
        One curve per class.
    ap : {"matlab", "voc", "coco"}
        Which AP the title (and legend) shows; the thesis's numbers were MATLAB's.
    path : path, optional
        Save the figure as PNG here.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if ap not in ("matlab", "voc", "coco"):
        raise WorkbenchError(f"`ap` must be 'matlab', 'voc' or 'coco', got {ap!r}")
    items = _evals(evals)
    fig = Figure(figsize=(5.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for e in items:
        r = np.concatenate([[0.0], np.nan_to_num(e.recall)])
        p = np.concatenate([[1.0], e.precision])
        value = getattr(e, f"ap_{ap}")
        ax.plot(r, p, color=np.array(_colour(e.label)) / 255, lw=1.8,
                label=f"{e.label} (AP = {value:.2f})")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("Recall")
    ax.set_ylabel("Precision")
    ax.grid(True, alpha=0.4)
    return _finish_curve_plot(fig, ax, items, "Average Precision = {:.2f}", f"ap_{ap}",
                              "Precision-recall", path)


def plot_miss_rate(evals, *, lamr: str = "matlab", path: str | PathLike[str] | None = None):
    """Miss rate against false positives per image, log-log, titled
    "Log Average Miss Rate = 0.20".

    Parameters
    ----------
    evals : DetectionEval, list or dict of them
    lamr : {"matlab", "bbgt"}
        Which log-average miss rate the title shows.
    path : path, optional
        Save the figure as PNG here.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if lamr not in ("matlab", "bbgt"):
        raise WorkbenchError(f"`lamr` must be 'matlab' or 'bbgt', got {lamr!r}")
    attr = "lamr_matlab" if lamr == "matlab" else "lamr"
    items = _evals(evals)
    fig = Figure(figsize=(5.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for e in items:
        f = np.asarray(e.fppi, float)
        m = np.asarray(e.miss_rate, float)
        ok = (f > 0) & np.isfinite(m)
        ax.loglog(f[ok], np.maximum(m[ok], 1e-3), color=np.array(_colour(e.label)) / 255,
                  lw=1.8, label=f"{e.label} (LAMR = {getattr(e, attr):.2f})")
    ax.set_xlabel("False positives per image")
    ax.set_ylabel("Miss rate")
    ax.grid(True, which="both", alpha=0.3)
    return _finish_curve_plot(fig, ax, items, "Log Average Miss Rate = {:.2f}", attr,
                              "Miss rate / FPPI", path)


def _finish_curve_plot(fig, ax, items: list, single_title: str, attr: str, multi_title: str,
                       path: str | PathLike[str] | None):
    """Thesis-style title for one class (its value), legend for several; save if asked."""
    if len(items) == 1:
        ax.set_title(single_title.format(getattr(items[0], attr)))
    else:
        ax.set_title(multi_title)
        ax.legend(loc="lower left", fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig


def contact_sheet(dataset, *, indices: Sequence[int] | None = None, max_images: int = 16,
                  columns: int = 4, tile: tuple[int, int] = (240, 180),
                  draw_truth: bool = True, captions: bool = True) -> np.ndarray:
    """A grid of samples with their ground truth drawn (layout, then boxes).

    Parameters
    ----------
    dataset : Dataset
    indices : sequence of int, optional
        Samples to show; default evenly spaced over the data set.
    max_images : int
        Upper bound on tiles when ``indices`` is not given.
    columns : int
        Tiles per row.
    tile : (width, height)
        Tile size in pixels; images are fitted inside, keeping their aspect.
    draw_truth : bool
        Draw layout polygons and boxes.
    captions : bool
        Write each file name under its image.

    Returns
    -------
    (H, W, 3) uint8 ndarray, RGB
    """
    n = len(dataset)
    if n == 0:
        raise WorkbenchError("the data set is empty: nothing to show")
    if columns < 1 or max_images < 1:
        raise WorkbenchError("`columns` and `max_images` must be >= 1")
    if indices is None:
        k = min(max_images, n)
        indices = np.unique(np.linspace(0, n - 1, k).round().astype(int)).tolist()
    tw, th = tile
    cap_h = 16 if captions else 0
    rows = (len(indices) + columns - 1) // columns
    sheet = np.full((rows * (th + cap_h), min(columns, len(indices)) * tw, 3), 255, np.uint8)
    for j, i in enumerate(indices):
        s = dataset[i]
        im = s.image
        a = s.annotation
        if draw_truth:
            if a.layout is not None and a.layout.polygons:
                im = draw_layout(im, a.layout)
            elif a.layout is not None and a.layout.vp is not None and a.layout.focal:
                pp = a.extra.get("pp")
                im = draw_vanishing_directions(im, a.layout.vp, a.layout.focal,
                                               None if pp is None else tuple(pp))
            if a.boxes:
                im = draw_boxes(im, a.boxes, labels=len(a.boxes) <= 12)
        h, w = im.shape[:2]
        f = min(tw / w, th / h)
        nw, nh = max(1, int(w * f)), max(1, int(h * f))
        small = cv2.resize(im, (nw, nh), interpolation=cv2.INTER_AREA)
        r, c = divmod(j, columns)
        y0, x0 = r * (th + cap_h) + (th - nh) // 2, c * tw + (tw - nw) // 2
        sheet[y0:y0 + nh, x0:x0 + nw] = small
        if captions:
            name = Path(a.file_name).name
            name = name if len(name) <= 30 else name[:27] + "..."
            cv2.putText(sheet, name, (c * tw + 3, r * (th + cap_h) + th + 12),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    return sheet


def save_figure(fig, path: str | PathLike[str], *, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG atomically."""
    import io

    from workbench.fileio import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(Path(path), buf.getvalue(), keep_previous=False)
