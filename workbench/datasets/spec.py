"""Data set spec strings, usable everywhere on the command line.

A spec is ``SCHEME:LOCATION[?key=value&key=value]``:

==================================  ===============================================
``synth:PRESET?n=900&seed=0&k=v``   synthetic preset (:mod:`workbench.datasets.synth`);
                                    other keys go to the preset as options
``hedau:PATH[?split=images]``       Hedau ``*_labels.mat`` + ``Images/``
``yorkurban:PATH[?split=images]``   York Urban Database folder
``yolo:PATH[?classes=door]``        YOLO folder (``images/``, ``labels/``, ``obj.names``)
``csv:FILE[?images=DIR]``           box CSV (exit-sign format)
``coco:FILE[?images=DIR]``          COCO JSON
``lsun:FILE[?images=DIR]``          LSUN room layout ``.mat`` or our ``.json``
``folder:PATH[?recursive=0]``       plain image folder, no labels
==================================  ===============================================

Options every labelled box format takes:

``classes``
    Comma-separated class names to keep (``classes=door``), or ``FROM:TO`` pairs
    that also rename (``classes=Exit_sign:sign``; ``classes=door,cabinet+door:door``
    merges DoorDetect's cabinet doors into ``door``; ``+`` or ``%20`` is a space).
    It also says that the set labels those classes and no other
    (:attr:`~workbench.annotation.Annotation.labelled`): a detector trained on
    ``yolo:doors?classes=door`` and ``csv:signs.csv?classes=Exit_sign:sign`` takes
    no door negatives from the sign photos (their doors are not boxed) and no sign
    negatives from the door photos, and evaluation counts no false positives of a
    class in images that do not label it. Synthetic presets take it too
    (``synth:plates-signs?classes=text,sign``).
``strict``
    ``1`` (default): an empty box or one outside the image is an error naming the
    file and line; ``0``: such boxes are dropped with a warning.

and every scheme takes ``limit=N`` (the first N samples) and ``groups=RULE``: which
images belong together, so that cross-validation keeps them in one fold (frames of
one walk, ``groups=gap:5`` on timestamp file names; :mod:`workbench.datasets.folds`).
A bare path is sniffed:
a folder with ``labels/`` is YOLO, with ``*_labels.mat`` Hedau, with
``cameraParameters.mat`` York Urban, with ``annotations.json`` COCO, any other
folder of images a plain folder; a ``.json`` file is COCO (or LSUN when it says
``"format": "lsun-room-layout"``), a ``.csv`` a box CSV, a ``.mat`` LSUN.

Examples
--------
>>> parse_spec("yolo:/data/doordetect?classes=door&strict=0")
DatasetSpec(scheme='yolo', location='/data/doordetect', options={'classes': 'door', 'strict': '0'})
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl

from workbench.datasets._common import BoxCheck
from workbench.datasets.base import Dataset, labelling_only
from workbench.datasets.folds import GroupRule, parse_group_rule
from workbench.errors import WorkbenchError

__all__ = ["load", "parse_spec", "DatasetSpec", "SCHEMES", "sniff", "parse_classes"]


@dataclass(frozen=True)
class DatasetSpec:
    """A parsed spec string.

    Attributes
    ----------
    scheme : str
        One of :data:`SCHEMES`.
    location : str
        Path (or preset name for ``synth``).
    options : dict[str, str]
        The query options, as strings.
    """

    scheme: str
    location: str
    options: dict[str, str] = field(default_factory=dict)


def parse_classes(text: str) -> list[str] | dict[str, str]:
    """``"door,handle"`` -> list; ``"Exit_sign:sign,door"`` -> mapping.

    Examples
    --------
    >>> parse_classes("Exit_sign:sign,door")
    {'Exit_sign': 'sign', 'door': 'door'}
    """
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise WorkbenchError("option 'classes' is empty; give names like classes=door,handle")
    if not any(":" in t for t in items):
        return items
    out: dict[str, str] = {}
    for t in items:
        src, _, dst = t.partition(":")
        out[src.strip()] = (dst or src).strip()
    return out


def _bool(v: str, key: str) -> bool:
    low = v.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise WorkbenchError(f"option {key!r} must be 0 or 1, got {v!r}")


def _check(opts: dict[str, str]) -> BoxCheck:
    return BoxCheck(strict=_bool(opts.get("strict", "1"), "strict"))


def _classes(opts: dict[str, str]):
    return None if "classes" not in opts else parse_classes(opts["classes"])


def _group_rule(text: str, spec: str) -> GroupRule:
    try:
        return parse_group_rule(text)
    except WorkbenchError as e:
        raise WorkbenchError(f"option 'groups' of {spec!r}: {e}") from None


def _value(v: str) -> Any:
    for conv in (int, float):
        try:
            return conv(v)
        except ValueError:
            pass
    low = v.lower()
    if low in ("true", "false"):
        return low == "true"
    return v


def _synth(loc: str, o: dict[str, str]) -> Dataset:
    try:
        from workbench.datasets import synth
    except ImportError as e:
        raise WorkbenchError("synthetic data sets are not available: workbench.datasets.synth "
                             f"cannot be imported ({e})") from e
    opts = {k: _value(v) for k, v in o.items()}
    try:
        n = int(opts.pop("n", 100))
        seed = int(opts.pop("seed", 0))
    except (TypeError, ValueError) as e:
        raise WorkbenchError("synth options n and seed must be integers") from e
    return synth.load(loc, n=n, seed=seed, **opts)


def _hedau(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.hedau import load_hedau

    return load_hedau(loc, split=o.get("split"))


def _york(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.yorkurban import load_yorkurban

    return load_yorkurban(loc, split=o.get("split"))


def _yolo(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.yolo import load_yolo

    return load_yolo(loc, classes=_classes(o), check=_check(o))


def _csv(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.csv_boxes import load_csv_boxes

    return load_csv_boxes(loc, images=o.get("images"), classes=_classes(o), check=_check(o))


def _coco(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.coco import load_coco

    return load_coco(loc, image_root=o.get("images"), classes=_classes(o), check=_check(o))


def _lsun(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.lsun import load_lsun

    return load_lsun(loc, image_root=o.get("images"))


def _folder(loc: str, o: dict[str, str]) -> Dataset:
    from workbench.datasets.folder import load_folder

    return load_folder(loc, recursive=_bool(o.get("recursive", "1"), "recursive"))


_BOX_OPTS = ("classes", "strict")
#: scheme -> (loader, accepted option names besides ``limit``)
_LOADERS: dict[str, tuple[Callable[[str, dict[str, str]], Dataset], tuple[str, ...] | None]] = {
    "synth": (_synth, None),
    "hedau": (_hedau, ("split",)),
    "yorkurban": (_york, ("split",)),
    "yolo": (_yolo, _BOX_OPTS),
    "csv": (_csv, ("images",) + _BOX_OPTS),
    "coco": (_coco, ("images",) + _BOX_OPTS),
    "lsun": (_lsun, ("images",)),
    "folder": (_folder, ("recursive",)),
}
#: The schemes :func:`load` understands.
SCHEMES: tuple[str, ...] = tuple(_LOADERS)


def parse_spec(spec: str) -> DatasetSpec:
    """Split a spec string into scheme, location and options (bare paths sniffed).

    Raises
    ------
    WorkbenchError
        For an empty spec or an unknown scheme (with a "did you mean").
    """
    if not isinstance(spec, str) or not spec.strip():
        raise WorkbenchError(f"data set spec must be a non-empty string like "
                             f"'coco:FILE', got {spec!r}")
    spec = spec.strip()
    body, _, query = spec.partition("?")
    try:
        options = dict(parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query)))
    except ValueError as e:
        raise WorkbenchError(f"malformed options {query!r} in spec {spec!r}; write "
                             "key=value&key=value") from e
    scheme, sep, loc = body.partition(":")
    is_scheme = sep and scheme.isidentifier() and len(scheme) > 1 and not loc.startswith("\\")
    if not is_scheme:
        return DatasetSpec(sniff(body), body, options)
    if scheme not in _LOADERS:
        hint = difflib.get_close_matches(scheme, SCHEMES, n=1)
        did = f"; did you mean {hint[0]!r}?" if hint else ""
        raise WorkbenchError(f"unknown data set scheme {scheme!r} in {spec!r}: known schemes are "
                             f"{', '.join(SCHEMES)}{did}")
    if not loc:
        raise WorkbenchError(f"spec {spec!r} names no location: write {scheme}:PATH")
    return DatasetSpec(scheme, loc, options)


def sniff(path: str) -> str:
    """The scheme of a bare path, from what is on disk.

    Raises
    ------
    WorkbenchError
        When the path does not exist or its format is not recognised.
    """
    p = Path(path)
    if not p.exists():
        raise WorkbenchError("no such file or folder; give a path or a spec like "
                             f"{'|'.join(SCHEMES)}:PATH", path=p)
    if p.is_dir():
        if (p / "labels").is_dir() and (p / "images").is_dir():
            return "yolo"
        if any(p.glob("*_labels.mat")):
            return "hedau"
        if (p / "cameraParameters.mat").is_file():
            return "yorkurban"
        if (p / "annotations.json").is_file():
            return "coco"
        return "folder"
    suffix = p.suffix.lower()
    if suffix == ".json":
        head = p.read_text(encoding="utf-8", errors="replace")[:2000]
        return "lsun" if '"lsun-room-layout"' in head else "coco"
    if suffix == ".csv":
        return "csv"
    if suffix == ".mat":
        return "lsun"
    raise WorkbenchError(f"cannot tell the format of a {suffix or 'suffix-less'} file; "
                         f"prefix a scheme ({', '.join(SCHEMES)}:)", path=p)


def load(spec: str) -> Dataset:
    """Open a data set from a spec string (see the module docstring).

    Parameters
    ----------
    spec : str
        ``SCHEME:LOCATION[?options]`` or a bare path.

    Returns
    -------
    Dataset
        With ``name`` set to the spec.

    Raises
    ------
    WorkbenchError
        Unknown scheme or option (with a "did you mean"), or any reader error.
    """
    s = parse_spec(spec)
    loader, allowed = _LOADERS[s.scheme]
    opts = dict(s.options)
    limit = opts.pop("limit", None)
    group_rule = _group_rule(opts.pop("groups"), spec) if "groups" in opts else None
    if allowed is not None:
        for k in opts:
            if k not in allowed:
                hint = difflib.get_close_matches(k, list(allowed) + ["limit", "groups"], n=1)
                did = f"; did you mean {hint[0]!r}?" if hint else ""
                raise WorkbenchError(f"unknown option {k!r} for {s.scheme}: data sets; it takes "
                                     f"{', '.join(list(allowed) + ['limit', 'groups'])}{did}")
    location = s.location if s.scheme == "synth" else str(Path(s.location).expanduser())
    if s.scheme == "coco" and Path(location).is_dir():
        location = str(Path(location) / "annotations.json")
    # classes=: the loaders of labelled boxes filter and rename themselves; synthetic
    # presets label every class they render and are filtered here
    keep = _classes(opts) if "classes" in opts else None
    if s.scheme == "synth":
        opts.pop("classes", None)
    ds = loader(location, opts)
    if keep is not None:
        ds = labelling_only(ds, keep, filter_boxes=s.scheme == "synth")
    if limit is not None:
        try:
            n = int(limit)
        except ValueError as e:
            raise WorkbenchError(f"option 'limit' must be an integer, got {limit!r}") from e
        if n < 0:
            raise WorkbenchError(f"option 'limit' must be >= 0, got {n}")
        ds = ds.subset(range(min(n, len(ds))))
    try:
        ds.name = spec
    except AttributeError:  # pragma: no cover - a loader with a read-only name
        pass
    ds.group_rule = group_rule
    return ds
