"""A detector for the robot's own camera: ACF trained on frames rendered at its viewpoint.

The shipped ``workbench.acf`` default model was trained on the synthetic ``doors`` /
``plates-signs`` presets and on real photographs; on the TurtleBot3's 0.18 m high,
level camera its door detections are 0.25 precise and it finds 65 % of the
corridor plates (``python benchmarks/bench_sim_landmarks.py``, see
``docs/slam_navigation.md``). A robot's detector trained for its
environment is the legitimate fix (thesis 6.4.3 trains for the Gazebo world): this
module renders camera frames of the built-in worlds (``corridor-loop``, ``house``)
from random robot poses -- half of them aimed at a door, plate or sign 1.5-4.5 m
away -- with the renderer's exact boxes, and trains
:func:`workbench.acf.train_detector` on them.

The frames use *other texture seeds* than the run loop's camera (which renders with
seed 0), so the model is not tested on the very pixels it was trained on.

Rebuild the shipped model (400 frames; it took 3 min of rendering and 21 min of
training on the shared 2-core machine at load average 20-30)::

    python -m sim2d.sim_detector --out sim2d/models/sim_camera

Boxes a landmark pipeline cannot use are marked ``ignore`` (never negatives, never
positives): narrower or lower than ``min_box_px``, less than 60 % visible, or doors
seen at a grazing angle (width below 0.2 x height).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from workbench.annotation import Annotation
from workbench.datasets.base import ListDataset
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan

__all__ = ["FrameSetOptions", "object_points", "sample_poses", "camera_frames",
           "default_model_path", "SIM_CLASSES"]

#: Classes of the sim-camera model (the renderer's box labels).
SIM_CLASSES = ("door", "text", "sign")

#: Where the shipped sim-camera model lives (``.npz`` + ``.json``).
_MODEL_STEM = Path(__file__).resolve().parent / "models" / "sim_camera"


def default_model_path() -> Path:
    """Path of the shipped sim-camera detector model (``sim2d/models/sim_camera.npz``)."""
    return _MODEL_STEM.with_suffix(".npz")


@dataclass(frozen=True)
class FrameSetOptions:
    """How the training frames are drawn.

    Attributes
    ----------
    aimed_fraction : float
        Share of poses aimed at a door, plate or sign (the rest: random free poses
        with the heading along a corridor axis +- 0.6 rad).
    aim_distance_m : (float, float)
        Distance range of aimed poses from their object, metres.
    aim_jitter_rad : float
        Heading error of aimed poses, radians (uniform +-).
    wall_clearance_m : float
        Poses keep at least this distance from walls and furniture, metres.
    min_box_px : float
        Boxes narrower or lower than this are ``ignore``, pixels.
    min_visible_fraction : float
        Less visible boxes are ``ignore``.
    min_door_aspect : float
        Doors with ``w / h`` below this (seen at a grazing angle) are ``ignore``.
    """

    aimed_fraction: float = 0.6
    aim_distance_m: tuple[float, float] = (1.5, 4.5)
    aim_jitter_rad: float = 0.35
    wall_clearance_m: float = 0.3
    min_box_px: float = 12.0
    min_visible_fraction: float = 0.6
    min_door_aspect: float = 0.2


def object_points(plan: FloorPlan) -> np.ndarray:
    """Floor positions ``(N, 2)`` of the doors, plates and signs, just in front of their wall.

    Positions in metres (world frame), on the side of the wall the object faces.

    Examples
    --------
    >>> from workbench.scene.worlds import house
    >>> object_points(house()).shape
    (20, 2)
    """
    out = []
    for it in [*plan.doors, *plan.plates, *plan.signs]:
        wall = plan.walls[it.wall]
        p0, p1 = np.asarray(wall.a, float), np.asarray(wall.b, float)
        d = (p1 - p0) / max(float(np.hypot(*(p1 - p0))), 1e-9)
        n = np.array([-d[1], d[0]]) * float(it.side)
        out.append(p0 + d * float(it.offset_m) + n * (0.05 + 0.5 * wall.thickness_m))
    return np.asarray(out, dtype=float).reshape(-1, 2)


def sample_poses(plan: FloorPlan, n: int, *, options: FrameSetOptions | None = None,
                 rng: int | np.random.Generator | None = 0) -> np.ndarray:
    """Robot poses ``(n, 3)`` ``(x_m, y_m, yaw_rad)`` in free space of a plan.

    Parameters
    ----------
    plan : FloorPlan
    n : int
        Number of poses.
    options : FrameSetOptions, optional
    rng : seed or Generator

    Examples
    --------
    >>> from workbench.scene.worlds import corridor_loop
    >>> sample_poses(corridor_loop(), 4, rng=1).shape
    (4, 3)
    """
    from sim2d.world import World

    if n < 1:
        raise WorkbenchError(f"sample_poses: `n` must be >= 1, got {n}")
    o = options or FrameSetOptions()
    gen = np.random.default_rng(rng)
    world = World(plan)
    grid = world.ground_truth_grid(resolution_m=0.05)
    from workbench.scene.worlds import SPAWNS

    spawn = SPAWNS.get(plan.name)
    free = _free_mask(grid, o.wall_clearance_m, spawn[:2] if spawn else plan.rooms[0].polygon[0]
                      if plan.rooms else (0.0, 0.0))
    targets = object_points(plan)
    x0, y0, x1, y1 = plan.bounds()
    out: list[tuple[float, float, float]] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 200 * n:
            raise WorkbenchError(f"sample_poses: could not find {n} free poses in plan "
                                 f"{plan.name!r}; lower wall_clearance_m")
        if len(targets) and gen.random() < o.aimed_fraction:
            t = targets[gen.integers(len(targets))]
            a = gen.uniform(-np.pi, np.pi)
            r = gen.uniform(*o.aim_distance_m)
            xy = t - r * np.array([np.cos(a), np.sin(a)])
            yaw = a + gen.uniform(-o.aim_jitter_rad, o.aim_jitter_rad)
        else:
            xy = np.array([gen.uniform(x0, x1), gen.uniform(y0, y1)])
            yaw = 0.5 * np.pi * gen.integers(4) + gen.uniform(-0.6, 0.6)
        if not _is_free(grid, free, xy):
            continue
        out.append((float(xy[0]), float(xy[1]), float(np.angle(np.exp(1j * yaw)))))
    return np.asarray(out)


def _free_mask(grid, clearance_m: float, seed_xy: tuple[float, float]) -> np.ndarray:
    """Cells at least ``clearance_m`` from obstacles, connected to ``seed_xy``."""
    import cv2
    from scipy import ndimage

    occ = grid.occupied
    dist = cv2.distanceTransform((~occ).astype(np.uint8), cv2.DIST_L2, 5) * grid.resolution_m
    free = dist >= clearance_m
    lab, _ = ndimage.label(free)
    r, c = (int(v) for v in grid.world_to_cell(np.asarray(seed_xy, float)))
    if not (0 <= r < free.shape[0] and 0 <= c < free.shape[1]) or lab[r, c] == 0:
        return free
    return lab == lab[r, c]


def _is_free(grid, free: np.ndarray, xy: np.ndarray) -> bool:
    r, c = (int(v) for v in grid.world_to_cell(xy))
    return 0 <= r < free.shape[0] and 0 <= c < free.shape[1] and bool(free[r, c])


def camera_frames(plans: list[FloorPlan], n_per_plan: int, *, texture_seeds: tuple[int, ...] =
                  (11, 12, 13), options: FrameSetOptions | None = None,
                  rng: int | np.random.Generator | None = 0) -> ListDataset:
    """Frames of the TurtleBot3 camera in ``plans`` with their (filtered) boxes.

    Parameters
    ----------
    plans : list of FloorPlan
    n_per_plan : int
        Frames per plan, split over ``texture_seeds`` (a renderer per seed).
    texture_seeds : tuple of int
        Renderer seeds (textures); the run loop's camera uses 0, keep it out.
    options : FrameSetOptions, optional
    rng : seed or Generator

    Returns
    -------
    ListDataset
        In memory; ``(480, 640, 3)`` uint8 RGB images, boxes labelled ``door`` /
        ``text`` / ``sign`` with ``ignore`` set as described in the module notes.
    """
    from sim2d.camera import SimCamera

    o = options or FrameSetOptions()
    gen = np.random.default_rng(rng)
    anns: list[Annotation] = []
    images: list[np.ndarray] = []
    for plan in plans:
        poses = sample_poses(plan, n_per_plan, options=o, rng=gen)
        per = int(np.ceil(n_per_plan / len(texture_seeds)))
        for s, seed in enumerate(texture_seeds):
            cam = SimCamera(plan, rng=seed)
            for k, pose in enumerate(poses[s * per:(s + 1) * per]):
                img = cam.capture(tuple(pose))
                boxes = [_filtered(b, o) for b in cam.last.boxes]
                h, w = img.shape[:2]
                anns.append(Annotation(f"{plan.name}_{seed}_{k:04d}.png", w, h, boxes))
                images.append(img)
    return ListDataset(anns, images, name="sim-camera")


def _filtered(b, o: FrameSetOptions):
    bad = (b.w < o.min_box_px or b.h < o.min_box_px
           or b.visible_fraction < o.min_visible_fraction
           or (b.label == "door" and b.w < o.min_door_aspect * b.h))
    return replace(b, ignore=bool(b.ignore or bad))


def main(argv: list[str] | None = None) -> int:
    """``python -m sim2d.sim_detector --out STEM``: render frames, train, save."""
    import json
    import time

    from workbench.acf import AcfOptions, save_detector, train_detector
    from workbench.scene.worlds import world

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(_MODEL_STEM), help="model path stem (.npz/.json)")
    ap.add_argument("--worlds", default="corridor-loop,house")
    ap.add_argument("--frames", type=int, default=200, help="frames per world")
    ap.add_argument("--n-weak", default="32,128,256", help="weak learners per stage")
    ap.add_argument("--n-neg", type=int, default=2000, help="negatives per stage and model")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    names = [w for w in args.worlds.split(",") if w]
    t0 = time.perf_counter()
    ds = camera_frames([world(w) for w in names], args.frames, rng=args.seed)
    t_render = time.perf_counter() - t0
    n_weak = tuple(int(v) for v in args.n_weak.split(","))
    det = train_detector(ds, classes=list(SIM_CLASSES),
                         options=AcfOptions(n_weak=n_weak, n_neg=args.n_neg),
                         rng=args.seed, progress=False, n_jobs=1)
    det.metadata["training_data"] = [f"sim2d.sim_detector.camera_frames({names}, "
                                     f"{args.frames}, rng={args.seed})"]
    det.metadata["render_seconds"] = round(t_render, 1)
    det.metadata["command"] = ("python -m sim2d.sim_detector --out sim2d/models/sim_camera "
                               f"--worlds {args.worlds} --frames {args.frames} "
                               f"--n-weak {args.n_weak} --n-neg {args.n_neg} --seed {args.seed}")
    save_detector(det, args.out)
    print(json.dumps({"out": args.out, "frames": len(ds), "render_s": round(t_render, 1),
                      "train_s": det.metadata.get("train_seconds")}))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
