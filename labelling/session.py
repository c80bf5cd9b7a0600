"""The labelling model: one COCO JSON file per session, autosaved after every edit.

A :class:`LabelSession` holds, for every frame of a :mod:`~labelling.sources`
source, the boxes (door, text, sign or user classes, with a ``partial`` flag),
the room surfaces (faces ``floor, left, middle, right, ceiling`` as polygons of
a :class:`~workbench.annotation.LayoutAnnotation`, plus ``object`` clutter
polygons), scene tags and flags. It is what MATLAB's Ground Truth Labeler keeps
in its ``groundTruth`` object, stored as the project's COCO JSON
(:mod:`workbench.datasets.coco`; layout in the image's ``layout`` field).

Nothing a user labelled is lost:

* every edit is written at once with an atomic write (temp file + rename) and
  the previous version kept as ``NAME.json.bak``;
* every edit can be undone and redone;
* the frame the user was on is stored; reopening resumes there;
* a lock file ``NAME.json.lock`` tells a second session on the same file that
  the file is in use (a lock whose process has died is taken over);
* a folder that cannot be written is reported before any work is done;
* keys written by other tools (image, annotation and file level) are kept.

File layout (COCO, see :mod:`workbench.datasets.coco`), with our extensions::

    {"workbench_session": {"version": 1, "last_frame": 3, "classes": [...],
                           "tag_choices": [...], "source": "folder ..."},
     "images": [{"id": 1, "file_name": "a.jpg", "width": 640, "height": 480,
                 "tags": ["corridor"], "flags": {"done": true},
                 "objects": [[[x, y], ...], ...],
                 "layout": {"polygons": {"floor": [[x, y], ...]}, ...}}],
     "annotations": [{"bbox": [x, y, w, h], "partial": false,
                      "propagated": true, ...}], ...}
"""

from __future__ import annotations

import copy
import difflib
import json
import os
import shutil
import socket
import time
import warnings
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from labelling.sources import Source, open_source
from workbench.annotation import BOX_FACES, Annotation, Box, LayoutAnnotation
from workbench.datasets._common import BoxCheck
from workbench.datasets.base import Dataset
from workbench.datasets.coco import coco_dict, load_coco
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_json

__all__ = ["LabelSession", "Change", "DEFAULT_CLASSES", "DEFAULT_TAGS", "SESSION_VERSION"]

#: The thesis's classes.
DEFAULT_CLASSES: tuple[str, ...] = ("door", "text", "sign")
#: Scene labels offered by default (MATLAB's "scene labels").
DEFAULT_TAGS: tuple[str, ...] = ("corridor", "room", "hall", "stairs", "outdoor")
#: Version of the ``workbench_session`` block.
SESSION_VERSION = 1

_OPEN: weakref.WeakValueDictionary[str, LabelSession] = weakref.WeakValueDictionary()


@dataclass
class Change:
    """One undoable edit: the frames it touched, before and after.

    Attributes
    ----------
    what : str
        Human-readable description (``"add door box"``).
    frames : list of (int, Annotation, Annotation)
        ``(frame index, before, after)``.
    """

    what: str
    frames: list[tuple[int, Annotation, Annotation]]


