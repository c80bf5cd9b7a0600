"""Render a floor plan through a pinhole camera, with exact ground truth.

:func:`render` (or :class:`Renderer`, which keeps the plan's geometry and textures for
many frames, e.g. the simulated robot camera) returns a :class:`Rendering`: the RGB
image and, computed from the same ray casting,

* ``faces`` -- per-pixel surface labels with the codes of
  :data:`~workbench.annotation.FACE_CODES` following Hedau's box convention: floor,
  ceiling, clutter = ``object``, and each wall ``left`` / ``middle`` / ``right`` by its
  orientation relative to the camera: a wall whose camera-side normal points back
  at the camera (within 45 degrees of the reversed optical axis, in the floor plane)
  is ``middle``; otherwise a wall whose normal points to the camera's right is
  ``left`` (it stands on the left of the view) and one whose normal points left is
  ``right``. Doors, plates and signs take the label of their wall; an ajar or open
  door leaf is ``object``.
* ``depth`` -- camera-frame ``z`` in metres (float32, 0 where no surface).
* ``wall_id`` -- index into ``plan.walls`` (-1 elsewhere); decorations on a wall count
  as the wall.
* ``instance_id`` -- ``INSTANCE_BASE[kind] + index`` for doors, plates, signs, clutter
  and light panels; 0 for walls, floor and ceiling.
* ``layout`` -- the *empty-room* box layout (Hedau's ``fields`` / ``gtPolyg``): the five
  faces of a box as if there were no clutter, doors or openings, as polygons clipped
  to the image, a face map, and the box corners. The box is the room the camera is
  in: the smallest :class:`~workbench.scene.plan.Room` of the plan whose polygon
  contains the camera, taken as its bounding rectangle in the plan's Manhattan frame
  (exact for box rooms; for a corridor room it is the corridor segment); without
  rooms, the bounding rectangle of the plan. ``room_type`` is its LSUN type
  (:func:`lsun_room_type`).
* ``boxes`` -- one :class:`~workbench.annotation.Box` per door (``door``), text plate
  (``text``) and sign (``sign``) seen by at least ``min_visible_px`` pixels (a door's
  pixels are those of its frame and, ajar or open, of its leaves): the
  projection of the full object clipped to the image, with ``visible_fraction`` =
  (unoccluded / all pixels of the object inside the image, from the instance and
  depth buffers) x (share of the object's surface inside the viewing frustum), and
  ``partial`` when that is below 0.99 or the object is truncated by the border.

References
----------
.. [1] V. Hedau, D. Hoiem, D. Forsyth, "Recovering the Spatial Layout of Cluttered
   Rooms", ICCV 2009 (box layout, face labels).
.. [2] P. Dollar, C. Wojek, B. Schiele, P. Perona, "Pedestrian Detection: An
   Evaluation of the State of the Art", PAMI 2012 (full vs visible extent).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from workbench.annotation import FACE_CODES, Annotation, Box, LayoutAnnotation, Sample
from workbench.errors import WorkbenchError
from workbench.scene import _kernels as K
from workbench.scene.camera import Camera
from workbench.scene.plan import FloorPlan
from workbench.scene.textures import (
    FRAME_M,
    door_image,
    light_panel_image,
    material_texture,
    plate_image,
    sign_image,
)

__all__ = [
    "REALISM",
    "INSTANCE_BASE",
    "BOX_CLASSES",
    "RenderOptions",
    "Rendering",
    "Renderer",
    "render",
    "manhattan_frame",
    "wall_face",
    "check_camera",
    "lsun_room_type",
    "LSUN_TYPES",
]

#: Realism levels: ``fast`` (textures and lights) and ``full`` (plus exposure and
#: white-balance variation, vignetting, blur, sensor noise and JPEG artefacts).
REALISM = ("fast", "full")
#: Instance-id offsets per object kind (``instance_id = base + index``).
INSTANCE_BASE = {"door": 100000, "plate": 200000, "sign": 300000, "clutter": 400000,
                 "light": 500000}
#: Box class of each decoration kind.
BOX_CLASSES = {"door": "door", "plate": "text", "sign": "sign"}
_NEAR_M = 0.01
_DECAL_OFFSET_M = {"door": 0.003, "leaf": 0.006, "plate": 0.004, "sign": 0.004}
_LEAF_ANGLE_DEG = {"ajar": 25.0, "open": 85.0}


@dataclass(frozen=True)
class RenderOptions:
    """Rendering options (units in the names; ranges are sampled per frame).

    Attributes
    ----------
    realism : str
        ``fast`` or ``full`` (:data:`REALISM`).
    ambient : float
        Ambient light level (1 = the texture's colour).
    light_intensity : float
        Intensity of each ceiling light panel.
    light_spacing_m : float
        Grid spacing of ceiling light panels in each room, metres.
    light_falloff_m : float
        Distance at which a light's contribution halves (soft inverse square), metres.
    lightmap_res_m : float
        Grid spacing of the per-surface light maps (irradiance from all lights,
        computed once per plan and interpolated bilinearly), metres.
    exposure_range, gamma_range : (float, float)
        Exposure gain and gamma variation (``full``).
    white_balance_jitter : float
        Maximum relative per-channel gain change (``full``).
    vignetting_range : (float, float)
        Brightness loss at the image corners (``full``).
    blur_sigma_px_range : (float, float)
        Gaussian blur sigma, pixels (``full``).
    noise_sigma_range : (float, float)
        Sensor noise standard deviation, grey levels of 255 (``full``).
    jpeg_quality_range : (int, int)
        JPEG quality of the compression round trip (``full``).
    min_visible_px : int
        Fewest visible pixels for a door, plate or sign to get a box.
    texture_size : int
        Texels per side of the material textures.
    door_px_per_m, decal_px_per_m : float
        Texel density of door and plate/sign images.
    background : (int, int, int)
        RGB where a ray meets no surface.
    """

    realism: str = "full"
    ambient: float = 0.6
    light_intensity: float = 0.3
    light_spacing_m: float = 3.0
    light_falloff_m: float = 2.0
    lightmap_res_m: float = 0.2
    exposure_range: tuple[float, float] = (0.75, 1.3)
    gamma_range: tuple[float, float] = (0.85, 1.15)
    white_balance_jitter: float = 0.06
    vignetting_range: tuple[float, float] = (0.0, 0.35)
    blur_sigma_px_range: tuple[float, float] = (0.3, 1.1)
    noise_sigma_range: tuple[float, float] = (1.0, 5.0)
    jpeg_quality_range: tuple[int, int] = (55, 95)
    min_visible_px: int = 30
    texture_size: int = 256
    door_px_per_m: float = 200.0
    decal_px_per_m: float = 600.0
    background: tuple[int, int, int] = (40, 40, 45)

    def __post_init__(self) -> None:
        if self.realism not in REALISM:
            raise WorkbenchError(f"`realism` must be one of {REALISM}, got {self.realism!r}")
        if self.min_visible_px < 1:
            raise WorkbenchError(f"`min_visible_px` must be >= 1, got {self.min_visible_px}")
        if min(self.light_spacing_m, self.light_falloff_m, self.lightmap_res_m) <= 0:
            raise WorkbenchError("`light_spacing_m`, `light_falloff_m` and `lightmap_res_m` "
                                 "must be > 0 metres")


@dataclass
class Rendering:
    """An image of a plan with its exact ground truth (see the module notes).

    Attributes
    ----------
    image : (H, W, 3) uint8 ndarray or None
        RGB; ``None`` when rendered with ``shade=False`` (ground truth only).
    faces : (H, W) uint8 ndarray
        Visible surface labels, :data:`~workbench.annotation.FACE_CODES` (0 = none).
    depth : (H, W) float32 ndarray
        Camera-frame ``z``, metres; 0 where no surface.
    wall_id, instance_id : (H, W) int32 ndarray
        Wall index (-1 = none) and object instance code (0 = none).
    layout : LayoutAnnotation
        Empty-room box layout, with ``fields``, ``label_map`` (= ``faces``), ``vp``
        and ``focal``.
    boxes : list of Box
        Doors, text plates and signs with visibility.
    camera : Camera
    """

    image: np.ndarray | None
    faces: np.ndarray
    depth: np.ndarray
    wall_id: np.ndarray
    instance_id: np.ndarray
    layout: LayoutAnnotation
    boxes: list[Box]
    camera: Camera

    def annotation(self, file_name: str = "render.png", *, dense: bool = True,
                   tags: list[str] | None = None, extra: dict | None = None) -> Annotation:
        """The :class:`~workbench.annotation.Annotation`; ``dense=False`` leaves the
        ``fields`` / ``label_map`` arrays out of the layout (polygons only)."""
        lay = self.layout
        if not dense:
            lay = LayoutAnnotation(polygons=dict(lay.polygons), corners=lay.corners,
                                   room_type=lay.room_type, vp=lay.vp, focal=lay.focal)
        return Annotation(file_name, self.camera.width, self.camera.height,
                          boxes=list(self.boxes), layout=lay, tags=list(tags or []),
                          extra=dict(extra or {}))

    def extras(self) -> dict[str, np.ndarray]:
        """Dense ground truth for :attr:`Sample.extras`."""
        return {"depth": self.depth, "wall_id": self.wall_id, "instance_id": self.instance_id,
                "faces": self.faces}

    def to_sample(self, file_name: str = "render.png", **kw) -> Sample:
        """A :class:`~workbench.annotation.Sample` (requires a shaded rendering)."""
        if self.image is None:
            raise WorkbenchError("this rendering has no image (rendered with shade=False); "
                                 "render again with shade=True")
        return Sample(self.image, self.annotation(file_name, **kw), self.extras())


# ---------------------------------------------------------------------------- geometry
def manhattan_frame(plan: FloorPlan) -> np.ndarray:
    """The plan's two horizontal Manhattan directions, ``(2, 2)`` unit rows.

    The dominant wall angle ``theta0`` is the length-weighted circular mean of
    ``4 theta`` over the walls, divided by 4 (walls at 90 degrees agree).

    Examples
    --------
    >>> (manhattan_frame(FloorPlan.box_room(4.0, 3.0)).round(6) + 0.0).tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    """
    if not plan.walls:
        return np.eye(2)
    ang = np.array([math.atan2(w.b[1] - w.a[1], w.b[0] - w.a[0]) for w in plan.walls])
    ln = np.array([w.length_m for w in plan.walls])
    th = 0.25 * math.atan2(float(np.sum(ln * np.sin(4 * ang))),
                           float(np.sum(ln * np.cos(4 * ang))))
    return np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])


def wall_face(a: np.ndarray, b: np.ndarray, camera: Camera) -> str:
    """Hedau face name (``left``, ``middle`` or ``right``) of the wall ``a -> b`` (floor
    points, metres) as seen by ``camera`` (rule in the module notes).

    Examples
    --------
    >>> cam = Camera.from_fov(64, 48, 60.0, position=(0.0, 0.0, 1.0))  # looks along +x
    >>> [wall_face(np.array(a), np.array(b), cam)
    ...  for a, b in [((3, -2), (3, 2)), ((-1, 1), (5, 1)), ((-1, -1), (5, -1))]]
    ['middle', 'left', 'right']
    """
    d = np.asarray(b, float) - np.asarray(a, float)
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
    c = np.asarray(camera.position[:2], float)
    if float(n @ (c - np.asarray(a, float))) < 0:
        n = -n
    f = np.array([math.cos(camera.yaw), math.sin(camera.yaw)])
    r = np.array([math.sin(camera.yaw), -math.cos(camera.yaw)])
    if float(-n @ f) >= math.cos(math.pi / 4):
        return "middle"
    return "left" if float(n @ r) > 0 else "right"


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = float(np.clip((p - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
    return float(np.hypot(*(p - a - t * d)))


def check_camera(plan: FloorPlan, camera: Camera) -> None:
    """Raise :class:`WorkbenchError` if the camera is outside floor-to-ceiling height,
    inside a wall's thickness or inside a clutter box."""
    x, y, z = camera.position
    if not 0.0 < z < plan.ceiling_height_m:
        raise WorkbenchError(f"camera height z={z:.3f} m is not between the floor (0) and the "
                             f"ceiling ({plan.ceiling_height_m} m); move the camera")
    p = np.array([x, y])
    for a, b, i in plan.solid_segments():
        w = plan.walls[i]
        if z < w.height_m and _point_segment_distance(p, a, b) < w.thickness_m / 2:
            raise WorkbenchError(f"camera at ({x:.2f}, {y:.2f}) m is inside wall {i} (within "
                                 f"{w.thickness_m / 2:.3f} m of it); move the camera")
    for j, c in enumerate(plan.clutter):
        ca, sa = math.cos(c.yaw_rad), math.sin(c.yaw_rad)
        dx, dy = x - c.center[0], y - c.center[1]
        lx, ly = ca * dx + sa * dy, -sa * dx + ca * dy
        if abs(lx) < c.size_m[0] / 2 and abs(ly) < c.size_m[1] / 2 and z < c.size_m[2]:
            raise WorkbenchError(f"camera at ({x:.2f}, {y:.2f}, {z:.2f}) m is inside clutter "
                                 f"box {j}; move the camera")


class _Quads:
    """Growing lists of quads and their attributes, frozen into arrays by ``arrays``."""

    def __init__(self) -> None:
        self.rows: list[dict] = []

    def add(self, o, e1, e2, *, tex: int, rep=(1.0, 1.0), toff=(0.0, 0.0), wrap=False,
            alpha=False, tint=(1.0, 1.0, 1.0), emissive=0.0, face=0, wall=-1,
            face_wall=-1, inst=0) -> None:
        self.rows.append(dict(o=o, e1=e1, e2=e2, tex=tex, rep=rep, toff=toff, wrap=wrap,
                              alpha=alpha, tint=tint, emissive=emissive, face=face, wall=wall,
                              face_wall=face_wall, inst=inst))

    def arrays(self) -> dict[str, np.ndarray]:
        rows = self.rows
        f8 = np.float64
        out = {k: np.array([r[k] for r in rows], f8).reshape(len(rows), -1)
               for k in ("o", "e1", "e2", "rep", "toff", "tint")}
        out["tint"] = out["tint"].astype(np.float32)
        for k, dt in (("tex", np.int64), ("wrap", np.bool_), ("alpha", np.bool_),
                      ("face", np.int64), ("wall", np.int32), ("face_wall", np.int64),
                      ("inst", np.int32)):
            out[k] = np.array([r[k] for r in rows], dt)
        out["emissive"] = np.array([r["emissive"] for r in rows], np.float32)
        n = np.cross(out["e1"], out["e2"])
        out["nrm"] = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        return out


class _Atlas:
    """Textures packed in one ``(N, 4)`` uint8 array; texel value x ``scale`` is the
    colour factor (1/255 for images, 1/128 for material patterns up to 2)."""

    def __init__(self) -> None:
        self.images: list[np.ndarray] = []
        self.scales: list[float] = []

    def add(self, rgba: np.ndarray, scale: float = 1.0 / 255.0) -> int:
        if rgba.shape[2] == 3:
            out = np.empty((*rgba.shape[:2], 4), np.uint8)
            out[..., :3] = rgba
            out[..., 3] = 255
            rgba = out
        self.images.append(np.ascontiguousarray(rgba, np.uint8))
        self.scales.append(scale)
        return len(self.images) - 1

    def add_pattern(self, rgb: np.ndarray) -> int:
        """A multiplicative float pattern in [0, 2)."""
        return self.add(np.clip(rgb * 128.0 + 0.5, 0, 255).astype(np.uint8), 1.0 / 128.0)

    def arrays(self) -> tuple[np.ndarray, ...]:
        h = np.array([im.shape[0] for im in self.images], np.int64)
        w = np.array([im.shape[1] for im in self.images], np.int64)
        sizes = h * w
        off = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        atlas = np.empty((int(sizes.sum()), 4), np.uint8)
        for im, o, n in zip(self.images, off, sizes):
            atlas[o:o + n] = im.reshape(-1, 4)
        return off, w, h, np.array(self.scales, np.float32), atlas


def _v3(xy, z: float = 0.0) -> tuple[float, float, float]:
    return (float(xy[0]), float(xy[1]), float(z))


def _tint(color) -> tuple[float, float, float]:
    return tuple(float(c) / 255.0 for c in color)  # type: ignore[return-value]


_TEXTURE_VARIANTS = 16


@functools.lru_cache(maxsize=128)
def _material_variant(name: str, variant: int, size: int):
    """One of ``_TEXTURE_VARIANTS`` deterministic patterns per material (cached: building
    a texture costs more than rendering a frame)."""
    return material_texture(name, np.random.default_rng([variant, len(name), size]), size=size)


# ---------------------------------------------------------------------------- renderer
class Renderer:
    """A plan's geometry and textures, ready to render many frames.

    Parameters
    ----------
    plan : FloorPlan
    rng : int, Generator or None
        Seeds the procedural textures and the appearance of doors.
    options : RenderOptions, optional
    realism : str, optional
        Shortcut overriding ``options.realism``.

    Notes
    -----
    The geometry is built from ``plan`` once; after changing the plan, build a new
    renderer.

    Examples
    --------
    >>> r = Renderer(FloorPlan.box_room(8.0, 6.0), rng=0, realism="fast")
    >>> out = r.render(Camera.from_fov(64, 48, 60.0, position=(4.0, 3.0, 1.3)), rng=0)
    >>> out.image.shape, int(out.faces[-1, 32]), int(out.faces[0, 32])   # floor, ceiling
    ((48, 64, 3), 1, 5)
    """

    def __init__(self, plan: FloorPlan, *, rng: int | np.random.Generator | None = None,
                 options: RenderOptions | None = None, realism: str | None = None) -> None:
        if not isinstance(plan, FloorPlan):
            raise WorkbenchError(f"`plan` must be a FloorPlan, got {type(plan).__name__}")
        plan.validate()
        opts = options or RenderOptions()
        if realism is not None:
            opts = replace(opts, realism=realism)
        self.plan = plan
        self.options = opts
        rng = np.random.default_rng(rng)
        self._build(rng)

    # ------------------------------------------------------------ scene construction
    def _build(self, rng: np.random.Generator) -> None:
        plan, opts = self.plan, self.options
        atlas, quads = _Atlas(), _Quads()
        tex_rng = np.random.default_rng(rng.integers(2**63))
        materials: dict[str, tuple[int, float]] = {}

        def material(name: str) -> tuple[int, float]:
            if name not in materials:
                variant = int(tex_rng.integers(_TEXTURE_VARIANTS))
                t = _material_variant(name, variant, opts.texture_size)
                materials[name] = (atlas.add_pattern(t.rgb), t.tile_m)
            return materials[name]

        xmin, ymin, xmax, ymax = plan.bounds()
        m = 1.0
        hc = plan.ceiling_height_m
        ext = (xmax - xmin + 2 * m, ymax - ymin + 2 * m)
        k, tile = material(plan.floor_material)
        quads.add(_v3((xmin - m, ymin - m)), (ext[0], 0.0, 0.0), (0.0, ext[1], 0.0), tex=k,
                  rep=(ext[0] / tile, ext[1] / tile), wrap=True, tint=_tint(plan.floor_color),
                  face=FACE_CODES["floor"])
        k, tile = material(plan.ceiling_material)
        quads.add(_v3((xmin - m, ymin - m), hc), (ext[0], 0.0, 0.0), (0.0, ext[1], 0.0),
                  tex=k, rep=(ext[0] / tile, ext[1] / tile), wrap=True,
                  tint=_tint(plan.ceiling_color), face=FACE_CODES["ceiling"])

        # walls: full-height solid pieces and lintels over openings / open doors
        for a, b, i in plan.solid_segments():
            w = plan.walls[i]
            k, tile = material(w.material)
            s0 = float(np.hypot(*(a - np.asarray(w.a))))
            ln = float(np.hypot(*(b - a)))
            quads.add(_v3(a), _v3(b - a), (0.0, 0.0, w.height_m), tex=k,
                      rep=(ln / tile, w.height_m / tile), toff=(s0 / tile, 0.0), wrap=True,
                      tint=_tint(w.color), wall=i, face_wall=i)
        gaps = [(o.wall, o.offset_m, o.width_m, o.height_m) for o in plan.openings]
        gaps += [(d.wall, d.offset_m, d.width_m, d.height_m + FRAME_M) for d in plan.doors
                 if d.state != "closed"]
        for wi, off, width, h in gaps:
            w = plan.walls[wi]
            if h >= w.height_m:
                continue
            s0 = max(off - width / 2, 0.0)
            s1 = min(off + width / 2, w.length_m)
            k, tile = material(w.material)
            a = w.point_at(s0)
            quads.add(_v3(a, h), _v3(w.point_at(s1) - a), (0.0, 0.0, w.height_m - h), tex=k,
                      rep=((s1 - s0) / tile, (w.height_m - h) / tile),
                      toff=(s0 / tile, h / tile), wrap=True, tint=_tint(w.color), wall=wi,
                      face_wall=wi)

        # clutter boxes
        for j, c in enumerate(plan.clutter):
            k, tile = material(c.material)
            ca, sa = math.cos(c.yaw_rad), math.sin(c.yaw_rad)
            a1, a2 = np.array([ca, sa]), np.array([-sa, ca])
            sx, sy, sz = c.size_m
            ctr = np.asarray(c.center, float)
            cs = [ctr + a1 * px * sx / 2 + a2 * py * sy / 2
                  for px, py in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            code = INSTANCE_BASE["clutter"] + j
            tint = _tint(c.color)
            for q in range(4):
                e = cs[(q + 1) % 4] - cs[q]
                ln = float(np.hypot(*e))
                quads.add(_v3(cs[q]), _v3(e), (0.0, 0.0, sz), tex=k, rep=(ln / tile, sz / tile),
                          wrap=True, tint=tint, face=FACE_CODES["object"], inst=code)
            quads.add(_v3(cs[0], sz), _v3(cs[1] - cs[0]), _v3(cs[3] - cs[0]), tex=k,
                      rep=(sx / tile, sy / tile), wrap=True,
                      tint=tuple(min(1.0, 1.08 * t) for t in tint),
                      face=FACE_CODES["object"], inst=code)

        # decorations: doors (frame + leaf), plates, signs, in front of their wall
        items: list[dict] = []
        deco_rng = np.random.default_rng(rng.integers(2**63))
        for j, d in enumerate(plan.doors):
            w = plan.walls[d.wall]
            s = 1 if d.side >= 0 else -1
            n_s = s * w.normal
            r_v = -s * w.direction
            code = INSTANCE_BASE["door"] + j
            rgba, (lx0, ly0, lx1, ly1) = door_image(d, deco_rng, px_per_m=opts.door_px_per_m)
            full_w = d.width_m + 2 * FRAME_M
            full_h = d.height_m + FRAME_M
            c = w.point_at(d.offset_m)
            o = c - r_v * full_w / 2 + n_s * _DECAL_OFFSET_M["door"]
            quad = (_v3(o), _v3(r_v * full_w), (0.0, 0.0, full_h))
            if d.state == "closed":
                quads.add(*quad, tex=atlas.add(rgba), face_wall=d.wall, wall=d.wall, inst=code)
            else:
                frame = rgba.copy()
                frame[ly0:ly1, lx0:lx1, 3] = 0
                quads.add(*quad, tex=atlas.add(frame), alpha=True, face_wall=d.wall,
                          wall=d.wall, inst=code)
                th = math.radians(_LEAF_ANGLE_DEG[d.state])
                leaves = ([("left", lx0, (lx0 + lx1) // 2), ("right", (lx0 + lx1) // 2, lx1)]
                          if d.style == "double" else
                          [("left" if d.handle_side == "right" else "right", lx0, lx1)])
                lw = d.width_m / len(leaves)
                leaf_quads = []
                for hinge, px0, px1 in leaves:
                    img = np.ascontiguousarray(rgba[ly0:ly1, px0:px1])
                    t = atlas.add(img)
                    if hinge == "left":
                        hp = c - r_v * d.width_m / 2
                        dirn = math.cos(th) * r_v + math.sin(th) * n_s
                        o_l, e1 = hp, dirn * lw
                    else:
                        hp = c + r_v * d.width_m / 2
                        dirn = -math.cos(th) * r_v + math.sin(th) * n_s
                        o_l, e1 = hp + dirn * lw, -dirn * lw
                    o_l = o_l + n_s * _DECAL_OFFSET_M["leaf"]
                    quads.add(_v3(o_l), _v3(e1), (0.0, 0.0, d.height_m), tex=t,
                              face=FACE_CODES["object"], inst=code)
                    leaf_quads.append((_v3(o_l), _v3(e1), (0.0, 0.0, d.height_m)))
            # the box of an ajar / open door spans its frame and its leaves (the leaves
            # carry the door's instance id: they are part of the object)
            items.append(dict(kind="door", index=j, code=code, quad=quad,
                              leaves=[] if d.state == "closed" else leaf_quads,
                              extra={"state": d.state, "style": d.style}))
        for kind, seq, make in (("plate", plan.plates, plate_image),
                                ("sign", plan.signs, sign_image)):
            for j, it in enumerate(seq):
                w = plan.walls[it.wall]
                s = 1 if it.side >= 0 else -1
                n_s, r_v = s * w.normal, -s * w.direction
                o = (w.point_at(it.offset_m) - r_v * it.width_m / 2
                     + n_s * _DECAL_OFFSET_M[kind])
                quad = (_v3(o, it.elevation_m - it.height_m / 2), _v3(r_v * it.width_m),
                        (0.0, 0.0, it.height_m))
                code = INSTANCE_BASE[kind] + j
                t = atlas.add(make(it, px_per_m=opts.decal_px_per_m))
                quads.add(*quad, tex=t, face_wall=it.wall, wall=it.wall, inst=code)
                extra = {"text": it.text} if kind == "plate" else {"kind": it.kind}
                items.append(dict(kind=kind, index=j, code=code, quad=quad, extra=extra))

        # ceiling light panels and the point lights they stand for
        lights = []
        light_tex = atlas.add(light_panel_image())
        regions = [np.asarray(r.polygon, float) for r in plan.rooms if len(r.polygon) >= 3]
        if not regions:
            regions = [np.array([(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)])]
        sp = opts.light_spacing_m
        half = 0.3
        for poly in regions:
            lo, hi = poly.min(axis=0), poly.max(axis=0)
            nx = max(1, int(round((hi[0] - lo[0]) / sp)))
            ny = max(1, int(round((hi[1] - lo[1]) / sp)))
            for ix in range(nx):
                for iy in range(ny):
                    px = lo[0] + (ix + 0.5) * (hi[0] - lo[0]) / nx
                    py = lo[1] + (iy + 0.5) * (hi[1] - lo[1]) / ny
                    if cv2.pointPolygonTest(poly.astype(np.float32), (px, py), False) < 0:
                        continue
                    code = INSTANCE_BASE["light"] + len(lights)
                    quads.add((px - half, py - half, hc - 0.005), (2 * half, 0.0, 0.0),
                              (0.0, 2 * half, 0.0), tex=light_tex, emissive=1.25,
                              face=FACE_CODES["ceiling"], inst=code)
                    lights.append((px, py, hc - 0.1, opts.light_intensity))
        self._lights = np.array(lights, np.float64).reshape(-1, 4)
        self._q = q = quads.arrays()
        res = opts.lightmap_res_m
        lm_w = np.maximum(2, np.ceil(np.linalg.norm(q["e1"], axis=1) / res) + 1).astype(np.int64)
        lm_h = np.maximum(2, np.ceil(np.linalg.norm(q["e2"], axis=1) / res) + 1).astype(np.int64)
        lm_off = np.concatenate([[0], np.cumsum(lm_w * lm_h)[:-1]]).astype(np.int64)
        lmap = np.empty((int(np.sum(lm_w * lm_h)), 2), np.float32)
        K.lightmaps(q["o"], q["e1"], q["e2"], q["nrm"], lm_off, lm_w, lm_h, self._lights,
                    opts.ambient, opts.light_falloff_m, lmap)
        self._lm = (lm_off, lm_w, lm_h, lmap)
        self._tex = atlas.arrays()
        self._items = items
        self._regions = regions
        self._frame = manhattan_frame(plan)

    # ------------------------------------------------------------ per frame
    def _face_lut(self, camera: Camera) -> np.ndarray:
        plan = self.plan
        wall_codes = np.array([FACE_CODES[wall_face(np.asarray(w.a), np.asarray(w.b), camera)]
                               for w in plan.walls] + [0], np.uint8)
        q = self._q
        face = np.where(q["face_wall"] >= 0, wall_codes[q["face_wall"]], q["face"])
        return np.append(face, 0).astype(np.uint8)  # index -1 (no hit) -> 0

    def render(self, camera: Camera, *, rng: int | np.random.Generator | None = None,
               shade: bool = True, layout: bool = True) -> Rendering:
        """Render one frame.

        Parameters
        ----------
        camera : Camera
        rng : int, Generator or None
            Seeds the per-frame effects (exposure, noise, blur, JPEG) of ``full``.
        shade : bool
            False computes the ground truth only (``image`` is None), several times
            faster; the ground truth is identical.
        layout : bool
            False skips the empty-room layout (``layout`` has only ``label_map``,
            ``vp`` and ``focal``), e.g. for the robot camera.

        Returns
        -------
        Rendering
        """
        if not isinstance(camera, Camera):
            raise WorkbenchError(f"`camera` must be a Camera, got {type(camera).__name__}")
        check_camera(self.plan, camera)
        H, W = camera.height, camera.width
        R = camera.R
        Rt = np.ascontiguousarray(R.T)
        C = camera.center
        fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
        q = self._q
        off, tw, th, _, atlas = self._tex
        bbox = np.empty((len(q["o"]), 4), np.int64)
        K.quad_bboxes(R, C, fx, fy, cx, cy, W, H, _NEAR_M, q["o"], q["e1"], q["e2"], bbox)
        depth = np.empty((H, W), np.float64)
        prim = np.empty((H, W), np.int64)
        sbuf = np.empty((H, W), np.float64)
        tbuf = np.empty((H, W), np.float64)
        K.raycast(Rt, C, fx, fy, cx, cy, _NEAR_M, q["o"], q["e1"], q["e2"], q["nrm"], bbox,
                  q["alpha"], q["tex"], q["rep"], q["toff"], q["wrap"], off, tw, th, atlas,
                  depth, prim, sbuf, tbuf)
        faces = self._face_lut(camera)[prim]
        wall_id = np.append(q["wall"], -1).astype(np.int32)[prim]
        instance_id = np.append(q["inst"], 0).astype(np.int32)[prim]
        boxes = self._boxes(camera, R, Rt, C, depth, instance_id)
        if layout:
            lay = self._layout(camera, R, Rt, C, faces)
        else:
            lay = LayoutAnnotation(label_map=faces, vp=camera.vanishing_points(
                np.column_stack([np.vstack([[0.0, 0.0], self._frame]), [1.0, 0.0, 0.0]])),
                focal=float(camera.fx))
        image = None
        if shade:
            image = self._shade(camera, Rt, prim, sbuf, tbuf, rng)
        depth32 = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
        out = Rendering(image, faces, depth32, wall_id, instance_id, lay, boxes, camera)
        if not shade:  # keep the hit buffers so that shade() can finish the frame
            out._hits = (self, prim, sbuf, tbuf)  # type: ignore[attr-defined]
        return out

    def shade(self, rendering: Rendering, *,
              rng: int | np.random.Generator | None = None) -> Rendering:
        """Finish a ``shade=False`` rendering of this renderer: the same frame with its
        image, as ``render(camera, rng=rng, shade=True)`` would give, without casting
        the rays again."""
        hits = getattr(rendering, "_hits", None)
        if hits is None or hits[0] is not self:
            raise WorkbenchError("shade() needs a rendering made by this renderer with "
                                 "shade=False; call render(camera, shade=True) instead")
        _, prim, sbuf, tbuf = hits
        cam = rendering.camera
        image = self._shade(cam, np.ascontiguousarray(cam.R.T), prim, sbuf, tbuf, rng)
        return Rendering(image, rendering.faces, rendering.depth, rendering.wall_id,
                         rendering.instance_id, rendering.layout, rendering.boxes, cam)

    # ------------------------------------------------------------ shading
    def _shade(self, camera, Rt, prim, sbuf, tbuf, rng) -> np.ndarray:
        opts, q = self.options, self._q
        off, tw, th, scale, atlas = self._tex
        lm_off, lm_w, lm_h, lmap = self._lm
        rng = np.random.default_rng(rng)
        full = opts.realism == "full"
        gain = float(rng.uniform(*opts.exposure_range)) if full else 1.0
        out = np.empty((camera.height, camera.width, 3), np.float32)
        bg = np.array(opts.background, np.float32) / 255.0
        K.shade(Rt, camera.fx, camera.fy, camera.cx, camera.cy, prim, sbuf, tbuf, q["nrm"],
                q["tex"], q["rep"], q["toff"], q["wrap"], q["tint"], q["emissive"], off, tw, th,
                scale, atlas, lm_off, lm_w, lm_h, lmap, bg, gain, out)
        if not full:
            return (out * 255.0 + 0.5).astype(np.uint8)
        return _camera_effects(out, opts, rng)

    # ------------------------------------------------------------ boxes
    def _boxes(self, camera, R, Rt, C, depth, instance_id) -> list[Box]:
        """One box per item seen by at least ``min_visible_px`` pixels.

        An item's pixels are those of all its quads: a door's frame and, when it is
        ajar or open, its leaves. A leaf swung into the room can be in view while its
        frame is not (the camera beside the doorway): the door is then still an
        object in the image, so it gets its (truncated) box rather than none, which
        would make its leaf a background that a detector is trained and scored on.
        """
        items = self._items
        if not items:
            return []
        # every quad of every item; owner[p] is the item of quad p (frames first)
        quads = [it["quad"] for it in items]
        owner = list(range(len(items)))
        for k, it in enumerate(items):
            for leaf in it.get("leaves", ()):
                quads.append(leaf)
                owner.append(k)
        owner = np.asarray(owner, np.int64)
        o = np.array([q[0] for q in quads], float)
        e1 = np.array([q[1] for q in quads], float)
        e2 = np.array([q[2] for q in quads], float)
        n = np.cross(e1, e2)
        area = np.linalg.norm(n, axis=1)  # of each quad, square metres
        n /= area[:, None]
        W, H = camera.width, camera.height
        bbox = np.empty((len(quads), 4), np.int64)
        K.quad_bboxes(R, C, camera.fx, camera.fy, camera.cx, camera.cy, W, H, _NEAR_M, o, e1,
                      e2, bbox)
        code = np.array([items[k]["code"] for k in owner], np.int32)
        counts = np.empty((len(quads), 2), np.int64)
        vis = np.empty((len(quads), 4), np.int64)
        K.visibility(Rt, C, camera.fx, camera.fy, camera.cx, camera.cy, _NEAR_M, o, e1, e2, n,
                     bbox, code, depth, instance_id, 0.01, counts, vis)
        boxes = []
        for k, it in enumerate(items):
            parts = np.nonzero(owner == k)[0]
            # a pixel where a leaf covers its frame counts for both quads, inside and
            # visible alike, so the visible fraction is hardly changed by it
            inside, visible = (int(v) for v in counts[parts].sum(axis=0))
            if visible < self.options.min_visible_px:
                continue
            polys, in_view = [], []
            for p in parts:
                corners = np.array([o[p], o[p] + e1[p], o[p] + e1[p] + e2[p], o[p] + e2[p]])
                poly = _clip_to_rect(_project_clipped(camera, corners)[0], W, H)
                if len(poly) >= 3 and _polygon_area(poly) > 0:
                    polys.append(poly)
                in_view.append(_frustum_fraction(camera, corners))
            if not polys:
                continue
            img_poly = np.concatenate(polys)
            x0, y0 = np.maximum(img_poly.min(axis=0), 0.0)
            x1, y1 = np.minimum(img_poly.max(axis=0), (W, H))
            if x1 - x0 < 1 or y1 - y0 < 1:
                continue
            # share of the object's surface (frame and leaves, by area) inside the view
            frac = float(np.dot(area[parts], in_view) / area[parts].sum())
            truncated = frac < 0.999
            vf = (visible / max(inside, 1)) * frac
            v = vis[parts]
            vx0, vy0 = int(v[:, 0].min()), int(v[:, 1].min())
            vx1, vy1 = int(v[:, 2].max()), int(v[:, 3].max())
            extra = {"instance_id": int(it["code"]), "index": it["index"],
                     "truncated": bool(truncated),
                     "visible_box": [vx0, vy0, vx1 - vx0, vy1 - vy0], **it["extra"]}
            boxes.append(Box(float(x0), float(y0), float(x1 - x0), float(y1 - y0),
                             BOX_CLASSES[it["kind"]], partial=bool(truncated or vf < 0.99),
                             visible_fraction=float(round(vf, 4)), extra=extra))
        return boxes

    # ------------------------------------------------------------ layout
    def _room_box(self, camera: Camera) -> np.ndarray:
        """(4, 2) corners of the camera's room box, counter-clockwise, metres."""
        p = np.asarray(camera.position[:2], float)
        best, best_area = None, np.inf
        for poly in self._regions:
            if cv2.pointPolygonTest(poly.astype(np.float32), (float(p[0]), float(p[1])),
                                    False) >= 0:
                area = abs(_polygon_area(poly))
                if area < best_area:
                    best, best_area = poly, area
        if best is None:
            xmin, ymin, xmax, ymax = self.plan.bounds()
            best = np.array([(xmin, ymin), (xmax, ymax)])
        u = self._frame
        local = best @ u.T
        lo, hi = local.min(axis=0), local.max(axis=0)
        box_local = np.array([(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])])
        return box_local @ u

    def _layout(self, camera, R, Rt, C, faces) -> LayoutAnnotation:
        W, H = camera.width, camera.height
        hc = self.plan.ceiling_height_m
        cs = self._room_box(camera)
        quads, names = [], []
        for i in range(4):
            a, b = cs[i], cs[(i + 1) % 4]
            quads.append((_v3(a), _v3(b - a), (0.0, 0.0, hc)))
            names.append(wall_face(a, b, camera))
        e1 = _v3(cs[1] - cs[0])
        e2 = _v3(cs[3] - cs[0])
        quads.append((_v3(cs[0]), e1, e2))
        names.append("floor")
        quads.append((_v3(cs[0], hc), e1, e2))
        names.append("ceiling")
        o = np.array([qq[0] for qq in quads], float)
        a1 = np.array([qq[1] for qq in quads], float)
        a2 = np.array([qq[2] for qq in quads], float)
        nrm = np.cross(a1, a2)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        P = len(quads)
        bbox = np.empty((P, 4), np.int64)
        K.quad_bboxes(R, C, camera.fx, camera.fy, camera.cx, camera.cy, W, H, _NEAR_M, o, a1,
                      a2, bbox)
        depth = np.empty((H, W), np.float64)
        prim = np.empty((H, W), np.int64)
        sb = np.empty((H, W), np.float64)
        tb = np.empty((H, W), np.float64)
        dummy = np.zeros((1, 4), np.uint8)
        zeros2 = np.zeros((P, 2))
        K.raycast(Rt, C, camera.fx, camera.fy, camera.cx, camera.cy, _NEAR_M, o, a1, a2, nrm,
                  bbox, np.zeros(P, np.bool_), np.zeros(P, np.int64), zeros2, zeros2,
                  np.zeros(P, np.bool_), np.zeros(1, np.int64), np.ones(1, np.int64),
                  np.ones(1, np.int64), dummy, depth, prim, sb, tb)
        lut = np.array([FACE_CODES[nm] for nm in names] + [0], np.uint8)
        fields = lut[prim]
        polygons: dict[str, np.ndarray] = {}
        for (qo, q1, q2), nm in zip(quads, names):
            qo, q1, q2 = np.asarray(qo), np.asarray(q1), np.asarray(q2)
            corners = np.array([qo, qo + q1, qo + q1 + q2, qo + q2])
            poly, _ = _project_clipped(camera, corners)
            poly = _clip_to_rect(poly, W, H)
            if len(poly) >= 3 and _polygon_area(poly) >= 1.0:
                if nm not in polygons or _polygon_area(poly) > _polygon_area(polygons[nm]):
                    polygons[nm] = poly
        box3d = np.array([_v3(c, z) for z in (0.0, hc) for c in cs])
        uv, dep = camera.project(box3d)
        corners = uv[dep > _NEAR_M]
        # vanishing directions: vertical, then the horizontal axis nearest the view direction
        u = self._frame
        fwd = np.array([math.cos(camera.yaw), math.sin(camera.yaw)])
        order = np.argsort(-np.abs(u @ fwd), kind="stable")
        dirs = [np.array([0.0, 0.0, 1.0])]
        for k in order:
            d = u[k] * (1.0 if u[k] @ fwd >= 0 else -1.0)
            dirs.append(np.array([d[0], d[1], 0.0]))
        vp = camera.vanishing_points(np.array(dirs))
        return LayoutAnnotation(polygons=polygons, corners=corners, fields=fields,
                                label_map=faces, room_type=lsun_room_type(polygons, W, H),
                                vp=vp, focal=float(camera.fx))


#: LSUN room-layout types (Zhang et al. 2016's toolkit, ``type(k).region``) by the faces
#: they show; the toolkit's region numbers are Hedau's (1 floor, 2 middle, 3 right, 4 left,
#: 5 ceiling). Mirror images (``left`` for ``right``) have the same type.
LSUN_TYPES: dict[frozenset, int] = {
    frozenset(f): t for t, f in enumerate([
        ("floor", "middle", "right", "left", "ceiling"), ("floor", "middle", "right", "left"),
        ("middle", "right", "left", "ceiling"), ("middle", "right", "ceiling"),
        ("floor", "middle", "right"), ("floor", "middle", "right", "ceiling"),
        ("floor", "middle", "ceiling"), ("middle", "right", "left"), ("middle", "ceiling"),
        ("floor", "middle"), ("middle", "right")])
}


def lsun_room_type(polygons: dict[str, np.ndarray], width: int, height: int, *,
                   min_area_frac: float = 0.002) -> int | None:
    """The LSUN room-layout type (0..10) of a box layout, or None if it has none.

    Faces smaller than ``min_area_frac`` of the image are not counted. With no
    ``middle`` face but both side walls (a view into a corner), the left wall plays
    the middle one, as in LSUN's two-wall types.

    Examples
    --------
    >>> sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]])
    >>> lsun_room_type({"floor": sq, "middle": sq + [0, 10]}, 10, 20)
    9
    >>> lsun_room_type({"middle": sq, "left": sq + [10, 0]}, 20, 10)   # mirror of type 10
    10
    """
    seen = {k for k, p in polygons.items()
            if _polygon_area(p) >= min_area_frac * width * height}
    if "middle" not in seen and {"left", "right"} <= seen:
        seen = (seen - {"left"}) | {"middle"}
    mirror = {"left": "right", "right": "left"}
    for faces in (seen, {mirror.get(f, f) for f in seen}):
        t = LSUN_TYPES.get(frozenset(faces))
        if t is not None:
            return t
    return None


# ---------------------------------------------------------------------------- helpers
def _project_clipped(camera: Camera, corners_world: np.ndarray) -> tuple[np.ndarray, bool]:
    """Project a planar polygon after clipping it to the near plane; also whether any
    part was behind it."""
    pc = camera.to_camera(corners_world)
    out = []
    behind = False
    n = len(pc)
    for k in range(n):
        a, b = pc[k], pc[(k + 1) % n]
        if a[2] >= _NEAR_M:
            out.append(a)
        else:
            behind = True
        if (a[2] >= _NEAR_M) != (b[2] >= _NEAR_M):
            f = (_NEAR_M - a[2]) / (b[2] - a[2])
            out.append(a + f * (b - a))
    if not out:
        return np.zeros((0, 2)), True
    p = np.array(out)
    uv = np.stack([camera.fx * p[:, 0] / p[:, 2] + camera.cx,
                   camera.fy * p[:, 1] / p[:, 2] + camera.cy], axis=1)
    return uv, behind


def _frustum_fraction(camera: Camera, corners_world: np.ndarray) -> float:
    """Share of a planar polygon's surface area (in the world, not in the image) that
    lies inside the camera's viewing frustum (the image borders and the near plane)."""
    pc = camera.to_camera(corners_world)
    W, H = camera.width, camera.height
    # half-spaces a . p >= 0 in camera coordinates
    planes = np.array([[camera.fx, 0.0, camera.cx], [-camera.fx, 0.0, W - camera.cx],
                       [0.0, camera.fy, camera.cy], [0.0, -camera.fy, H - camera.cy]])
    poly = list(pc)
    for a in planes:
        out = []
        for k in range(len(poly)):
            p, q = poly[k], poly[(k + 1) % len(poly)]
            dp, dq = float(a @ p), float(a @ q)
            if dp >= 0:
                out.append(p)
            if (dp >= 0) != (dq >= 0):
                out.append(p + dp / (dp - dq) * (q - p))
        poly = out
        if not poly:
            return 0.0
    out = []
    for k in range(len(poly)):
        p, q = poly[k], poly[(k + 1) % len(poly)]
        if p[2] >= _NEAR_M:
            out.append(p)
        if (p[2] >= _NEAR_M) != (q[2] >= _NEAR_M):
            out.append(p + (_NEAR_M - p[2]) / (q[2] - p[2]) * (q - p))
    if len(out) < 3:
        return 0.0
    return min(1.0, _area3d(np.array(out)) / max(_area3d(pc), 1e-12))


def _area3d(poly: np.ndarray) -> float:
    """Area of a planar polygon ``(N, 3)``."""
    c = np.zeros(3)
    for k in range(len(poly)):
        c += np.cross(poly[k], poly[(k + 1) % len(poly)])
    return float(np.linalg.norm(c)) / 2.0


def _clip_to_rect(poly: np.ndarray, W: float, H: float) -> np.ndarray:
    """Sutherland-Hodgman clipping of a polygon ``(N, 2)`` to ``[0, W] x [0, H]``."""
    pts = [tuple(p) for p in np.asarray(poly, float)]
    for axis, bound, keep_less in ((0, 0.0, False), (0, W, True), (1, 0.0, False),
                                   (1, H, True)):
        if not pts:
            break
        out = []
        for k in range(len(pts)):
            a, b = pts[k], pts[(k + 1) % len(pts)]
            ina = a[axis] <= bound if keep_less else a[axis] >= bound
            inb = b[axis] <= bound if keep_less else b[axis] >= bound
            if ina:
                out.append(a)
            if ina != inb:
                f = (bound - a[axis]) / (b[axis] - a[axis])
                p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
                p[axis] = bound  # exactly on the border, whatever the rounding
                out.append((p[0], p[1]))
        pts = out
    return np.array(pts, float).reshape(-1, 2)


def _polygon_area(poly: np.ndarray) -> float:
    p = np.asarray(poly, float).reshape(-1, 2)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def _camera_effects(img: np.ndarray, opts: RenderOptions, rng: np.random.Generator
                    ) -> np.ndarray:
    """Vignetting, white balance, gamma, blur, sensor noise and JPEG on a float image in
    [0, 1] (the exposure gain is applied while shading); returns uint8 RGB."""
    H, W = img.shape[:2]
    wb = 1.0 + rng.uniform(-opts.white_balance_jitter, opts.white_balance_jitter, 3)
    gamma = rng.uniform(*opts.gamma_range)
    vig = rng.uniform(*opts.vignetting_range)
    blur = rng.uniform(*opts.blur_sigma_px_range)
    noise = rng.uniform(*opts.noise_sigma_range)
    quality = int(rng.integers(opts.jpeg_quality_range[0], opts.jpeg_quality_range[1] + 1))
    yy, xx = np.ogrid[0:H, 0:W]
    r2 = (((xx - W / 2) ** 2) / (W / 2) ** 2 + ((yy - H / 2) ** 2) / (H / 2) ** 2) / 2
    img *= (255.0 * (1.0 - vig * r2)).astype(np.float32)[..., None]
    img8 = np.empty((H, W, 3), np.uint8)
    np.clip(img, 0, 255, out=img)
    img8[:] = img
    # white balance and gamma as one lookup table per channel
    levels = np.arange(256, dtype=np.float64) / 255.0
    lut = np.stack([np.clip(255.0 * (levels * g) ** gamma, 0, 255) for g in wb], axis=1)
    img8 = cv2.LUT(img8, lut.astype(np.uint8).reshape(256, 1, 3))
    if blur > 0.3:
        img8 = cv2.GaussianBlur(img8, (0, 0), blur)
    # signal-dependent Gaussian noise: sigma = noise + 2% of the level (shot-noise-like)
    n = rng.standard_normal((H, W, 3), dtype=np.float32)
    f = img8.astype(np.float32)
    f += n * (np.float32(noise) + np.float32(0.02) * f)
    np.clip(f, 0, 255, out=f)
    img8 = f.astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", img8[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 images
        return img8
    return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])


def render(plan: FloorPlan, camera: Camera, *, rng: int | np.random.Generator | None = None,
           realism: str = "full", options: RenderOptions | None = None,
           shade: bool = True) -> Rendering:
    """Render ``plan`` through ``camera`` with exact ground truth.

    Parameters
    ----------
    plan : FloorPlan
    camera : Camera
        Must stand inside the plan, between floor and ceiling, not in a wall.
    rng : int, Generator or None
        Seeds textures, door appearance and camera effects: the same seed gives the
        same bytes.
    realism : {"fast", "full"}
        ``fast`` skips the camera effects (exposure, blur, noise, JPEG).
    options : RenderOptions, optional
    shade : bool
        False computes only the ground truth.

    Returns
    -------
    Rendering

    Examples
    --------
    >>> plan = FloorPlan.box_room(4.0, 3.0)
    >>> cam = Camera.from_fov(80, 60, 60.0, position=(0.5, 1.5, 1.3))  # facing the east wall
    >>> out = render(plan, cam, rng=0)
    >>> sorted(out.layout.polygons)
    ['ceiling', 'floor', 'left', 'middle', 'right']
    """
    rng = np.random.default_rng(rng)
    scene_seed, frame_seed = (int(s) for s in rng.integers(2**63, size=2))
    r = Renderer(plan, rng=scene_seed, options=options, realism=realism)
    return r.render(camera, rng=frame_seed, shade=shade)

