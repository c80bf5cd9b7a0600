"""The meshcat 3D view of the simulated world: walls, robot, LIDAR, map, path, landmarks.

Every drawing command goes first to an in-process scene tree (:class:`SceneRecorder`,
the same tree meshcat's server keeps), so a self-contained static HTML page of the
scene can be written at any time **without a server** -- for the notebook under
nbval, for a browser that cannot reach the server's port, and for the docs. With
``server=True`` the commands are also forwarded to a live meshcat server that this
module starts itself, bound to 127.0.0.1 only (meshcat-python 0.3.2 would listen
on every interface), and terminates in :meth:`Overlay.close` (meshcat's own
``Visualizer.close`` is broken in 0.3.2).

Frames: meshcat is z-up, so the world frame of :mod:`workbench.scene.plan` is used
as is (metres, x east, y north, z up).
"""

from __future__ import annotations

import base64
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import meshcat
import meshcat.geometry as g
import numpy as np
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from sim2d.scan import LaserScan
from sim2d.world import door_leaves
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_text
from workbench.scene.plan import FloorPlan

__all__ = ["SceneRecorder", "Overlay", "start_loopback_server"]

_VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
_COMMANDS = ("set_transform", "set_object", "delete", "set_property", "set_animation")
LIDAR_HEIGHT_M = 0.17


def _hex(rgb: Sequence[int]) -> int:
    r, gg, b = (int(v) for v in rgb[:3])
    return (r << 16) | (gg << 8) | b


def _pose_matrix(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = [x, y, z]
    return m


class SceneRecorder:
    """A stand-in for meshcat's ``ViewerWindow`` that keeps the scene tree in process.

    Parameters
    ----------
    forward : object, optional
        A live ``meshcat.visualizer.ViewerWindow``; every command is sent to it too.
    """

    def __init__(self, forward: object | None = None) -> None:
        self.tree = SceneTree()
        self.forward = forward
        self.web_url = getattr(forward, "web_url", None)

    def send(self, command: object) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        if kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        if self.forward is not None:
            self.forward.send(command)

    def get_scene(self) -> str:
        """The scene as one self-contained HTML page (meshcat's viewer inlined)."""
        cmds = []
        for node in walk(self.tree):
            for blob in ([node.object] + list(node.properties)
                         + [node.transform, node.animation]):
                if blob is not None:
                    b64 = base64.b64encode(blob).decode("ascii")
                    cmds.append(
                        f'fetch("data:application/octet-binary;base64,{b64}")'
                        ".then(r => r.arrayBuffer())"
                        ".then(b => viewer.handle_command_bytearray(new Uint8Array(b)));")
        js = _VIEWER_JS.read_text(encoding="utf-8")
        return ("<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>MeshCat</title>"
                "<style>body{margin:0}#meshcat-pane{width:100vw;height:100vh;"
                "overflow:hidden}</style></head><body><div id=\"meshcat-pane\"></div>\n"
                f"<script>{js}</script>\n<script>\nvar viewer = new MeshCat.Viewer("
                "document.getElementById(\"meshcat-pane\"));\n" + "\n".join(cmds)
                + "\n</script></body></html>\n")


def start_loopback_server(*, timeout_s: float = 20.0) -> tuple[subprocess.Popen, str, str]:
    """Start a meshcat server listening on 127.0.0.1 only.

    Returns
    -------
    process : subprocess.Popen
        Terminate it when done (:meth:`Overlay.close` does).
    zmq_url, web_url : str
    """
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-u", "-m", "sim2d._meshcat_server"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    urls: dict[str, str] = {}
    import threading

    def read() -> None:
        assert proc.stdout is not None
        while len(urls) < 2:
            line = proc.stdout.readline().decode("utf-8").strip()
            if not line:
                return
            if "=" in line:
                k, v = line.split("=", 1)
                urls[k] = v

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout_s)
    if len(urls) < 2:
        proc.kill()
        proc.wait()
        raise WorkbenchError("the meshcat server did not start; check that meshcat, "
                             "tornado and pyzmq are installed")
    return proc, urls["zmq_url"], urls["web_url"]


