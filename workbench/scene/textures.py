"""Procedural textures: surface materials and the images of doors, plates and signs.

Materials (:data:`~workbench.scene.plan.MATERIALS`) are *tileable* multiplicative
patterns with mean about 1, tinted by the surface's base colour at render time:
periodic noise is made by filtering white noise in the Fourier domain (the inverse
FFT of any spectrum is periodic), so a texture repeats without seams. Decorations
are ``uint8`` RGBA images drawn with OpenCV primitives and its Hershey fonts
(no font files): doors (panel, flush, glass, double; frame; lever or knob), text
plates (room names and numbers), and pictogram signs (arrows in four directions,
restroom men / women, accessible, exit).

References
----------
.. [1] K. Perlin, "An image synthesizer", SIGGRAPH 1985 (noise textures).
.. [2] D. Ebert et al., "Texturing and Modeling: A Procedural Approach", 3rd ed.,
   Morgan Kaufmann, 2003 (spectral synthesis, wood, tiles).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from workbench.errors import WorkbenchError
from workbench.scene.plan import MATERIALS, SIGN_KINDS, Door, Sign, TextPlate

__all__ = [
    "Texture",
    "periodic_noise",
    "material_texture",
    "door_image",
    "plate_image",
    "sign_image",
    "light_panel_image",
    "HERSHEY_FONTS",
    "FRAME_M",
]

#: OpenCV's Hershey fonts, indexed by :attr:`TextPlate.font` (modulo their number).
HERSHEY_FONTS = (
    cv2.FONT_HERSHEY_SIMPLEX,
    cv2.FONT_HERSHEY_DUPLEX,
    cv2.FONT_HERSHEY_COMPLEX,
    cv2.FONT_HERSHEY_TRIPLEX,
    cv2.FONT_HERSHEY_PLAIN,
    cv2.FONT_HERSHEY_COMPLEX_SMALL,
    cv2.FONT_HERSHEY_SCRIPT_SIMPLEX,
    cv2.FONT_HERSHEY_SIMPLEX | cv2.FONT_ITALIC,
)
#: Width of a door frame (jambs and head), metres.
FRAME_M = 0.06


@dataclass(frozen=True)
class Texture:
    """A tileable material pattern.

    Attributes
    ----------
    rgb : (S, S, 3) float32 ndarray
        Multiplicative pattern, mean about 1 (multiplied by the surface colour).
    tile_m : float
        Size in metres that one repeat of the pattern covers on a surface.
    """

    rgb: np.ndarray
    tile_m: float


def periodic_noise(rng: np.random.Generator, size: int, beta: float = 2.0, *,
                   aspect: float = 1.0) -> np.ndarray:
    """Tileable ``1 / f**beta`` noise, ``(size, size)`` float32, zero mean, unit std.

    ``aspect`` > 1 stretches the features along the x axis (brushed metal, grain).

    Examples
    --------
    >>> n = periodic_noise(np.random.default_rng(0), 32)
    >>> n.shape, round(float(n.mean()), 6), round(float(n.std()), 3)
    ((32, 32), 0.0, 1.0)
    """
    if size < 2:
        raise WorkbenchError(f"`size` must be >= 2 texels, got {size}")
    white = rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :] * aspect
    f = np.sqrt(fx**2 + fy**2)
    f[0, 0] = 1.0
    spec = np.fft.rfft2(white) / f ** (beta / 2.0)
    spec[0, 0] = 0.0
    out = np.fft.irfft2(spec, s=(size, size))
    out -= out.mean()
    out /= max(float(out.std()), 1e-12)
    return out.astype(np.float32)


def material_texture(material: str, rng: np.random.Generator, *, size: int = 256) -> Texture:
    """A tileable pattern for one of :data:`~workbench.scene.plan.MATERIALS`.

    Parameters
    ----------
    material : str
        ``paint``, ``wood``, ``tiles``, ``carpet``, ``concrete``, ``metal`` or ``glass``.
    rng : numpy.random.Generator
        Source of the pattern's randomness.
    size : int
        Texels per side.

    Examples
    --------
    >>> t = material_texture("tiles", np.random.default_rng(0), size=64)
    >>> t.rgb.shape, 0.8 < float(t.rgb.mean()) < 1.2
    ((64, 64, 3), True)
    """
    if material not in MATERIALS:
        raise WorkbenchError(f"unknown material {material!r}; expected one of {MATERIALS}")
    s = size
    if material == "paint":
        n = 0.025 * periodic_noise(rng, s, 2.5) + 0.012 * periodic_noise(rng, s, 0.5)
        g = 1.0 + n
        rgb, tile = np.stack([g, g, g], -1), 2.0
    elif material == "wood":
        yy, xx = np.mgrid[0:s, 0:s] / s
        warp = 0.35 * periodic_noise(rng, s, 3.0, aspect=4.0)
        k = int(rng.integers(10, 22))
        grain = np.sin(2 * np.pi * (k * yy + warp)) * 0.5 + 0.5
        fine = 0.05 * periodic_noise(rng, s, 1.0, aspect=8.0)
        planks = int(rng.integers(2, 5))
        plank_shade = rng.uniform(0.9, 1.1, planks)[np.minimum((xx * planks).astype(int),
                                                                planks - 1)]
        g = (0.85 + 0.22 * grain**2 + fine) * plank_shade
        rgb = np.stack([g * 1.03, g, g * 0.95], -1)
        tile = 1.2
        del yy, xx
    elif material == "tiles":
        n_t = int(rng.choice([2, 4]))
        cell = s // n_t
        yy, xx = np.mgrid[0:s, 0:s]
        grout_px = max(1, int(cell * rng.uniform(0.02, 0.05)))
        grout = ((yy % cell) < grout_px) | ((xx % cell) < grout_px)
        shade = rng.uniform(0.93, 1.07, (n_t, n_t))[yy // cell, xx // cell]
        g = shade * (1.0 + 0.03 * periodic_noise(rng, s, 1.5))
        g = np.where(grout, rng.uniform(0.55, 0.75), g)
        rgb = np.stack([g, g, g], -1)
        tile = n_t * float(rng.uniform(0.3, 0.6))
    elif material == "carpet":
        g = 1.0 + 0.12 * periodic_noise(rng, s, 0.3) + 0.06 * periodic_noise(rng, s, 2.0)
        rgb = np.stack([g, g * 0.99, g * 1.01], -1)
        tile = 0.8
    elif material == "concrete":
        g = 1.0 + 0.08 * periodic_noise(rng, s, 2.2) + 0.04 * periodic_noise(rng, s, 0.8)
        pits = rng.random((s, s)) < 0.004
        g = np.where(pits, g * 0.7, g)
        rgb = np.stack([g, g, g], -1)
        tile = 2.0
    elif material == "metal":
        g = 1.0 + 0.06 * periodic_noise(rng, s, 1.2, aspect=30.0)
        rgb = np.stack([g, g, g * 1.02], -1)
        tile = 1.0
    else:  # glass
        yy = np.mgrid[0:s, 0:s][0] / s
        g = 1.0 + 0.08 * np.sin(2 * np.pi * yy) + 0.02 * periodic_noise(rng, s, 3.0)
        rgb = np.stack([g * 0.95, g, g * 1.05], -1)
        tile = 2.0
    return Texture(np.clip(rgb, 0.0, 2.0).astype(np.float32), float(tile))


# ---------------------------------------------------------------------------- drawing helpers
def _canvas(w_px: int, h_px: int, color: tuple[int, int, int]) -> np.ndarray:
    img = np.empty((h_px, w_px, 3), np.uint8)
    img[:] = color
    return img


def _shade(color: tuple[int, int, int], f: float) -> tuple[int, int, int]:
    return tuple(int(np.clip(c * f, 0, 255)) for c in color)  # type: ignore[return-value]


def _rgba(img: np.ndarray) -> np.ndarray:
    out = np.empty((*img.shape[:2], 4), np.uint8)
    out[..., :3] = img
    out[..., 3] = 255
    return out


# ---------------------------------------------------------------------------- doors
def _leaf(img: np.ndarray, x0: int, y0: int, x1: int, y1: int, door: Door, ppm: float,
          handle_right: bool, rng: np.random.Generator) -> None:
    """Draw one leaf into ``img`` (rows from the top) between pixel columns x0..x1."""
    color = door.color
    img[y0:y1, x0:x1] = color
    w, h = x1 - x0, y1 - y0
    streaks = (1.0 + 0.04 * rng.standard_normal((24, 6))).astype(np.float32)
    grain = cv2.resize(streaks, (w, h), interpolation=cv2.INTER_CUBIC)
    img[y0:y1, x0:x1] = np.clip(img[y0:y1, x0:x1] * grain[..., None], 0, 255)
    style = door.style
    lw = max(1, int(0.012 * ppm))
    if style in ("panel", "double"):
        n_pan = 2 if rng.random() < 0.6 else 3
        mx, my = int(0.12 * w), int(0.06 * h)
        ph = (h - (n_pan + 1) * my) // n_pan
        for k in range(n_pan):
            py0 = y0 + my + k * (ph + my)
            cv2.rectangle(img, (x0 + mx, py0), (x1 - mx, py0 + ph), _shade(color, 0.78), lw)
            cv2.rectangle(img, (x0 + mx + lw, py0 + lw), (x1 - mx - lw, py0 + ph - lw),
                          _shade(color, 1.12), lw)
    elif style == "glass":
        mx = int(0.15 * w)
        gy0, gy1 = y0 + int(0.08 * h), y0 + int(0.55 * h)
        glass = np.linspace(0.55, 0.8, gy1 - gy0)[:, None, None] * np.array([170, 195, 210])
        img[gy0:gy1, x0 + mx:x1 - mx] = glass.astype(np.uint8)
        cv2.rectangle(img, (x0 + mx, gy0), (x1 - mx, gy1), _shade(color, 0.6), lw * 2)
    # handle at about 1.0 m above the floor
    hy = y1 - int(1.0 * ppm)
    hx = x1 - int(0.09 * ppm) if handle_right else x0 + int(0.09 * ppm)
    metal = (185, 185, 180) if rng.random() < 0.7 else (200, 170, 80)
    if door.handle == "knob":
        cv2.circle(img, (hx, hy), max(2, int(0.03 * ppm)), metal, -1, cv2.LINE_AA)
        cv2.circle(img, (hx, hy), max(2, int(0.03 * ppm)), _shade(metal, 0.6), 1, cv2.LINE_AA)
    else:
        length = int(0.13 * ppm) * (-1 if handle_right else 1)
        cv2.rectangle(img, (hx - int(0.02 * ppm), hy - int(0.04 * ppm)),
                      (hx + int(0.02 * ppm), hy + int(0.04 * ppm)), _shade(metal, 0.8), -1)
        cv2.line(img, (hx, hy), (hx + length, hy), metal, max(2, int(0.02 * ppm)), cv2.LINE_AA)
    if rng.random() < 0.25:  # kick plate
        cv2.rectangle(img, (x0 + 2, y1 - int(0.2 * ppm)), (x1 - 2, y1 - 2), (170, 170, 170), -1)


def door_image(door: Door, rng: np.random.Generator, *, px_per_m: float = 200.0
               ) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The door as seen from its ``side``: frame, leaf (or two) and handle.

    Parameters
    ----------
    door : Door
    rng : numpy.random.Generator
    px_per_m : float
        Texels per metre.

    Returns
    -------
    rgba : (H, W, 4) uint8 ndarray
        Covers ``(width_m + 2 FRAME_M) x (height_m + FRAME_M)``; row 0 is the top.
    leaf_px : (int, int, int, int)
        ``(x0, y0, x1, y1)`` of the leaf area (inside the frame), texels.

    Examples
    --------
    >>> rgba, leaf = door_image(Door(0, 1.0), np.random.default_rng(0), px_per_m=50)
    >>> rgba.shape, leaf
    ((105, 51, 4), (3, 3, 48, 105))
    """
    ppm = float(px_per_m)
    fw = max(2, int(round(FRAME_M * ppm)))
    lw, lh = int(round(door.width_m * ppm)), int(round(door.height_m * ppm))
    W, H = lw + 2 * fw, lh + fw
    img = _canvas(W, H, door.frame_color)
    cv2.rectangle(img, (0, 0), (W - 1, H - 1), _shade(door.frame_color, 0.7), max(1, fw // 4))
    x0, y0, x1, y1 = fw, fw, fw + lw, H
    if door.style == "double":
        mid = (x0 + x1) // 2
        _leaf(img, x0, y0, mid, y1, door, ppm, True, rng)
        _leaf(img, mid, y0, x1, y1, door, ppm, False, rng)
        cv2.line(img, (mid, y0), (mid, y1), _shade(door.color, 0.5), max(1, int(0.008 * ppm)))
    else:
        _leaf(img, x0, y0, x1, y1, door, ppm, door.handle_side == "right", rng)
    cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), _shade(door.color, 0.55), 1)
    return _rgba(img), (x0, y0, x1, y1)


