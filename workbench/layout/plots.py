"""Pictures of the layout stages (thesis figures 5.6-5.9).

Functions draw on matplotlib axes (for notebooks) or return RGB arrays (for the
CLI overlays); none of them changes the inputs.
"""

from __future__ import annotations

import cv2
import numpy as np

from workbench.annotation import FACE_CODES, FACES

__all__ = ["FACE_COLOURS", "VP_COLOURS", "overlay_layout", "overlay_surface_labels",
           "plot_vanishing_lines", "plot_candidate_grid", "plot_best_box",
           "plot_surface_labels"]

#: RGB colour per face name.
FACE_COLOURS: dict[str, tuple[int, int, int]] = {
    "floor": (230, 60, 60), "left": (60, 180, 75), "middle": (0, 130, 200),
    "right": (255, 225, 25), "ceiling": (145, 30, 180), "object": (128, 128, 128),
}
#: RGB colour of segments of the vertical, lateral and depth vanishing point.
VP_COLOURS: tuple[tuple[int, int, int], ...] = ((220, 20, 60), (30, 144, 255), (50, 205, 50))


def _face_rgb(label_map: np.ndarray) -> np.ndarray:
    lut = np.zeros((256, 3), np.uint8)
    for name, code in FACE_CODES.items():
        lut[code] = FACE_COLOURS[name]
    return lut[label_map]


def overlay_layout(image: np.ndarray, layout, *, alpha: float = 0.35) -> np.ndarray:
    """(H, W, 3) uint8 RGB: the best box's faces tinted, their edges drawn, segments by VP."""
    out = image.copy()
    if layout.found and layout.label_map is not None:
        tint = _face_rgb(layout.label_map)
        out = (out * (1 - alpha) + tint * alpha).astype(np.uint8)
        for poly in layout.faces.values():
            cv2.polylines(out, [np.round(poly).astype(np.int32)], True, (255, 0, 0), 2)
    for seg, m in zip(layout.segments, layout.membership):
        col = VP_COLOURS[m] if m >= 0 else (200, 200, 200)
        cv2.line(out, tuple(int(round(v)) for v in seg[:2]),
                 tuple(int(round(v)) for v in seg[2:]), col, 1)
    return out


def overlay_surface_labels(image: np.ndarray, layout, *, alpha: float = 0.5) -> np.ndarray:
    """(H, W, 3) uint8 RGB tinted by the arg-max surface label (figure 5.9)."""
    if layout.surface_labels is None:
        return image.copy()
    tint = _face_rgb(layout.surface_labels)
    return (image * (1 - alpha) + tint * alpha).astype(np.uint8)


def plot_vanishing_lines(ax, image: np.ndarray, layout) -> None:
    """Segments coloured by their vanishing point (vertical red, lateral blue, depth green)."""
    ax.imshow(image)
    for seg, m in zip(layout.segments, layout.membership):
        col = np.array(VP_COLOURS[m]) / 255 if m >= 0 else (0.8, 0.8, 0.8)
        ax.plot([seg[0], seg[2]], [seg[1], seg[3]], color=col, lw=1.5)
    h, w = image.shape[:2]
    for k, v in enumerate(layout.vp_image):
        if abs(v[2]) > 1e-9 and -w < v[0] / v[2] < 2 * w and -h < v[1] / v[2] < 2 * h:
            ax.plot(v[0] / v[2], v[1] / v[2], "o", color=np.array(VP_COLOURS[k]) / 255, ms=8)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_title(f"vanishing lines (f = {layout.focal:.0f} px)")
    ax.axis("off")


def plot_best_box(ax, image: np.ndarray, layout) -> None:
    """The best box over the image (figure 5.8)."""
    ax.imshow(overlay_layout(image, layout))
    ax.set_title("best box" if layout.found else f"not found: {layout.reason}", fontsize=9)
    ax.axis("off")


def plot_surface_labels(ax, image: np.ndarray, layout) -> None:
    """Surface labels (arg-max confidence) over the image (figure 5.9)."""
    ax.imshow(overlay_surface_labels(image, layout))
    ax.set_title("surface labels: " + ", ".join(FACES), fontsize=8)
    ax.axis("off")


def plot_candidate_grid(image: np.ndarray, layout, *, n: int = 25):
    """A grid of the top ``n`` candidates with their scores (figure 5.7); returns the figure."""
    import matplotlib.pyplot as plt

    from workbench.layout.candidates import face_polygons

    k = int(np.ceil(np.sqrt(n)))
    fig, axes = plt.subplots(k, k, figsize=(2.2 * k, 1.7 * k))
    h, w = image.shape[:2]
    for i, ax in enumerate(np.ravel(axes)):
        ax.axis("off")
        if i >= min(n, len(layout.candidates)):
            continue
        c = layout.candidates[i]
        ax.imshow(image)
        vp = c.vp_image if c.vp_image is not None else layout.vp_image
        for poly in face_polygons(vp, c.params, w, h).values():
            ax.fill(poly[:, 0], poly[:, 1], fill=False, ec="r", lw=1)
        ax.set_title(f"#{i + 1}: {c.score:.2f}", fontsize=7)
    fig.tight_layout()
    return fig