def _writable(folder: Path) -> bool:
    """True when files can be created in ``folder`` (permission bits and a real probe)."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    probe = folder / f".wb-probe-{os.getpid()}-{time.monotonic_ns()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return False
    return True


def _pid_alive(pid: int) -> bool:
    """True when process ``pid`` runs on this host (a zombie, killed but not yet
    reaped, counts as dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


class LabelSession:
    """Labels of the frames of one source, stored in one COCO JSON file.

    Parameters
    ----------
    path : path
        The session's COCO JSON file; created when missing, resumed when present.
    source : Source, folder, video, data set spec, Dataset or list of images
        The frames (see :func:`labelling.sources.open_source`).
    classes : sequence of str
        Box classes offered; classes found in the file are added.
    tag_choices : sequence of str
        Scene tags offered.
    force : bool
        Take over a file another live session holds (that session's later
        edits would overwrite yours: close it first).
    read_only : bool
        Look without locking or writing; edits raise WorkbenchError.

    Raises
    ------
    WorkbenchError
        The folder cannot be written (checked before anything else is done),
        another session holds the file, or the file is not a COCO file.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> s = LabelSession(os.path.join(d, "labels.json"), [np.zeros((48, 64, 3), np.uint8)])
    >>> s.add_box(0, 5, 6, 20, 30, "door")
    0
    >>> s.undo(); len(s.boxes(0))
    True
    0
    >>> s.close()
    """

    def __init__(
        self,
        path: str | PathLike[str],
        source: Any,
        *,
        classes: Sequence[str] = DEFAULT_CLASSES,
        tag_choices: Sequence[str] = DEFAULT_TAGS,
        force: bool = False,
        read_only: bool = False,
    ) -> None:
        self.path = Path(path).absolute()
        self.read_only = bool(read_only)
        self.closed = False
        self._lock_path = self.path.with_name(self.path.name + ".lock")
        self._locked = False
        if self.path.suffix.lower() != ".json":
            raise WorkbenchError("a session file must end in .json (it is COCO JSON)",
                                 path=self.path)
        folder = self.path.parent
        if not read_only:
            if not folder.is_dir():
                raise WorkbenchError("the session file's folder does not exist; create it or "
                                     "choose another path", path=self.path)
            if not _writable(folder):
                raise WorkbenchError(
                    f"the folder {folder} is read-only, so labels could not be saved; choose "
                    "a session file in a writable folder (or open with read_only=True)",
                    path=self.path)
            self._acquire_lock(force=force)
        try:
            self.source: Source = open_source(source)
            self.classes: list[str] = []
            for c in classes:
                self._add_class(str(c))
            self.tag_choices: list[str] = list(dict.fromkeys(str(t) for t in tag_choices))
            self._undo: list[Change] = []
            self._redo: list[Change] = []
            self.observers: list[Callable[[LabelSession, Change | None], None]] = []
            self.info: dict[str, Any] = {"description": "scene-workbench labelling session"}
            self.top_level: dict[str, Any] = {}
            self.frame = 0
            self.saves = 0
            self._load()
        except BaseException:
            self._release_lock()
            raise

    # ------------------------------------------------------------------ lock

    def _acquire_lock(self, *, force: bool) -> None:
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "id": id(self)}
        key = str(self.path)
        for _attempt in range(2):
            try:
                fd = os.open(self._lock_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._read_lock()
                if force or self._lock_is_stale(holder):
                    if not force:
                        warnings.warn(f"{self._lock_path}: taking over a lock left by a "
                                      f"session that ended (pid {holder.get('pid')})",
                                      stacklevel=3)
                    other = _OPEN.get(key)
                    if other is not None and other is not self:
                        other._locked = False
                        other.closed = True
                    try:
                        self._lock_path.unlink()
                    except FileNotFoundError:
                        pass
                    continue
                raise WorkbenchError(
                    f"this file is already open in another labelling session (pid "
                    f"{holder.get('pid')} on {holder.get('host')}, since "
                    f"{holder.get('started')}); close that session first (session.close() "
                    "or shut down its kernel), open it with read_only=True to look, or with "
                    "force=True to take over", path=self.path) from None
            except OSError as e:
                raise WorkbenchError(f"cannot create the lock file: {e.strerror}",
                                     path=self._lock_path) from e
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self._locked = True
            _OPEN[key] = self
            return
        raise WorkbenchError("could not take the lock file; remove it if no session is open",
                             path=self._lock_path)

    def _read_lock(self) -> dict[str, Any]:
        try:
            d = json.loads(self._lock_path.read_text())
            return d if isinstance(d, dict) else {}
        except (OSError, ValueError):
            return {}

    def _lock_is_stale(self, holder: dict[str, Any]) -> bool:
        pid, host = holder.get("pid"), holder.get("host")
        if not isinstance(pid, int) or host != socket.gethostname():
            return not isinstance(pid, int)
        if pid == os.getpid():
            other = _OPEN.get(str(self.path))
            return other is None or other.closed
        return not _pid_alive(pid)

    def _release_lock(self) -> None:
        if self._locked:
            holder = self._read_lock()
            if holder.get("pid") == os.getpid() and holder.get("id") == id(self):
                try:
                    self._lock_path.unlink()
                except FileNotFoundError:
                    pass
            self._locked = False

    def close(self) -> None:
        """Save and release the lock. Further edits raise WorkbenchError."""
        if self.closed:
            return
        if self._locked:
            self.save()
        self._release_lock()
        self.closed = True

    def __enter__(self) -> LabelSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self._release_lock()
        except Exception:
            pass

    # ------------------------------------------------------------------ load / save

    def _load(self) -> None:
        n = len(self.source)
        self._frames: list[Annotation] = []
        for i, name in enumerate(self.source.names):
            w, h = self.source.size(i)
            self._frames.append(Annotation(name, w, h))
        self._orphans: list[Annotation] = []
        if self.path.exists():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ds = load_coco(self.path, check=BoxCheck(strict=False))
            self.info = dict(ds.info) or self.info
            self.top_level = {k: v for k, v in ds.top_level.items()
                              if k != "workbench_session"}
            meta = ds.top_level.get("workbench_session") or {}
            for c in list(meta.get("classes") or []) + list(ds.categories):
                self._add_class(str(c))
            for t in meta.get("tag_choices") or []:
                if t not in self.tag_choices:
                    self.tag_choices.append(str(t))
            index = {name: i for i, name in enumerate(self.source.names)}
            for a in ds.annotations():
                i = index.get(a.file_name)
                if i is None:
                    self._orphans.append(a)
                    continue
                f = self._frames[i]
                if (a.width, a.height) != (f.width, f.height):
                    raise WorkbenchError(
                        f"image {a.file_name!r} is {f.width}x{f.height} in the source but "
                        f"{a.width}x{a.height} in the session file; open the session with "
                        "the source it was made from", path=self.path)
                self._frames[i] = a
            last = meta.get("last_frame", 0)
            self.frame = int(last) if isinstance(last, int) and 0 <= last < n else 0
        elif not self.read_only:
            self.save()

    def _document(self) -> dict[str, Any]:
        meta = {"version": SESSION_VERSION, "last_frame": int(self.frame),
                "classes": list(self.classes), "tag_choices": list(self.tag_choices),
                "source": self.source.description, "source_spec": self.source.spec,
                "skipped": [list(s) for s in self.source.skipped]}
        top = dict(self.top_level)
        top["workbench_session"] = meta
        return coco_dict(self._frames + self._orphans, categories=self.classes,
                         info=self.info, top_level=top, path=str(self.path))

    def save(self) -> Path:
        """Write the session file atomically (the previous version kept as ``.bak``)."""
        self._writable_check()
        # indented for reading by eye; compact (C encoder, ~10x faster) for big sessions
        indent = 1 if len(self._frames) + len(self._orphans) <= 200 else None
        atomic_write_json(self.path, self._document(), keep_previous=True, indent=indent)
        self.saves += 1
        return self.path

    def _writable_check(self) -> None:
        if self.read_only:
            raise WorkbenchError("this session is read-only; open it without read_only=True "
                                 "to edit", path=self.path)
        if self.closed or not self._locked:
            raise WorkbenchError("this session was closed or taken over by another one; open "
                                 "the file again to continue", path=self.path)

    # ------------------------------------------------------------------ queries

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def names(self) -> list[str]:
        """Frame names (COCO ``file_name``)."""
        return list(self.source.names)

    def _idx(self, i: int) -> int:
        n = len(self._frames)
        if not isinstance(i, (int, np.integer)) or not -n <= int(i) < n:
            raise WorkbenchError(f"frame index must be an integer in [0, {n}), got {i!r}")
        return int(i) % n

    def annotation(self, i: int) -> Annotation:
        """A copy of frame ``i``'s annotation."""
        return copy.deepcopy(self._frames[self._idx(i)])

    def annotations(self) -> list[Annotation]:
        """Copies of every frame's annotation, in source order."""
        return [copy.deepcopy(a) for a in self._frames]

    def boxes(self, i: int) -> list[Box]:
        """Copies of the boxes of frame ``i``."""
        return copy.deepcopy(self._frames[self._idx(i)].boxes)

    def flags(self, i: int) -> dict[str, bool]:
        return dict(self._frames[self._idx(i)].extra.get("flags") or {})

    def objects(self, i: int) -> list[np.ndarray]:
        """Clutter (``object``) polygons of frame ``i``, each ``(N, 2)`` ``(x, y)`` pixels."""
        return [np.asarray(p, float).reshape(-1, 2)
                for p in self._frames[self._idx(i)].extra.get("objects") or []]

    def image(self, i: int) -> np.ndarray:
        """Frame ``i`` as ``(H, W, 3)`` uint8 RGB."""
        return self.source.image(self._idx(i))

    def is_labelled(self, i: int) -> bool:
        """True when a person labelled frame ``i``: an accepted box, a surface, a tag or
        the ``done`` flag (frames marked done with no box are negatives)."""
        a = self._frames[self._idx(i)]
        return (any(not b.extra.get("propagated") for b in a.boxes) or a.layout is not None
                or bool(a.tags) or bool((a.extra.get("flags") or {}).get("done")))

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def history(self) -> list[str]:
        """Descriptions of the undoable edits, oldest first."""
        return [c.what for c in self._undo]

    # ------------------------------------------------------------------ edit machinery

    def _add_class(self, name: str) -> None:
        if not name or not isinstance(name, str):
            raise WorkbenchError(f"class names must be non-empty strings, got {name!r}")
        if name not in self.classes:
            self.classes.append(name)

    def add_class(self, name: str) -> None:
        """Offer a user class (saved with the session)."""
        self._add_class(str(name).strip())
        if self._locked:
            self.save()

    def add_tag_choice(self, tag: str) -> None:
        """Offer a user scene tag."""
        tag = str(tag).strip()
        if not tag:
            raise WorkbenchError("a scene tag must be a non-empty string")
        if tag not in self.tag_choices:
            self.tag_choices.append(tag)
        if self._locked:
            self.save()

    def _label(self, label: str | None) -> str:
        if label is None:
            return self.classes[0]
        if label not in self.classes:
            hint = difflib.get_close_matches(str(label), self.classes, n=1)
            did = f"; did you mean {hint[0]!r}?" if hint else ""
            raise WorkbenchError(f"unknown class {label!r}: the session has {self.classes}"
                                 f"{did}; add it with session.add_class({label!r})",
                                 path=self.path)
        return label

    def _edit(self, what: str, changes: Iterable[tuple[int, Callable[[Annotation], None]]]
              ) -> Change | None:
        self._writable_check()
        frames = []
        for i, fn in changes:
            i = self._idx(i)
            before = copy.deepcopy(self._frames[i])
            after = copy.deepcopy(before)
            fn(after)
            if _same(before, after):
                continue
            frames.append((i, before, after))
        if not frames:
            return None
        for i, _, after in frames:
            self._frames[i] = copy.deepcopy(after)
        try:
            self.save()
        except WorkbenchError:
            for i, before, _ in frames:  # not saved: not done
                self._frames[i] = before
            raise
        change = Change(what, frames)
        self._undo.append(change)
        self._redo.clear()
        self._notify(change)
        return change

    def _notify(self, change: Change | None) -> None:
        for fn in list(self.observers):
            fn(self, change)

    def undo(self) -> bool:
        """Undo the last edit (saved at once). Returns False when there is none."""
        self._writable_check()
        if not self._undo:
            return False
        change = self._undo.pop()
        for i, before, _ in change.frames:
            self._frames[i] = copy.deepcopy(before)
        self._redo.append(change)
        self.save()
        self._notify(change)
        return True

    def redo(self) -> bool:
        """Redo the last undone edit. Returns False when there is none."""
        self._writable_check()
        if not self._redo:
            return False
        change = self._redo.pop()
        for i, _, after in change.frames:
            self._frames[i] = copy.deepcopy(after)
        self._undo.append(change)
        self.save()
        self._notify(change)
        return True

    def goto(self, i: int) -> int:
        """Make frame ``i`` the current one (stored, so reopening resumes there)."""
        i = self._idx(i)
        if i != self.frame:
            self.frame = i
            if self._locked and not self.closed:
                self.save()
        return i

    # ------------------------------------------------------------------ boxes

    def _box(self, i: int, x: float, y: float, w: float, h: float, label: str, **kw) -> Box:
        a = self._frames[self._idx(i)]
        try:
            b = Box(x, y, w, h, label, **kw)
        except WorkbenchError as e:
            raise WorkbenchError(f"frame {i} ({a.file_name}): {e}", path=self.path) from None
        c = b.clipped(a.width, a.height)
        if c is None:
            raise WorkbenchError(f"box {b.xywh} lies outside the {a.width}x{a.height} image "
                                 f"{a.file_name!r}", path=self.path)
        return c

    def _box_index(self, i: int, k: int) -> int:
        n = len(self._frames[self._idx(i)].boxes)
        if not isinstance(k, (int, np.integer)) or not 0 <= int(k) < n:
            raise WorkbenchError(f"box index must be in [0, {n}) for frame {i}, got {k!r}")
        return int(k)

    def add_box(self, i: int, x: float, y: float, w: float, h: float,
                label: str | None = None, *, partial: bool = False) -> int:
        """Add a box ``(x, y, w, h)`` in pixels (clipped to the image); returns its index."""
        b = self._box(i, x, y, w, h, self._label(label), partial=bool(partial))
        self._edit(f"add {b.label} box", [(i, lambda a: a.boxes.append(b))])
        return len(self._frames[self._idx(i)].boxes) - 1

    def update_box(self, i: int, k: int, *, x: float | None = None, y: float | None = None,
                   w: float | None = None, h: float | None = None, label: str | None = None,
                   partial: bool | None = None, what: str = "edit box") -> None:
        """Change some fields of box ``k`` of frame ``i`` (move, resize, relabel, flag).

        An edited propagated box counts as accepted by the person who edited it.
        """
        k = self._box_index(i, k)
        old = self._frames[self._idx(i)].boxes[k]
        nb = self._box(i, old.x if x is None else x, old.y if y is None else y,
                       old.w if w is None else w, old.h if h is None else h,
                       old.label if label is None else self._label(label),
                       partial=old.partial if partial is None else bool(partial),
                       visible_fraction=old.visible_fraction, ignore=old.ignore,
                       extra={k2: v for k2, v in old.extra.items()
                              if k2 not in ("propagated", "lost")})

        def fn(a: Annotation) -> None:
            a.boxes[k] = nb
        self._edit(what, [(i, fn)])

    def move_box(self, i: int, k: int, dx: float, dy: float) -> None:
        """Move box ``k`` by ``(dx, dy)`` pixels."""
        b = self._frames[self._idx(i)].boxes[self._box_index(i, k)]
        self.update_box(i, k, x=b.x + dx, y=b.y + dy, what="move box")

    def resize_box(self, i: int, k: int, x: float, y: float, w: float, h: float) -> None:
        """Give box ``k`` the new extent ``(x, y, w, h)`` pixels."""
        self.update_box(i, k, x=x, y=y, w=w, h=h, what="resize box")

    def relabel_box(self, i: int, k: int, label: str) -> None:
        """Change the class of box ``k``."""
        self.update_box(i, k, label=label, what=f"relabel box as {label}")

    def delete_box(self, i: int, k: int) -> None:
        """Delete box ``k`` of frame ``i``."""
        k = self._box_index(i, k)
        self._edit("delete box", [(i, lambda a: a.boxes.pop(k))])

    def set_boxes(self, i: int, boxes: Sequence[Box], *, what: str = "edit boxes") -> None:
        """Replace all boxes of frame ``i`` (one undo step)."""
        new = [self._box(i, *b.xywh, self._label(b.label), partial=b.partial,
                         visible_fraction=b.visible_fraction, ignore=b.ignore,
                         extra=dict(b.extra)) for b in boxes]

        def fn(a: Annotation) -> None:
            a.boxes = new
        self._edit(what, [(i, fn)])

    def set_propagated(self, results: dict[int, Sequence[Box]], *,
                       what: str = "propagate boxes") -> None:
        """Put propagated boxes into frames (one undo step).

        Each frame's earlier *propagated* boxes are replaced; boxes a person
        labelled or accepted stay. Boxes flagged ``lost`` are dropped.
        """
        def make(i: int, bs: Sequence[Box]):
            new = [self._box(i, *b.xywh, self._label(b.label), partial=b.partial,
                             extra={**b.extra, "propagated": True})
                   for b in bs if not b.extra.get("lost")]

            def fn(a: Annotation) -> None:
                a.boxes = [b for b in a.boxes if not b.extra.get("propagated")] + new
            return fn
        self._edit(what, [(i, make(i, bs)) for i, bs in results.items()])

    def accept_propagated(self, i: int | None = None) -> int:
        """Accept propagated boxes of frame ``i`` (all frames when None); returns how many."""
        frames = range(len(self._frames)) if i is None else [self._idx(i)]
        count = sum(1 for j in frames for b in self._frames[j].boxes
                    if b.extra.get("propagated"))

        def fn(a: Annotation) -> None:
            a.boxes = [replace(b, extra={k: v for k, v in b.extra.items()
                                         if k not in ("propagated", "lost", "track_id",
                                                      "detector")})
                       for b in a.boxes]
        self._edit(f"accept {count} propagated boxes", [(j, fn) for j in frames])
        return count

    # ------------------------------------------------------------------ surfaces

    def set_polygon(self, i: int, face: str, vertices: Any) -> None:
        """Set face ``face``'s polygon ``(N, 2)`` ``(x, y)`` pixels (N >= 3), or an
        ``object`` clutter polygon (appended)."""
        pts = np.asarray(vertices, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
            raise WorkbenchError(f"a polygon must be (N, 2) finite vertices with N >= 3, got "
                                 f"shape {pts.shape}")
        if face == "object":
            self._edit("add object polygon", [(i, lambda a: a.extra.setdefault(
                "objects", []).append(pts.round(3).tolist()))])
            return
        if face not in BOX_FACES:
            raise WorkbenchError(f"face must be one of {BOX_FACES + ('object',)}, got {face!r}")

        def fn(a: Annotation) -> None:
            if a.layout is None:
                a.layout = LayoutAnnotation()
            a.layout.polygons[face] = pts
            a.layout.fields = None
        self._edit(f"set {face} polygon", [(i, fn)])

    def delete_polygon(self, i: int, face: str, k: int = 0) -> None:
        """Delete a face polygon (or the ``k``-th object polygon)."""
        if face == "object":
            objs = self._frames[self._idx(i)].extra.get("objects") or []
            if not 0 <= k < len(objs):
                raise WorkbenchError(f"object polygon index must be in [0, {len(objs)}), got {k}")
            self._edit("delete object polygon", [(i, lambda a: a.extra["objects"].pop(k))])
            return

        def fn(a: Annotation) -> None:
            if a.layout is not None:
                a.layout.polygons.pop(face, None)
                a.layout.fields = None
                if not a.layout.polygons:
                    a.layout = None
        self._edit(f"delete {face} polygon", [(i, fn)])

    def set_layout(self, i: int, layout: LayoutAnnotation | None, *,
                   what: str = "set layout", vp_image: Any = None,
                   box_corners: Any = None) -> None:
        """Replace frame ``i``'s room layout (None clears it).

        ``vp_image`` : (3, 3) homogeneous image vanishing points (vertical,
        lateral, depth) and ``box_corners`` : (4, 2) middle-wall corners TL, TR,
        BR, BL in pixels are kept so corners can be dragged along vanishing lines
        (see :func:`labelling.automation.drag_corner`).
        """
        if layout is not None and not isinstance(layout, LayoutAnnotation):
            raise WorkbenchError(f"layout must be a LayoutAnnotation or None, got "
                                 f"{type(layout).__name__}")

        def fn(a: Annotation) -> None:
            a.layout = copy.deepcopy(layout)
            for key, v in (("vp_image", vp_image), ("box_corners", box_corners)):
                if v is not None:
                    a.extra[key] = np.asarray(v, float).round(4).tolist()
                elif layout is None:
                    a.extra.pop(key, None)
        self._edit(what, [(i, fn)])

    def vp_image(self, i: int) -> np.ndarray | None:
        """Stored image vanishing points of frame ``i`` (see :meth:`set_layout`)."""
        v = self._frames[self._idx(i)].extra.get("vp_image")
        return None if v is None else np.asarray(v, float)

    # ------------------------------------------------------------------ tags and flags

    def set_tags(self, i: int, tags: Sequence[str]) -> None:
        """Set the scene tags of frame ``i``."""
        tags = list(dict.fromkeys(str(t) for t in tags))
        for t in tags:
            if t not in self.tag_choices:
                self.tag_choices.append(t)

        def fn(a: Annotation) -> None:
            a.tags = tags
        self._edit("set scene tags", [(i, fn)])

    def add_tag(self, i: int, tag: str) -> None:
        self.set_tags(i, self._frames[self._idx(i)].tags + [tag])

    def remove_tag(self, i: int, tag: str) -> None:
        self.set_tags(i, [t for t in self._frames[self._idx(i)].tags if t != tag])

    def set_flag(self, i: int, name: str, value: bool = True) -> None:
        """Set a per-frame flag (``done``, ``difficult``, ...)."""
        def fn(a: Annotation) -> None:
            flags = dict(a.extra.get("flags") or {})
            flags[str(name)] = bool(value)
            a.extra["flags"] = flags
        self._edit(f"flag {name}={bool(value)}", [(i, fn)])

    # ------------------------------------------------------------------ import / export

    def import_labels(self, labels: Any, *, replace_existing: bool = False) -> int:
        """Import boxes, layouts and tags from other labels (one undo step).

        Parameters
        ----------
        labels : Dataset, path or spec
            A :class:`~workbench.datasets.base.Dataset` or anything
            :func:`labelling.sources.open_source` opens as a data set: a COCO
            file, ``coco:FILE``, ``yolo:DIR``, ``hedau:DIR``.
        replace_existing : bool
            Replace the frame's boxes instead of adding to them.

        Frames are matched by ``file_name``, then by base name. Classes not yet
        offered are added. Returns the number of frames that changed.
        """
        if isinstance(labels, Dataset):
            anns = labels.annotations()
        else:
            src = open_source(labels)
            anns = src.annotations()
            if anns is None:
                raise WorkbenchError("this source carries no labels to import; give a COCO, "
                                     "YOLO or Hedau data set", path=str(labels))
        by_name = {n: i for i, n in enumerate(self.source.names)}
        by_base = {Path(n).name: i for i, n in enumerate(self.source.names)}
        changes = []
        for a in anns:
            i = by_name.get(a.file_name, by_base.get(Path(a.file_name).name))
            if i is None:
                continue
            for b in a.boxes:
                self._add_class(b.label)
            boxes = [replace(b, score=None, extra=dict(b.extra)) for b in a.boxes]

            def fn(t: Annotation, boxes=boxes, a=a) -> None:
                t.boxes = boxes if replace_existing else t.boxes + boxes
                if a.layout is not None:
                    t.layout = copy.deepcopy(a.layout)
                t.tags = list(dict.fromkeys(t.tags + list(a.tags)))
            changes.append((i, fn))
        change = self._edit(f"import labels ({len(changes)} frames)", changes)
        return 0 if change is None else len(change.frames)

    def _boxed_classes(self, i: int, boxes: list[Box]) -> list[str]:
        """The classes frame ``i`` is exhaustively boxed for, as exported.

        A session boxes every object of all its classes on the frames it boxes: a
        frame with an exported box or the ``done`` flag labels all of
        :attr:`classes`. A frame a person labelled only with surfaces or tags, or
        whose only boxes are propagated ones left out of the export, labels none (its
        doors are not negatives). An empty unlabelled frame exported with
        ``only_labelled=False`` is taken as the user's negative, as before.
        """
        if boxes or self.flags(i).get("done"):
            return list(self.classes)
        left_out = any(not b.extra.get("lost") for b in self._frames[i].boxes)
        return [] if left_out or self.is_labelled(i) else list(self.classes)

    def export(self, out_dir: str | PathLike[str], *, include_propagated: bool = False,
               only_labelled: bool = True, copy_images: bool = True) -> Path:
        """Write training data that ``workbench train-detector --data coco:FILE`` reads.

        Each frame says which classes it is boxed for
        (:attr:`workbench.annotation.Annotation.labelled`): all the session's classes
        when it has a box or is marked ``done``, none when a person gave it only
        surfaces or tags. Training then takes no negatives from a frame nobody boxed,
        and evaluation does not count detections there as false.

        Parameters
        ----------
        out_dir : path
            Gets ``annotations.json`` and (with ``copy_images``) ``images/NAME``.
        include_propagated : bool
            Also export propagated boxes nobody accepted yet (lost ones never).
        only_labelled : bool
            Only frames a person labelled (:meth:`is_labelled`); frames marked
            ``done`` without boxes are exported as negatives.
        copy_images : bool
            Copy (or encode, for video and in-memory frames) the images under
            ``out_dir/images``; otherwise ``file_name`` holds the absolute path of
            each image file (folder sources only).

        Returns
        -------
        Path
            ``out_dir/annotations.json``.
        """
        from workbench.datasets.coco import write_coco
        from workbench.imageio import write_image

        out = Path(out_dir)
        anns = []
        for i, a in enumerate(self._frames):
            if only_labelled and not self.is_labelled(i):
                continue
            boxes = [replace(b, extra={k: v for k, v in b.extra.items() if k != "id"})
                     for b in a.boxes if not b.extra.get("lost")
                     and (include_propagated or not b.extra.get("propagated"))]
            extra = {k: v for k, v in a.extra.items() if k != "id"}
            src_path = self.source.path(i)
            if copy_images:
                name = a.file_name
                dst = out / "images" / name
                if src_path is not None and src_path.is_file():
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src_path, dst)
                else:
                    write_image(dst, self.source.image(i))
            else:
                if src_path is None:
                    raise WorkbenchError("copy_images=False needs image files (a folder "
                                         "source); use copy_images=True", path=out)
                name = str(src_path.absolute())
            anns.append(Annotation(name, a.width, a.height, boxes=boxes, layout=a.layout,
                                   tags=list(a.tags), extra=extra,
                                   labelled=self._boxed_classes(i, boxes)))
        if not anns:
            raise WorkbenchError("nothing to export: no frame is labelled yet (label boxes or "
                                 "mark frames done), or pass only_labelled=False", path=out)
        info = {"description": f"exported by scene-workbench labelling from {self.path.name}",
                "source": self.source.description}
        return write_coco(anns, out / "annotations.json", categories=self.classes, info=info)


def _same(a: Annotation, b: Annotation) -> bool:
    """Deep equality of two annotations (numpy arrays compared by value)."""
    def norm(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            return ("nd", v.shape, v.tolist())
        if isinstance(v, dict):
            return {k: norm(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [norm(x) for x in v]
        if hasattr(v, "__dataclass_fields__"):
            return {k: norm(getattr(v, k)) for k in v.__dataclass_fields__}
        return v
    return norm(a) == norm(b)
