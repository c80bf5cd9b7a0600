"""Atomic writes: nothing a user labelled or trained is lost to a crash.

Each write goes to a temporary file in the same folder, is flushed to disk and
renamed over the target; optionally the previous version is kept as
``NAME.bak`` (``NAME.json`` -> ``NAME.json.bak``).
"""

from __future__ import annotations

import json
import os
import tempfile
from os import PathLike
from pathlib import Path
from typing import Any

from workbench.errors import WorkbenchError

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json", "read_json",
           "CacheFolder"]


def atomic_write_bytes(
    path: str | PathLike[str], data: bytes, *, keep_previous: bool = True
) -> Path:
    """Write ``data`` to ``path`` atomically (temp file + rename).

    With ``keep_previous`` an existing file is first copied to ``path + '.bak'``.
    On any failure (disk full, permission denied) the temporary file is removed
    and the old file is left untouched.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise WorkbenchError(f"cannot create folder {folder}: {e.strerror}", path=p) from e
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode(p))
        if keep_previous and p.exists():
            bak = p.with_name(p.name + ".bak")
            _copy(p, bak)
        os.replace(tmp, p)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise WorkbenchError(f"cannot write file: {e.strerror or e}", path=p) from e
    return p


def _file_mode(p: Path) -> int:
    """The mode of the file being replaced, or the umask default for a new file
    (mkstemp creates 0600 files, which would hide labels from a group)."""
    try:
        return p.stat().st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _copy(src: Path, dst: Path) -> None:
    data = src.read_bytes()
    fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".tmp", dir=dst.parent)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, dst)


def atomic_write_text(
    path: str | PathLike[str], text: str, *, keep_previous: bool = True
) -> Path:
    """Write UTF-8 text atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"), keep_previous=keep_previous)


def atomic_write_json(
    path: str | PathLike[str], obj: Any, *, keep_previous: bool = True, indent: int | None = 1
) -> Path:
    """Write an object as JSON atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_text(path, json.dumps(obj, indent=indent), keep_previous=keep_previous)


def read_json(path: str | PathLike[str]) -> Any:
    """Read a JSON file; a missing or malformed file raises WorkbenchError naming it."""
    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("file not found", path=p)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise WorkbenchError("not a UTF-8 text file", path=p) from e
    except json.JSONDecodeError as e:
        raise WorkbenchError(f"malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}",
                             path=p) from e


class CacheFolder:
    """The folder of a process-wide disk cache: set in code, else an environment variable.

    The disk caches (:mod:`workbench.acf.layout_cache`,
    :mod:`workbench.datasets.render_cache`) are off until a folder is set, either by
    :meth:`set` (the experiment runner does so in its worker processes) or by the
    environment variable ``env``; :meth:`set` wins.

    Examples
    --------
    >>> folder = CacheFolder("WORKBENCH_EXAMPLE_CACHE", what="example cache")
    >>> folder.get() is None
    True
    >>> folder.set("/tmp/example-cache"); folder.get().as_posix()
    '/tmp/example-cache'
    """

    def __init__(self, env: str, *, what: str = "cache") -> None:
        self.env, self.what = env, what
        self._path: Path | None = None

    def set(self, path: str | PathLike[str] | None) -> None:
        """Use ``path`` in this process (None: fall back to the environment variable).

        The folder is created when the first entry is written; an existing file is
        refused with a WorkbenchError.
        """
        if path is not None and Path(path).exists() and not Path(path).is_dir():
            raise WorkbenchError(f"the {self.what} folder is a file; give a folder (it is "
                                 "created if missing)", path=path)
        self._path = None if path is None else Path(path)

    def get(self) -> Path | None:
        """The folder in use, or None when the cache is off."""
        if self._path is not None:
            return self._path
        env = os.environ.get(self.env)
        return Path(env) if env else None