class Overlay:
    """A meshcat scene of a floor plan and a robot, with a static HTML export.

    Parameters
    ----------
    plan : FloorPlan
        The world; its walls are extruded, doors, plates, signs and furniture drawn.
    server : bool
        Also start a live meshcat server on 127.0.0.1 (default False: record only).

    Examples
    --------
    >>> from workbench.scene.plan import FloorPlan
    >>> ov = Overlay(FloorPlan.box_room(3.0, 2.0))
    >>> ov.set_robot((1.0, 1.0, 0.0))
    >>> html = ov.static_html()
    >>> html.startswith("<!DOCTYPE html>") and "handle_command_bytearray" in html
    True
    >>> ov.close()
    """

    def __init__(self, plan: FloorPlan, *, server: bool = False,
                 wall_opacity: float = 0.55) -> None:
        if not isinstance(plan, FloorPlan):
            raise WorkbenchError(f"Overlay: plan must be a FloorPlan, got {type(plan).__name__}")
        self.plan = plan
        self.wall_opacity = float(wall_opacity)
        self._proc: subprocess.Popen | None = None
        live = None
        if server:
            from meshcat.visualizer import ViewerWindow

            self._proc, zmq_url, web_url = start_loopback_server()
            live = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
        self.recorder = SceneRecorder(live)
        self.vis = meshcat.Visualizer(window=self.recorder)
        self.draw_world()
        x0, y0, x1, y1 = plan.bounds()
        self.set_camera(((x0 + x1) / 2, (y0 + y1) / 2), distance_m=1.1 * max(x1 - x0, y1 - y0))

    def set_camera(self, target_xy: Sequence[float], *, distance_m: float = 10.0,
                   elevation_deg: float = 55.0) -> None:
        """Centre ``target_xy`` in the view, seen from the south ``distance_m`` away.

        meshcat's orbit controls always look at the origin, so the scene (everything
        under ``/meshcat``) is shifted to put ``target_xy`` there.
        """
        self.vis.set_transform(_pose_matrix(-float(target_xy[0]), -float(target_xy[1]), 0.0))
        e = np.deg2rad(elevation_deg)
        # the camera's "rotated" frame is y-up: (x, y, z) there is (x, -z, y) in the world
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [0.0, float(distance_m * np.sin(e)), float(distance_m * np.cos(e))])

    @property
    def url(self) -> str | None:
        """The live viewer's URL (``http://127.0.0.1:PORT/static/``), or None."""
        return self.recorder.web_url

    # ------------------------------------------------------------------ world
    def draw_world(self) -> None:
        """Walls (extruded solid segments), doors, plates, signs, furniture and floor."""
        plan = self.plan
        w = self.vis["world"]
        x0, y0, x1, y1 = plan.bounds()
        floor = w["floor"]
        floor.set_object(g.Box([x1 - x0, y1 - y0, 0.01]),
                         g.MeshLambertMaterial(color=_hex(plan.floor_color)))
        floor.set_transform(_pose_matrix((x0 + x1) / 2, (y0 + y1) / 2, 0.0, -0.005))
        for k, (a, b, wi) in enumerate(plan.solid_segments()):
            wall = plan.walls[wi]
            d = np.subtract(b, a)
            length = float(np.hypot(*d))
            node = w["walls"][str(k)]
            node.set_object(g.Box([length, wall.thickness_m, wall.height_m]),
                            g.MeshLambertMaterial(color=_hex(wall.color),
                                                  opacity=self.wall_opacity))
            c = (np.asarray(a) + np.asarray(b)) / 2
            node.set_transform(_pose_matrix(c[0], c[1], float(np.arctan2(d[1], d[0])),
                                            wall.height_m / 2))
        for k, door in enumerate(plan.doors):
            if door.state == "closed":
                self._wall_item(w["doors"][str(k)], door.wall, door.offset_m, door.width_m,
                                door.height_m, door.height_m / 2, door.side, door.color,
                                depth=0.04)
                continue
            # an open leaf: the same segment the renderer draws and the physics collides
            leaves = [lf for lf in door_leaves(plan)]
            for m, (a, b) in enumerate(self._leaves_of(k, leaves)):
                d = b - a
                c = (a + b) / 2
                node = w["doors"][str(k)][str(m)]
                node.set_object(g.Box([float(np.hypot(*d)), 0.04, door.height_m]),
                                g.MeshLambertMaterial(color=_hex(door.color)))
                node.set_transform(_pose_matrix(c[0], c[1], float(np.arctan2(d[1], d[0])),
                                                door.height_m / 2))
        for k, p in enumerate(plan.plates):
            self._wall_item(w["plates"][str(k)], p.wall, p.offset_m, p.width_m, p.height_m,
                            p.elevation_m, p.side, p.color, depth=0.02)
        for k, s in enumerate(plan.signs):
            self._wall_item(w["signs"][str(k)], s.wall, s.offset_m, s.width_m, s.height_m,
                            s.elevation_m, s.side, s.color, depth=0.02)
        for k, c in enumerate(plan.clutter):
            node = w["clutter"][str(k)]
            node.set_object(g.Box(list(c.size_m)), g.MeshLambertMaterial(color=_hex(c.color)))
            node.set_transform(_pose_matrix(c.center[0], c.center[1], c.yaw_rad,
                                            c.size_m[2] / 2))

    def _leaves_of(self, k: int, leaves: list) -> list:
        """The leaves of door ``k`` among :func:`door_leaves` (which skips closed doors)."""
        i = 0
        for j, d in enumerate(self.plan.doors):
            if d.state == "closed":
                continue
            n = 2 if d.style == "double" else 1
            if j == k:
                return leaves[i:i + n]
            i += n
        return []

    def _wall_item(self, node: meshcat.Visualizer, wall: int, offset: float, width: float,
                   height: float, elevation: float, side: int, color: Sequence[int], *,
                   depth: float) -> None:
        wl = self.plan.walls[wall]
        p = wl.point_at(offset) + side * wl.normal * (wl.thickness_m / 2 + depth / 2 + 0.005)
        d = wl.direction
        node.set_object(g.Box([width, depth, height]), g.MeshLambertMaterial(color=_hex(color)))
        node.set_transform(_pose_matrix(p[0], p[1], float(np.arctan2(d[1], d[0])), elevation))

    # ------------------------------------------------------------------ dynamic
    def set_robot(self, pose: Sequence[float], *, name: str = "robot",
                  color: int = 0x303030) -> None:
        """Draw the Burger (a 0.105 m radius, 0.19 m tall cylinder) at ``(x, y, yaw)``."""
        node = self.vis[name]
        if name not in self.recorder.tree.get("meshcat", {}):
            body = node["body"]
            body.set_object(g.Cylinder(0.19, 0.105), g.MeshLambertMaterial(color=color))
            rot = np.eye(4)
            rot[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # meshcat cylinders run along y
            rot[2, 3] = 0.095
            body.set_transform(rot)
            nose = node["nose"]
            nose.set_object(g.Box([0.06, 0.04, 0.02]), g.MeshLambertMaterial(color=0xd03030))
            nose.set_transform(_pose_matrix(0.08, 0.0, 0.0, 0.2))
        node.set_transform(_pose_matrix(float(pose[0]), float(pose[1]), float(pose[2])))

    def set_scan(self, pose: Sequence[float], scan: LaserScan) -> None:
        """LIDAR returns as red points, in the world frame, from base pose ``(x, y, yaw)``."""
        pts = scan.points()
        c, s = np.cos(pose[2]), np.sin(pose[2])
        xy = pts @ np.array([[c, s], [-s, c]]) + np.asarray(pose[:2], dtype=float)
        self._points("scan", xy, LIDAR_HEIGHT_M, (1.0, 0.1, 0.1), size=0.04)

    def set_map(self, probabilities: np.ndarray, origin_xy: Sequence[float],
                resolution_m: float, *, frame: Sequence[float] = (0.0, 0.0, 0.0),
                max_free_points: int = 40000) -> None:
        """The occupancy map as points: occupied (p > 0.65) black, free (p < 0.196) white.

        ``frame`` is the pose of the map frame in the world frame.
        """
        p = np.asarray(probabilities)
        for name, mask, z, color in (("occupied", p > 0.65, 0.03, (0.05, 0.05, 0.05)),
                                     ("free", p < 0.196, 0.006, (0.95, 0.95, 0.95))):
            rows, cols = np.nonzero(mask)
            if name == "free" and len(rows) > max_free_points:
                step = int(np.ceil(len(rows) / max_free_points))
                rows, cols = rows[::step], cols[::step]
            xy = np.stack([origin_xy[0] + (cols + 0.5) * resolution_m,
                           origin_xy[1] + (rows + 0.5) * resolution_m], axis=1)
            c, s = np.cos(frame[2]), np.sin(frame[2])
            xy = xy @ np.array([[c, s], [-s, c]]) + np.asarray(frame[:2], dtype=float)
            self._points(f"map/{name}", xy, z, color, size=resolution_m)

    def set_path(self, path: np.ndarray | None, *, name: str = "path",
                 color: int = 0x2060ff) -> None:
        """A polyline ``(N, 2)`` on the floor (a planned path or a trajectory); None clears."""
        node = self.vis[name]
        if path is None or len(path) < 2:
            node.delete()
            return
        xy = np.asarray(path, dtype=np.float32)
        pos = np.vstack([xy[:, 0], xy[:, 1], np.full(len(xy), 0.02, np.float32)])
        node.set_object(g.Line(g.PointsGeometry(pos), g.LineBasicMaterial(color=color)))

    def set_landmarks(self, landmarks: Sequence[tuple[float, float, str]]) -> None:
        """Landmarks ``(x, y, kind)`` as coloured spheres (door brown, plate blue, sign green)."""
        colors = {"door": 0x8b5a2b, "plate": 0x1e3c8c, "sign": 0x008c3c}
        node = self.vis["landmarks"]
        node.delete()
        for k, (x, y, kind) in enumerate(landmarks):
            m = node[str(k)]
            m.set_object(g.Sphere(0.12), g.MeshLambertMaterial(color=colors.get(kind, 0xaa00aa)))
            m.set_transform(_pose_matrix(float(x), float(y), 0.0, 1.2))

    def _points(self, name: str, xy: np.ndarray, z: float, color: Sequence[float], *,
                size: float) -> None:
        node = self.vis[name]
        if len(xy) == 0:
            node.delete()
            return
        pos = np.vstack([xy[:, 0], xy[:, 1], np.full(len(xy), z)]).astype(np.float32)
        col = np.tile(np.asarray(color, dtype=np.float32)[:, None], (1, len(xy)))
        node.set_object(g.PointCloud(pos, col, size=size))

    # ------------------------------------------------------------------ output
    def static_html(self) -> str:
        """The current scene as a self-contained HTML page (works with no server)."""
        return self.recorder.get_scene()

    def save_html(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`static_html` to ``path`` atomically."""
        return atomic_write_text(path, self.static_html())

    def render_static(self, *, height: int = 450) -> object:
        """An ``IPython.display.HTML`` iframe of the static scene, for a notebook cell."""
        from html import escape

        from IPython.display import HTML

        return HTML(f'<div style="height:{height}px;width:100%"><iframe srcdoc="'
                    f'{escape(self.static_html(), quote=True)}" style="width:100%;'
                    'height:100%;border:none"></iframe></div>')

    def close(self) -> None:
        """Terminate the live server (if any) this overlay started."""
        live = self.recorder.forward
        if live is not None:
            live.zmq_socket.close(linger=0)
            self.recorder.forward = None
        if self._proc is not None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            self._proc = None

    def __enter__(self) -> Overlay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass
