"""Results cached by a hash of their configuration, so interrupted runs resume.

A cache entry is one JSON file ``<kind>-<hash>.json`` holding the configuration
that made it, the workbench version and cache format, and the result. An entry
from another workbench version or format is rebuilt, never trusted; a corrupt
entry is rebuilt too.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from workbench import __version__
from workbench.fileio import atomic_write_json

__all__ = ["ResultCache", "config_hash"]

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
             "kind": kind, "config": config, "result": result},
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