# ---------------------------------------------------------------------------- plates
def plate_image(plate: TextPlate, *, px_per_m: float = 600.0) -> np.ndarray:
    """The plate with its text, fitted to the plate, as ``(H, W, 4)`` uint8 RGBA.

    The font is ``HERSHEY_FONTS[plate.font % 8]``.

    Examples
    --------
    >>> img = plate_image(TextPlate(0, 1.0, "B-214"), px_per_m=300)
    >>> img.shape
    (36, 90, 4)
    """
    W = max(8, int(round(plate.width_m * px_per_m)))
    H = max(4, int(round(plate.height_m * px_per_m)))
    img = _canvas(W, H, plate.color)
    border = max(1, H // 18)
    cv2.rectangle(img, (border, border), (W - 1 - border, H - 1 - border), plate.text_color,
                  max(1, border // 2), cv2.LINE_AA)
    font = HERSHEY_FONTS[int(plate.font) % len(HERSHEY_FONTS)]
    text = plate.text or " "
    thick = max(1, H // 16)
    (tw, th), base = cv2.getTextSize(text, font, 1.0, thick)
    scale = min(0.82 * W / max(tw, 1), 0.6 * H / max(th + base, 1))
    thick = max(1, int(round(thick * min(scale, 1.5))))
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    org = (int((W - tw) / 2), int((H + th) / 2 - base / 3))
    cv2.putText(img, text, org, font, scale, plate.text_color, thick, cv2.LINE_AA)
    return _rgba(img)


# ---------------------------------------------------------------------------- signs
def _person(img: np.ndarray, cx: int, top: int, size: int, color, *, dress: bool) -> None:
    r = max(2, size // 9)
    cv2.circle(img, (cx, top + r), r, color, -1, cv2.LINE_AA)
    body_top = top + 2 * r + size // 30
    bw = size // 5
    if dress:
        pts = np.array([[cx - bw // 2, body_top], [cx + bw // 2, body_top],
                        [cx + bw, top + int(0.68 * size)], [cx - bw, top + int(0.68 * size)]])
        cv2.fillPoly(img, [pts.astype(np.int32)], color, cv2.LINE_AA)
        leg_top = top + int(0.68 * size)
    else:
        cv2.rectangle(img, (cx - bw // 2, body_top), (cx + bw // 2, top + int(0.6 * size)),
                      color, -1)
        leg_top = top + int(0.6 * size)
    lw = max(2, size // 14)
    cv2.line(img, (cx - bw // 4, leg_top), (cx - bw // 4, top + size), color, lw, cv2.LINE_AA)
    cv2.line(img, (cx + bw // 4, leg_top), (cx + bw // 4, top + size), color, lw, cv2.LINE_AA)
    arm = max(2, size // 16)
    cv2.line(img, (cx - bw // 2 - arm, body_top + arm), (cx - bw // 2 - arm, top + size // 2),
             color, arm, cv2.LINE_AA)
    cv2.line(img, (cx + bw // 2 + arm, body_top + arm), (cx + bw // 2 + arm, top + size // 2),
             color, arm, cv2.LINE_AA)


def _arrow(img: np.ndarray, kind: str, color) -> None:
    H, W = img.shape[:2]
    s = min(W, H)
    # arrow pointing right, in a unit square, then rotated
    pts = np.array([[0.15, 0.4], [0.55, 0.4], [0.55, 0.22], [0.88, 0.5], [0.55, 0.78],
                    [0.55, 0.6], [0.15, 0.6]])
    c = pts - 0.5
    rot = {"arrow-right": 0, "arrow-down": 1, "arrow-left": 2, "arrow-up": 3}[kind]
    for _ in range(rot):  # quarter turns clockwise in image coordinates (y down)
        c = np.stack([-c[:, 1], c[:, 0]], axis=1)
    p = c * s + np.array([W / 2, H / 2])
    cv2.fillPoly(img, [np.round(p * 16).astype(np.int32)], color, cv2.LINE_AA, shift=4)


def _wheelchair(img: np.ndarray, color) -> None:
    H, W = img.shape[:2]
    s = min(W, H)
    ox, oy = (W - s) // 2, (H - s) // 2

    def P(x: float, y: float) -> tuple[int, int]:
        return (ox + int(x * s), oy + int(y * s))

    lw = max(2, s // 14)
    cv2.circle(img, P(0.45, 0.17), max(2, s // 13), color, -1, cv2.LINE_AA)
    cv2.line(img, P(0.44, 0.28), P(0.42, 0.55), color, lw, cv2.LINE_AA)      # back
    cv2.line(img, P(0.42, 0.55), P(0.65, 0.55), color, lw, cv2.LINE_AA)      # seat
    cv2.line(img, P(0.65, 0.55), P(0.74, 0.8), color, lw, cv2.LINE_AA)       # leg
    cv2.line(img, P(0.43, 0.38), P(0.62, 0.38), color, lw, cv2.LINE_AA)      # arm
    cv2.ellipse(img, P(0.42, 0.66), (int(0.21 * s), int(0.21 * s)), 0, 200, 520, color,
                max(2, s // 20), cv2.LINE_AA)                                 # wheel


def _exit(img: np.ndarray, color) -> None:
    H, W = img.shape[:2]
    s = min(W, H)
    lw = max(2, s // 12)
    # running figure on the left, door opening on the right, "EXIT" below
    ox = W // 2 - int(0.35 * s)
    oy = int(0.08 * H)

    def P(x: float, y: float) -> tuple[int, int]:
        return (ox + int(x * s), oy + int(y * s * 0.75))

    cv2.circle(img, P(0.25, 0.1), max(2, s // 14), color, -1, cv2.LINE_AA)
    for a, b in (((0.22, 0.22), (0.17, 0.5)), ((0.17, 0.5), (0.32, 0.68)),
                 ((0.32, 0.68), (0.28, 0.9)), ((0.17, 0.5), (0.05, 0.72)),
                 ((0.05, 0.72), (0.0, 0.9)), ((0.2, 0.3), (0.36, 0.42)),
                 ((0.2, 0.3), (0.06, 0.35))):
        cv2.line(img, P(*a), P(*b), color, lw, cv2.LINE_AA)
    cv2.rectangle(img, P(0.45, 0.0), P(0.7, 0.92), color, max(2, lw // 2))
    font = cv2.FONT_HERSHEY_DUPLEX
    thick = max(1, s // 25)
    (tw, th), base = cv2.getTextSize("EXIT", font, 1.0, thick)
    scale = min(0.8 * W / tw, 0.2 * H / th)
    (tw, th), base = cv2.getTextSize("EXIT", font, scale, thick)
    cv2.putText(img, "EXIT", ((W - tw) // 2, H - max(2, int(0.06 * H))), font, scale, color,
                thick, cv2.LINE_AA)


def sign_image(sign: Sign, *, px_per_m: float = 600.0) -> np.ndarray:
    """The pictogram of ``sign.kind`` as ``(H, W, 4)`` uint8 RGBA.

    Examples
    --------
    >>> sign_image(Sign(0, 1.0, kind="arrow-up"), px_per_m=100).shape
    (30, 30, 4)
    """
    if sign.kind not in SIGN_KINDS:
        raise WorkbenchError(f"unknown sign kind {sign.kind!r}; expected one of {SIGN_KINDS}")
    W = max(8, int(round(sign.width_m * px_per_m)))
    H = max(8, int(round(sign.height_m * px_per_m)))
    img = _canvas(W, H, sign.color)
    fg = sign.symbol_color
    cv2.rectangle(img, (0, 0), (W - 1, H - 1), _shade(sign.color, 0.7), max(1, min(W, H) // 40))
    kind = sign.kind
    if kind.startswith("arrow-"):
        _arrow(img, kind, fg)
    elif kind in ("restroom-men", "restroom-women"):
        s = int(0.8 * min(W, H))
        _person(img, W // 2, (H - s) // 2, s, fg, dress=kind == "restroom-women")
    elif kind == "accessible":
        _wheelchair(img, fg)
    else:
        _exit(img, fg)
    return _rgba(img)


def light_panel_image(*, px: int = 32) -> np.ndarray:
    """A ceiling light panel (bright diffuser with a grey rim), ``(px, px, 4)`` uint8 RGBA."""
    img = _canvas(px, px, (255, 255, 250))
    cv2.rectangle(img, (0, 0), (px - 1, px - 1), (170, 170, 170), max(1, px // 16))
    return _rgba(img)
