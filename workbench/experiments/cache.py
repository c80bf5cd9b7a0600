"""Results cached by a hash of their configuration, so interrupted runs resume.

A cache entry is one JSON file ``<kind>-<hash>.json`` holding the configuration
that made it, the workbench version, a fingerprint of the code and shipped models
(:func:`code_fingerprint`), the cache format, and the result. An entry from
another version, other code or another format is rebuilt, never trusted; a
corrupt entry is rebuilt too.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from os import PathLike
from pathlib import Path
from typing import Any

from workbench import __version__
from workbench.fileio import atomic_write_json

__all__ = ["ResultCache", "code_fingerprint", "config_hash"]

CACHE_FORMAT = 1


def config_hash(config: dict[str, Any]) -> str:
    """A stable 16-hex-digit hash of a JSON-serialisable configuration.

    Examples
    --------
    >>> config_hash({"a": 1, "b": [2, 3]}) == config_hash({"b": [2, 3], "a": 1})
    True
    """
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@cache
def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the ``workbench`` sources and shipped model files.

    Results computed by other code are stale even when the version number did not
    change (a development checkout), so the fingerprint is part of every entry.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted([*root.rglob("*.py"), *root.rglob("models/*.npz")]):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass
class ResultCache:
    """A folder of cached results; ``None`` folder disables caching.

    Parameters
    ----------
    folder : path or None
    """

    folder: str | PathLike[str] | None
    hits: int = 0
    misses: int = 0

    def path(self, kind: str, config: dict[str, Any]) -> Path | None:
        if self.folder is None:
            return None
        return Path(self.folder) / f"{kind}-{config_hash(config)}.json"

    def get(self, kind: str, config: dict[str, Any]) -> Any | None:
        """The cached result, or None when missing, stale or corrupt."""
        p = self.path(kind, config)
        if p is None or not p.is_file():
            return None
        try:
            entry = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        if (
            not isinstance(entry, dict)
            or entry.get("cache_format") != CACHE_FORMAT
            or entry.get("workbench_version") != __version__
            or entry.get("code") != code_fingerprint()
            or entry.get("config") != json.loads(json.dumps(config, default=str))
        ):
            return None
        return entry.get("result")

    def put(self, kind: str, config: dict[str, Any], result: Any) -> None:
        p = self.path(kind, config)
        if p is None:
            return
        atomic_write_json(
            p,
            {"cache_format": CACHE_FORMAT, "workbench_version": __version__,
             "code": code_fingerprint(), "kind": kind, "config": config, "result": result},
            keep_previous=False, indent=None,
        )

    def get_or_compute(self, kind: str, config: dict[str, Any],
                       compute: Callable[[], Any]) -> Any:
        """Return the cached result for ``config`` or compute, store and return it."""
        hit = self.get(kind, config)
        if hit is not None:
            self.hits += 1
            return hit
        self.misses += 1
        result = compute()
        self.put(kind, config, result)
        return result
