"""Synthetic data sets rendered from random floor plans, mirroring the thesis data.

Presets (:data:`PRESETS`):

``corridor``
    Michigan-Indoor-Corridor-like walks: sequences of ``frames_per_sequence``
    consecutive frames of a camera 0.47 m above the floor, level, walking along a
    random corridor (``step_m`` metres per frame, slight sway), ground truth on every
    frame. Sample ``i`` is frame ``i % frames_per_sequence`` of sequence
    ``i // frames_per_sequence``; the plan and walk are seeded by ``(seed, sequence)``.
``rooms``
    Hedau-like box rooms with furniture clutter; random camera height, yaw, pitch,
    roll and focal length; the box layout is exact.
``doors``
    Door scenes in corridors and rooms, the camera aimed at one door. ``visibility``
    = ``full`` (the aimed door is fully visible; other doors that are partial are
    marked ``ignore``), ``partial`` (the aimed door is truncated by the border, or in
    40 % of the scenes occluded by a box placed in front of it) or ``any``.
``plates-signs``
    Text plates and signs in corridors, the camera aimed at one of them; with
    ``crop=250`` each sample is a 250 x 250 crop around the aimed object (like the
    thesis's text and sign images), rendered exactly by shifting the principal point
    (``crop=0``: the whole frame). ``aim`` chooses what the camera is aimed at:
    ``any`` (the default) one of the plan's plates and signs, each equally likely,
    so that signs, fewer than plates on most walls, are aimed at in about one scene
    in five; ``balanced`` a sign or a plate with equal chance, then one of them (a
    training collection that gives both classes as many scenes); ``text`` or
    ``sign`` only that class (the other when the plan has none).

Classes: ``door``, ``text`` (plates), ``sign``. Every sample ``i`` depends only on
``(seed, i)`` (and the options), not on ``n``. ``ds.annotation(i)`` computes the
ground truth without shading (several times faster than the image) and leaves the
dense ``fields`` / ``label_map`` out of the layout (polygons only); ``ds[i]`` returns
the full sample, dense maps included, and ``ds.extras(i)`` has ``depth``,
``wall_id``, ``instance_id`` and ``faces``.

With a render-cache folder set (:mod:`workbench.datasets.render_cache`: its
``set_directory`` or the ``WORKBENCH_RENDER_CACHE`` environment variable), each
sample is rendered once and read back from disk afterwards, by this and by every
other process: the image, the annotation and, when ``ds[i]`` or ``ds.extras(i)``
asks for them, the dense maps. Cached samples equal rendered ones exactly.

Examples
--------
>>> ds = load("rooms", n=2, seed=0, width=64, height=48)
>>> len(ds), ds[0].image.shape, ds.annotation(0).layout is not None
(2, (48, 64, 3), True)
"""

from __future__ import annotations

import difflib
import math
import threading
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from workbench.annotation import Annotation, Box, Sample
from workbench.datasets import render_cache
from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError
from workbench.scene._generators import look_at_yaw, random_corridor, random_room
from workbench.scene.camera import MICHIGAN_HEIGHT_M, Camera
from workbench.scene.plan import Clutter, FloorPlan, TextPlate
from workbench.scene.render import Renderer, Rendering, RenderOptions, check_camera

__all__ = ["PRESETS", "CLASSES", "PRESET_OPTIONS", "SynthDataset", "load"]

PRESETS = ("corridor", "rooms", "doors", "plates-signs")
CLASSES = ("door", "text", "sign")
#: Options of each preset with their defaults (``realism`` applies to all).
PRESET_OPTIONS: dict[str, dict[str, Any]] = {
    "corridor": {"frames_per_sequence": 10, "step_m": 0.3, "hfov_deg": 60.0},
    "rooms": {"max_clutter": 5},
    "doors": {"visibility": "any"},
    "plates-signs": {"crop": 0, "aim": "any"},
}
_COMMON = {"realism": "full"}
_VISIBILITY = ("full", "partial", "any")
_AIMS = ("any", "balanced", "text", "sign")
_TRIES = 25
_OCCLUDER_PROB = 0.4


