"""Occupancy maps as ROS ``map_server`` files: ``NAME.pgm`` + ``NAME.yaml``.

The image is 8-bit greyscale, row 0 at the top (north), so it is the grid
flipped upside down; ``origin`` is the world pose of the lower-left pixel. As
``map_saver`` writes them (trinary mode): occupied 0 (black), free 254 (white),
unknown 205; with ``negate: 0`` a pixel's occupancy is ``(255 - value) / 255``,
compared with ``occupied_thresh`` (0.65) and ``free_thresh`` (0.196).

References
----------
.. [1] ROS wiki, "map_server" (http://wiki.ros.org/map_server), map file format.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from sim2d.slam.grid import OccupancyGrid, logit
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_bytes, atomic_write_text

__all__ = ["save_map", "load_map", "OCCUPIED_THRESH", "FREE_THRESH"]

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


def save_map(grid: OccupancyGrid, path_stem: str | PathLike[str]) -> tuple[Path, Path]:
    """Write ``STEM.pgm`` and ``STEM.yaml``; returns their paths.

    Examples
    --------
    >>> import tempfile
    >>> g = OccupancyGrid.from_occupancy(np.eye(3, dtype=bool), free=~np.eye(3, dtype=bool))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     pgm, yml = save_map(g, Path(d) / "map")
    ...     h = load_map(yml)
    >>> bool((h.occupied() == g.occupied()).all() and (h.free() == g.free()).all())
    True
    """
    stem = Path(path_stem)
    if stem.suffix in (".pgm", ".yaml", ".yml"):
        stem = stem.with_suffix("")
    p = grid.probabilities()
    img = np.full(p.shape, 205, dtype=np.uint8)
    img[p < FREE_THRESH] = 254
    img[p > OCCUPIED_THRESH] = 0
    img = img[::-1]
    h, w = img.shape
    pgm = f"P5\n# CREATOR: scene-workbench sim2d.slam.map_io {grid.resolution_m:.3f} m/pix\n"
    pgm_bytes = pgm.encode() + f"{w} {h}\n255\n".encode() + img.tobytes()
    pgm_path = stem.with_name(stem.name + ".pgm")
    yaml_path = stem.with_name(stem.name + ".yaml")
    atomic_write_bytes(pgm_path, pgm_bytes)
    meta = (
        f"image: {pgm_path.name}\n"
        f"resolution: {grid.resolution_m:.6f}\n"
        f"origin: [{grid.origin_xy[0]:.6f}, {grid.origin_xy[1]:.6f}, 0.000000]\n"
        "negate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\n"
        f"free_thresh: {FREE_THRESH}\n"
    )
    atomic_write_text(yaml_path, meta)
    return pgm_path, yaml_path


def load_map(path: str | PathLike[str]) -> OccupancyGrid:
    """Read a map_server ``.yaml`` (and the image it names) into a fixed grid.

    Cells above ``occupied_thresh`` become occupied, below ``free_thresh`` free,
    the rest unknown. A map's yaw in ``origin`` must be 0 (rotated maps are not
    supported).
    """
    path = Path(path)
    if path.suffix == ".pgm":
        path = path.with_suffix(".yaml")
    if not path.is_file():
        raise WorkbenchError("map file not found; pass the .yaml written by save_map "
                             "or map_saver", path=path)
    try:
        meta = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise WorkbenchError(f"not valid YAML ({e}); fix or re-save the map", path=path) from e
    need = ("image", "resolution", "origin")
    if not isinstance(meta, dict) or any(k not in meta for k in need):
        raise WorkbenchError(f"map yaml must have keys {need}", path=path)
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3):
        raise WorkbenchError(f"`origin` must be [x, y, yaw], got {origin!r}", path=path)
    if abs(float(origin[2])) > 1e-9:
        raise WorkbenchError("rotated maps (origin yaw != 0) are not supported", path=path)
    image_path = Path(meta["image"])
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    try:
        with Image.open(image_path) as im:
            img = np.asarray(im.convert("L"), dtype=np.float64)
    except (OSError, ValueError) as e:
        raise WorkbenchError(f"cannot read map image {image_path.name} ({e})", path=path) from e
    occ_p = img / 255.0 if int(meta.get("negate", 0)) else (255.0 - img) / 255.0
    occ_p = occ_p[::-1]
    occ_t = float(meta.get("occupied_thresh", OCCUPIED_THRESH))
    free_t = float(meta.get("free_thresh", FREE_THRESH))
    res = float(meta["resolution"])
    if not res > 0:
        raise WorkbenchError(f"`resolution` must be > 0, got {res}", path=path)
    g = OccupancyGrid(resolution_m=res, origin_xy=(float(origin[0]), float(origin[1])),
                      shape=occ_p.shape, growable=False)
    g.log_odds[occ_p < free_t] = logit(g.sensor_model.p_min)
    g.log_odds[occ_p > occ_t] = logit(g.sensor_model.p_max)
    g.version = 1
    return g