def _suggest(name: str, known) -> str:
    close = difflib.get_close_matches(str(name), list(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Spec strings give options as text; convert to the default's type."""
    try:
        if isinstance(default, bool):
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if isinstance(default, int):
            f = float(value)
            if f != int(f):
                raise ValueError(value)
            return int(f)
        if isinstance(default, float):
            return float(value)
    except (TypeError, ValueError) as e:
        raise WorkbenchError(f"synthetic option {key}={value!r} must be a "
                             f"{type(default).__name__}") from e
    return str(value)


@dataclass
class _Scene:
    plan: FloorPlan
    camera: Camera
    scene_key: tuple
    appearance_seed: int
    frame_seed: int
    tags: list[str]
    extra: dict[str, Any] = field(default_factory=dict)
    ignore_partial: bool = False


class SynthDataset(Dataset):
    """A lazily rendered synthetic data set (see the module notes); build with :func:`load`.

    Attributes
    ----------
    preset : str
    n, seed, width, height : int
    options : dict
        The preset's options after defaults and type conversion.
    """

    def __init__(self, preset: str, *, n: int, seed: int = 0, width: int = 640,
                 height: int = 480, **options: Any) -> None:
        if preset not in PRESETS:
            raise WorkbenchError(f"unknown synthetic preset {preset!r}; expected one of "
                                 f"{PRESETS}{_suggest(preset, PRESETS)}")
        for key, v, lo in (("n", n, 1), ("width", width, 8), ("height", height, 8)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise WorkbenchError(f"`{key}` must be an integer >= {lo}, got {v!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise WorkbenchError(f"`seed` must be a non-negative integer, got {seed!r}")
        known = {**_COMMON, **PRESET_OPTIONS[preset]}
        opts = dict(known)
        for key, value in options.items():
            if key not in known:
                raise WorkbenchError(f"unknown option {key!r} for synthetic preset {preset!r}; "
                                     f"options are {sorted(known)}{_suggest(key, known)}")
            opts[key] = _coerce(key, value, known[key])
        if opts["realism"] not in ("fast", "full"):
            raise WorkbenchError(f"option realism must be 'fast' or 'full', got "
                                 f"{opts['realism']!r}")
        if preset == "doors" and opts["visibility"] not in _VISIBILITY:
            vis = opts["visibility"]
            raise WorkbenchError(f"option visibility must be one of {_VISIBILITY}, got "
                                 f"{vis!r}{_suggest(vis, _VISIBILITY)}")
        if preset == "plates-signs" and opts["crop"] != 0 and not 16 <= opts["crop"] <= min(
                width, height):
            raise WorkbenchError(f"option crop must be 0 (whole frame) or between 16 and "
                                 f"{min(width, height)} pixels, got {opts['crop']}")
        if preset == "plates-signs" and opts["aim"] not in _AIMS:
            aim = opts["aim"]
            raise WorkbenchError(f"option aim must be one of {_AIMS}, got "
                                 f"{aim!r}{_suggest(aim, _AIMS)}")
        if preset == "corridor" and (opts["frames_per_sequence"] < 1 or opts["step_m"] < 0):
            raise WorkbenchError("options frames_per_sequence must be >= 1 and step_m >= 0")
        self.preset, self.n, self.seed = preset, int(n), int(seed)
        self.width, self.height = int(width), int(height)
        self.options = opts
        query = "&".join(f"{k}={v}" for k, v in opts.items() if v != known[k])
        self.name = f"synth:{preset}?n={n}&seed={seed}" + (f"&{query}" if query else "")
        self._render_opts = RenderOptions(realism=opts["realism"])
        # every sample depends on these and its index only (not on n): the render-cache
        # identity (tests/datasets/test_render_cache.py checks n for every preset)
        self._identity = {"dataset": "synth", "preset": preset, "seed": self.seed,
                          "width": self.width, "height": self.height, "options": opts,
                          "render": asdict(self._render_opts)}
        crop = opts.get("crop", 0)
        self._shape = (crop, crop) if crop else (self.height, self.width)
        self._scenes: OrderedDict[int, _Scene] = OrderedDict()
        self._renderers: OrderedDict[tuple, Renderer] = OrderedDict()
        self._renders: OrderedDict[int, Rendering] = OrderedDict()
        self._plans: OrderedDict[tuple, FloorPlan] = OrderedDict()
        # training reads samples from several threads: cache updates are atomic, and a
        # rendering is shaded only by the renderer that cast it (see _full)
        self._lock = threading.Lock()

    def _keep(self, cache: OrderedDict, key: Any, value: Any, size: int) -> None:
        """Store ``value`` in a small LRU ``cache``, dropping the oldest beyond ``size``."""
        with self._lock:
            cache[key] = value
            while len(cache) > size:
                cache.popitem(last=False)

    # ------------------------------------------------------------ Dataset API
    def __len__(self) -> int:
        return self.n

    def _check(self, index: int) -> int:
        if not -self.n <= index < self.n:
            raise IndexError(f"sample index {index} out of range for {self.n} samples")
        return index % self.n

    def annotation(self, index: int) -> Annotation:
        i = self._check(index)
        r = self._renders.get(i)
        if r is not None:
            return self._annotation(i, r, dense=False)
        key = self._key(i)
        if key is not None and (a := render_cache.load_annotation(key)) is not None:
            return a
        r = self._render(i, shade=False)
        self._keep(self._renders, i, r, 4)
        a = self._annotation(i, r, dense=False)
        if key is not None:
            render_cache.save_annotation(key, a)
        return a

    def image(self, index: int) -> np.ndarray:
        i = self._check(index)
        r = self._renders.get(i)
        if r is not None and r.image is not None:
            return r.image
        key = self._key(i)
        if key is not None and (im := render_cache.load_image(key, self._shape)) is not None:
            return im
        return self._full(i, key=key).image  # type: ignore[return-value]

    def extras(self, index: int) -> dict[str, np.ndarray]:
        i = self._check(index)
        r, key = self._renders.get(i), self._key(i)
        if r is not None and r.image is not None:
            self._store_dense(key, i, r)
            return r.extras()
        if key is not None and (d := render_cache.load_dense(key, self._shape)) is not None:
            return {k: d[k] for k in ("depth", "wall_id", "instance_id", "faces")}
        return self._full(i, key=key, dense=True).extras()

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        i = self._check(index)
        r, key = self._renders.get(i), self._key(i)
        if r is not None and r.image is not None:
            self._store_dense(key, i, r)
        elif key is not None and (sample := self._cached_sample(key)) is not None:
            return sample
        r = self._full(i, key=key, dense=True)
        return Sample(r.image, self._annotation(i, r, dense=True), r.extras())

    @property
    def classes(self) -> list[str]:
        return list(CLASSES)

    # ------------------------------------------------------------ render cache
    def _key(self, i: int) -> str | None:
        """The render-cache key of sample ``i``, or ``None`` when the cache is off."""
        if render_cache.directory() is None:
            return None
        return render_cache.sample_key(self._identity, i)

    def _cached_sample(self, key: str) -> Sample | None:
        """``ds[i]`` from the render cache (all three entries), or ``None``."""
        d = render_cache.load_dense(key, self._shape)
        if d is None:
            return None
        image = render_cache.load_image(key, self._shape)
        a = None if image is None else render_cache.load_annotation(key)
        if a is None:
            return None
        if a.layout is not None:
            a.layout.fields, a.layout.label_map = d["fields"], d["label_map"]
        return Sample(image, a, {k: d[k] for k in ("depth", "wall_id", "instance_id",
                                                   "faces")})

    def _store_dense(self, key: str | None, i: int, r: Rendering) -> None:
        """Write the dense maps of a shaded rendering held in memory, if not on disk yet."""
        paths = None if key is None else render_cache.entry_paths(key)
        if paths is not None and not paths["dense"].exists():
            self._store(key, i, r, image=not paths["image"].exists(), dense=True)

    def _store(self, key: str, i: int, r: Rendering, *, image: bool = True,
               dense: bool = False) -> None:
        """Write a shaded rendering's entries: the image, the annotation if absent, the
        dense maps if asked for."""
        paths = render_cache.entry_paths(key)
        if paths is None:
            return
        if image:
            render_cache.save_image(key, r.image)  # type: ignore[arg-type]
        if not paths["annotation"].exists():
            render_cache.save_annotation(key, self._annotation(i, r, dense=False))
        if dense:
            render_cache.save_dense(key, {"fields": r.layout.fields,
                                          "label_map": r.layout.label_map, **r.extras()})

    # ------------------------------------------------------------ rendering
    def _full(self, i: int, *, key: str | None = None, dense: bool = False) -> Rendering:
        """The shaded rendering of sample ``i``; a new one is written to the render cache
        under ``key`` (dense maps too when ``dense``)."""
        r = self._renders.get(i)
        if r is None or r.image is None:
            sc = self._scene(i)
            renderer = self._renderer(sc)
            hits = getattr(r, "_hits", None)
            if hits is not None and hits[0] is renderer:  # ground truth cast: only shade it
                r = renderer.shade(r, rng=sc.frame_seed)
            else:  # nothing cast yet, or by a renderer the 2-entry cache has since dropped
                r = renderer.render(sc.camera, rng=sc.frame_seed, shade=True)
            self._keep(self._renders, i, r, 4)
            if key is not None:
                self._store(key, i, r, dense=dense)
        return r

    def _renderer(self, sc: _Scene) -> Renderer:
        key = (*sc.scene_key, sc.appearance_seed)
        r = self._renderers.get(key)
        if r is None:
            r = Renderer(sc.plan, rng=sc.appearance_seed, options=self._render_opts)
            self._keep(self._renderers, key, r, 2)
        return r

    def _render(self, i: int, *, shade: bool) -> Rendering:
        sc = self._scene(i)
        return self._renderer(sc).render(sc.camera, rng=sc.frame_seed, shade=shade)

    def _annotation(self, i: int, r: Rendering, *, dense: bool) -> Annotation:
        sc = self._scene(i)
        a = r.annotation(f"{self.preset}_{i:06d}.jpg", dense=dense, tags=sc.tags,
                         extra={**sc.extra, "preset": self.preset, "seed": self.seed,
                                "index": i, "camera": _camera_dict(sc.camera)})
        if sc.ignore_partial:
            a.boxes = [replace(b, ignore=True) if b.partial else b for b in a.boxes]
        return a

    # ------------------------------------------------------------ scenes
    def _scene(self, i: int) -> _Scene:
        sc = self._scenes.get(i)
        if sc is None:
            sc = getattr(self, "_scene_" + self.preset.replace("-", "_"))(i)
            self._keep(self._scenes, i, sc, 256)
        return sc

    def _plan(self, key: tuple, make) -> FloorPlan:
        p = self._plans.get(key)
        if p is None:
            p = make()
            self._keep(self._plans, key, p, 4)
        return p

    def _scene_corridor(self, i: int) -> _Scene:
        fps = self.options["frames_per_sequence"]
        seq, frame = divmod(i, fps)
        rng = np.random.default_rng([self.seed, seq])
        plan = random_corridor(rng)
        L, Wd = plan.walls[0].length_m, plan.walls[1].length_m
        step = self.options["step_m"]
        walk = step * (fps - 1)
        east = rng.random() < 0.5
        start = float(rng.uniform(0.6, max(0.6, L - 0.6 - walk)))
        y0 = float(rng.uniform(0.35, 0.65)) * Wd
        sway_amp = float(rng.uniform(0.0, 0.15)) * Wd
        sway_ph = float(rng.uniform(0, 2 * math.pi))
        yaw_amp = math.radians(float(rng.uniform(0, 6)))
        seeds = rng.integers(2**63, size=2)
        s = start + min(frame * step, max(L - 1.2, 0.0))
        x = s if east else L - s
        phase = sway_ph + 0.6 * frame
        y = float(np.clip(y0 + sway_amp * math.sin(phase), 0.3, Wd - 0.3))
        yaw = (0.0 if east else math.pi) + yaw_amp * math.sin(phase + 1.0)
        cam = Camera.from_fov(self.width, self.height, self.options["hfov_deg"],
                              position=(x, y, MICHIGAN_HEIGHT_M), yaw=yaw)
        frng = np.random.default_rng([self.seed, seq, frame])
        return _Scene(plan, cam, ("corridor", seq), int(seeds[0]), int(frng.integers(2**63)),
                      ["synthetic", "corridor"], {"sequence": seq, "frame": frame})

    def _scene_rooms(self, i: int) -> _Scene:
        rng = np.random.default_rng([self.seed, i])
        plan = random_room(rng, max_clutter=self.options["max_clutter"])
        W, D = plan.walls[0].length_m, plan.walls[1].length_m
        cam = None
        for _ in range(_TRIES):
            wall = int(rng.integers(4))
            inward = [math.pi / 2, math.pi, -math.pi / 2, 0.0][wall]
            back = float(rng.uniform(0.25, 0.9))
            along = float(rng.uniform(0.25, 0.75))
            x, y = [(along * W, back), (W - back, along * D), (along * W, D - back),
                    (back, along * D)][wall]
            z = float(rng.uniform(1.0, min(1.8, plan.ceiling_height_m - 0.3)))
            cam = Camera.from_fov(self.width, self.height, float(rng.uniform(50, 75)),
                                  position=(x, y, z),
                                  yaw=inward + math.radians(float(rng.uniform(-35, 35))),
                                  pitch=math.radians(float(rng.uniform(-15, 5))),
                                  roll=math.radians(float(rng.uniform(-2, 2))))
            try:
                check_camera(plan, cam)
                break
            except WorkbenchError:
                cam = None
        if cam is None:  # every try stood inside furniture: drop the furniture
            plan.clutter = []
        seeds = rng.integers(2**63, size=2)
        return _Scene(plan, cam if cam is not None else _room_centre_camera(plan, self),
                      ("rooms", i), int(seeds[0]), int(seeds[1]), ["synthetic", "room"])

    def _aimed(self, i: int, kind: str, accept) -> _Scene:
        """A scene with the camera aimed at one door / plate / sign; ``accept(box)``
        decides whether the aimed object's box is as requested."""
        rng = np.random.default_rng([self.seed, i])
        want_corridor = kind != "door" or rng.random() < 0.6
        for _attempt in range(3):
            plan = random_corridor(rng) if want_corridor else random_room(
                rng, n_doors=(1, 3), plate_prob=0.5)
            targets = plan.doors if kind == "door" else plan.plates + plan.signs
            if targets:
                break
        if not targets:  # a plan without the object kind: hang a plate on wall 0
            plan.plates.append(TextPlate(0, plan.walls[0].length_m / 2, "Room 1"))
            targets = plan.plates
        partial = accept is _want_partial
        aim_at = None
        if partial and kind == "door" and rng.random() < _OCCLUDER_PROB:
            # a furniture box in front of one door, so that it is occluded, not only cut;
            # the door is shut, since its leaf could not swing open through the box
            k = int(rng.integers(len(targets)))
            plan.doors[k] = aim_at = replace(plan.doors[k], state="closed")
            plan.clutter.append(_occluder(plan, aim_at, rng))
        seeds = rng.integers(2**63, size=2)
        renderer = Renderer(plan, rng=int(seeds[0]), options=self._render_opts)
        best = None
        aim = self.options.get("aim", "any")
        for _try in range(_TRIES):
            t = aim_at if aim_at is not None else _pick_target(plan, targets, aim, rng)
            cam = _aim(plan, t, rng, self.width, self.height, kind,
                       partial=partial and aim_at is None)
            if cam is None:
                continue
            out = renderer.render(cam, shade=False, layout=False)
            label = "door" if kind == "door" else ("text" if hasattr(t, "text") else "sign")
            idx = (plan.doors if label == "door" else plan.plates if label == "text"
                   else plan.signs).index(t)
            box = next((b for b in out.boxes if b.label == label and b.extra["index"] == idx),
                       None)
            if box is None:
                continue
            best = (cam, box)
            if accept(box):
                break
        if best is None:
            cam = _room_centre_camera(plan, self)
            box = None
        else:
            cam, box = best
        tags = ["synthetic", "corridor" if want_corridor else "room"]
        extra: dict[str, Any] = {}
        if box is not None:
            extra["target"] = {"label": box.label, "index": box.extra["index"],
                               "visible_fraction": box.visible_fraction,
                               "partial": box.partial, "accepted": bool(accept(box))}
        crop = self.options.get("crop", 0)
        if crop:  # around the aimed object, or the image centre if none was found
            centre = Box(cam.width / 2 - 1, cam.height / 2 - 1, 2, 2, "none")
            cam = _crop_camera(cam, box if box is not None else centre, crop, rng)
        self._keep(self._renderers, ("aimed", i, int(seeds[0])), renderer, 2)
        return _Scene(plan, cam, ("aimed", i), int(seeds[0]), int(seeds[1]), tags, extra,
                      ignore_partial=self.options.get("visibility") == "full")

    def _scene_doors(self, i: int) -> _Scene:
        vis = self.options["visibility"]
        accept = {"full": _want_full, "partial": _want_partial, "any": _want_any}[vis]
        return self._aimed(i, "door", accept)

    def _scene_plates_signs(self, i: int) -> _Scene:
        return self._aimed(i, "plate-sign", _want_full)


def _pick_target(plan: FloorPlan, targets: list, aim: str, rng: np.random.Generator):
    """One of ``targets`` for the camera to aim at (see the ``aim`` option).

    ``any`` draws uniformly from all targets (one draw, as the preset always did, so
    its scenes do not change); ``balanced`` first draws the class, plates or signs
    with equal chance, then one object of it; ``text`` / ``sign`` draw from that
    class. A class the plan does not have falls back to all targets.
    """
    if aim == "any" or not plan.signs or not plan.plates:
        return targets[int(rng.integers(len(targets)))]
    if aim == "balanced":
        aim = "sign" if rng.random() < 0.5 else "text"
    pool = plan.signs if aim == "sign" else plan.plates
    return pool[int(rng.integers(len(pool)))]


def _want_full(box) -> bool:
    return not box.partial


def _want_partial(box) -> bool:
    return box.partial and box.visible_fraction > 0.2


def _want_any(box) -> bool:
    return True


def _occluder(plan: FloorPlan, door, rng: np.random.Generator) -> Clutter:
    """A box standing 0.5-1.0 m in front of ``door``, shifted sideways by up to 0.4 m."""
    w = plan.walls[door.wall]
    s = 1 if door.side >= 0 else -1
    c = (w.point_at(door.offset_m) + s * w.normal * float(rng.uniform(0.5, 1.0))
         + w.direction * float(rng.uniform(-0.4, 0.4)))
    yaw = math.atan2(w.direction[1], w.direction[0])
    size = (float(rng.uniform(0.4, 0.9)), float(rng.uniform(0.35, 0.6)),
            float(rng.uniform(0.8, 1.5)))
    mat, color = [("wood", (120, 85, 55)), ("metal", (150, 155, 160)),
                  ("paint", (60, 60, 65)), ("carpet", (80, 90, 120))][int(rng.integers(4))]
    return Clutter((float(c[0]), float(c[1])), size, yaw, material=mat, color=color)


def _camera_dict(cam: Camera) -> dict[str, Any]:
    return {"position": [round(v, 4) for v in cam.position], "yaw": round(cam.yaw, 5),
            "pitch": round(cam.pitch, 5), "roll": round(cam.roll, 5), "fx": cam.fx,
            "fy": cam.fy, "cx": cam.cx, "cy": cam.cy}


def _room_centre_camera(plan: FloorPlan, ds: SynthDataset) -> Camera:
    """A level camera at the centre of the first room (a last resort)."""
    if plan.rooms:
        poly = np.asarray(plan.rooms[0].polygon, float)
        (xmin, ymin), (xmax, ymax) = poly.min(axis=0), poly.max(axis=0)
    else:
        xmin, ymin, xmax, ymax = plan.bounds()
    return Camera.from_fov(ds.width, ds.height, 60.0,
                           position=((xmin + xmax) / 2, (ymin + ymax) / 2,
                                     min(1.4, plan.ceiling_height_m / 2)))


def _aim(plan: FloorPlan, item, rng: np.random.Generator, width: int, height: int, kind: str,
         *, partial: bool) -> Camera | None:
    """A camera in the room in front of ``item`` (door, plate or sign), aimed at it."""
    w = plan.walls[item.wall]
    s = 1 if item.side >= 0 else -1
    n_s = s * w.normal
    c = w.point_at(item.offset_m)
    is_door = kind == "door"
    zc = item.height_m / 2 if is_door else item.elevation_m
    # the free space in front of the wall: the room polygon containing a point just in front
    probe = c + 0.05 * n_s
    box = None
    for r in plan.rooms:
        poly = np.asarray(r.polygon, float)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        if np.all(probe >= lo - 1e-9) and np.all(probe <= hi + 1e-9):
            box = (lo, hi)
            break
    if box is None:
        xmin, ymin, xmax, ymax = plan.bounds()
        box = (np.array([xmin, ymin]), np.array([xmax, ymax]))
    lo, hi = box[0] + 0.3, box[1] - 0.3
    if np.any(hi <= lo):
        return None
    size = item.width_m
    dist = float(rng.uniform(1.5, 6.0) if is_door else rng.uniform(0.8, 3.5) * max(size, 0.2)
                 / 0.3)
    angle = math.radians(float(rng.uniform(-60, 60)))
    along = -s * w.direction  # viewer's right
    p = c + dist * (math.cos(angle) * n_s + math.sin(angle) * along)
    p = np.clip(p, lo, hi)
    if float((p - c) @ n_s) < 0.3:
        return None
    z = float(rng.uniform(1.0, 1.7)) if rng.random() < 0.7 else MICHIGAN_HEIGHT_M
    z = min(z, plan.ceiling_height_m - 0.2)
    yaw = look_at_yaw(p, c)
    horiz = float(np.hypot(*(c - p)))
    pitch = math.atan2(zc - z, horiz)
    hfov = float(rng.uniform(50, 70))
    jitter = math.radians(hfov) * (float(rng.uniform(0.3, 0.6)) * (1 if rng.random() < 0.5
                                                                  else -1) if partial
                                   else float(rng.uniform(-0.12, 0.12)))
    cam = Camera.from_fov(width, height, hfov, position=(float(p[0]), float(p[1]), z),
                          yaw=yaw + jitter, pitch=pitch * float(rng.uniform(0.5, 1.0)),
                          roll=math.radians(float(rng.uniform(-2, 2))))
    try:
        check_camera(plan, cam)
    except WorkbenchError:
        return None
    return cam


def _crop_camera(cam: Camera, box, crop: int, rng: np.random.Generator) -> Camera:
    """A ``crop x crop`` camera looking at a window around ``box`` of ``cam``'s image."""
    cx_box = box.x + box.w / 2 + float(rng.uniform(-0.2, 0.2)) * max(crop - box.w, 0)
    cy_box = box.y + box.h / 2 + float(rng.uniform(-0.2, 0.2)) * max(crop - box.h, 0)
    x0 = int(round(np.clip(cx_box - crop / 2, 0, cam.width - crop)))
    y0 = int(round(np.clip(cy_box - crop / 2, 0, cam.height - crop)))
    return Camera(crop, crop, cam.fx, cam.fy, cam.cx - x0, cam.cy - y0, position=cam.position,
                  yaw=cam.yaw, pitch=cam.pitch, roll=cam.roll)


def load(preset: str, *, n: int, seed: int = 0, width: int = 640, height: int = 480,
         **options: Any) -> SynthDataset:
    """A synthetic data set of ``n`` samples of ``preset`` (see the module notes).

    Parameters
    ----------
    preset : str
        One of :data:`PRESETS`.
    n : int
        Number of samples (>= 1).
    seed : int
        Sample ``i`` is rendered from an RNG seeded by ``(seed, i)``.
    width, height : int
        Image size, pixels (the frame size before a ``crop``).
    **options
        Preset options (:data:`PRESET_OPTIONS`) and ``realism`` (``fast`` / ``full``);
        strings are converted (for spec strings such as ``synth:doors?visibility=full``).

    Returns
    -------
    SynthDataset

    Raises
    ------
    WorkbenchError
        For an unknown preset or option, or a bad value.
    """
    return SynthDataset(preset, n=n, seed=seed, width=width, height=height, **options)
