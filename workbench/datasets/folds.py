"""Cross-validation folds of a data set, with related images kept in one fold.

Frames of one walk past a sign, or several photos of one room, are near copies of
each other. Shuffled k-fold puts such images on both sides of a split, so the
detector is tested on images it has as good as seen, and the cross-validated AP
says little about a corridor it has never been in. A **group rule** says which
images belong together; grouped folds keep every group inside one fold (the
protocol of scikit-learn's ``GroupKFold``, which does the assignment).

Rules, given as the ``groups=`` option of any data set spec
(``csv:signs/boxes.csv?classes=Exit_sign:sign&groups=gap:5``):

=================  ==============================================================
``none``           every image is its own group: shuffled k-fold (the default)
``folder``         the image's folder inside the data set (``seq01/0001.jpg`` ->
                   ``seq01``); images at the top level form one group
``gap:S``          the file names (without suffix) are numbers, timestamps or frame
                   numbers; the images are sorted by them and a new group begins
                   wherever two neighbours lie more than ``S`` apart
``regex:PATTERN``  the first capture group of ``PATTERN`` (or its whole match),
                   searched in the file name; in a spec write ``+`` as ``%2B`` and
                   ``&`` as ``%26``
=================  ==============================================================

Examples
--------
>>> rule = parse_group_rule("gap:5")
>>> image_groups(["10.0.jpg", "11.5.jpg", "40.2.jpg", "41.0.jpg"], rule)
['gap:0', 'gap:0', 'gap:1', 'gap:1']
>>> image_groups(["hall/1.png", "hall/2.png", "lab/1.png"], parse_group_rule("folder"))
['hall', 'hall', 'lab']
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import PurePosixPath
from typing import TYPE_CHECKING

import numpy as np

from workbench.errors import WorkbenchError

if TYPE_CHECKING:
    from workbench.datasets.base import Dataset

__all__ = ["GroupRule", "parse_group_rule", "image_groups", "kfold_indices",
           "group_kfold_indices", "dataset_groups", "combined_groups", "split_folds",
           "dataset_folds", "RULES"]

RULES: tuple[str, ...] = ("none", "folder", "gap:S", "regex:PATTERN")

Split = tuple[list[int], list[int]]


@dataclass(frozen=True)
class GroupRule:
    """A parsed group rule: ``kind`` is ``none``, ``folder``, ``gap`` or ``regex``.

    Attributes
    ----------
    kind : str
    gap : float
        The largest step between neighbours inside one group (``gap`` rules).
    pattern : str
        The regular expression (``regex`` rules).
    """

    kind: str
    gap: float = 0.0
    pattern: str = ""

    def __str__(self) -> str:
        if self.kind == "gap":
            return f"gap:{self.gap:g}"
        if self.kind == "regex":
            return f"regex:{self.pattern}"
        return self.kind


def parse_group_rule(text: str) -> GroupRule:
    """Parse ``none``, ``folder``, ``gap:S`` or ``regex:PATTERN``.

    Raises
    ------
    WorkbenchError
        For an unknown rule (the message lists the known ones), a gap that is not
        a positive number, or a pattern that is empty or does not compile.
    """
    kind, sep, arg = str(text).strip().partition(":")
    known = ", ".join(RULES)
    if kind in ("none", "folder") and not sep:
        return GroupRule(kind)
    if kind == "gap" and sep:
        try:
            gap = float(arg)
        except ValueError:
            gap = float("nan")
        if not np.isfinite(gap) or gap <= 0:
            raise WorkbenchError(f"group rule {text!r}: the gap must be a positive number of "
                                 "the file names' units, like gap:5")
        return GroupRule("gap", gap=gap)
    if kind == "regex" and sep:
        try:
            re.compile(arg)
        except re.error as e:
            raise WorkbenchError(f"group rule {text!r}: the pattern does not compile ({e})") from e
        if not arg:
            raise WorkbenchError(f"group rule {text!r}: give a pattern, like regex:^([a-z]+)_")
        return GroupRule("regex", pattern=arg)
    raise WorkbenchError(f"unknown group rule {text!r}; known rules are {known}")


def image_groups(file_names: Sequence[str], rule: GroupRule) -> list[str]:
    """The group key of each image, by ``rule`` (file names relative to the data set).

    Raises
    ------
    WorkbenchError
        Naming the first file whose name the rule cannot read (a ``gap`` rule on a
        name that is not a number, a ``regex`` rule that does not match).
    """
    names = [str(f) for f in file_names]
    if rule.kind == "none":
        return [f"image:{i}" for i in range(len(names))]
    if rule.kind == "folder":
        return [str(PurePosixPath(f.replace("\\", "/")).parent) for f in names]
    if rule.kind == "regex":
        pattern = re.compile(rule.pattern)
        keys = []
        for f in names:
            m = pattern.search(f)
            if m is None:
                raise WorkbenchError(f"group rule {rule}: the pattern does not match the file "
                                     f"name {f!r}; every image needs a group")
            keys.append(m.group(1) if m.groups() else m.group(0))
        return keys
    return _gap_groups(names, rule)


def _gap_groups(names: list[str], rule: GroupRule) -> list[str]:
    values = []
    for f in names:
        stem = PurePosixPath(f.replace("\\", "/")).name.rsplit(".", 1)[0]
        try:
            values.append(float(stem))
        except ValueError:
            raise WorkbenchError(f"group rule {rule}: the file name {f!r} is not a number "
                                 "(a timestamp or frame number); use folder or regex:PATTERN "
                                 "for names like this") from None
    order = np.argsort(values, kind="stable")
    keys = [""] * len(names)
    group, previous = 0, None
    for i in order:
        if previous is not None and values[i] - previous > rule.gap:
            group += 1
        keys[i], previous = f"gap:{group}", values[i]
    return keys


def kfold_indices(n: int, folds: int, seed: int) -> list[Split]:
    """Shuffled k-fold splits ``(train, test)`` of ``range(n)``."""
    order = np.random.default_rng(seed).permutation(n)
    parts = np.array_split(order, folds)
    return [(sorted(int(i) for j, p in enumerate(parts) if j != k for i in p),
             sorted(int(i) for i in parts[k])) for k in range(folds)]


def group_kfold_indices(groups: Sequence[str], folds: int) -> list[Split]:
    """Splits ``(train, test)`` in which every group lies in one fold.

    scikit-learn's ``GroupKFold``: the largest groups go first, each to the fold
    with the fewest images so far, so the folds are as even as the groups allow.
    The assignment depends on the groups only, not on a seed.

    Raises
    ------
    WorkbenchError
        When there are fewer groups than folds.
    """
    from sklearn.model_selection import GroupKFold

    n_groups = len(set(groups))
    if n_groups < folds:
        raise WorkbenchError(f"{folds} folds need at least {folds} groups of images, but the "
                             f"group rule finds {n_groups} in {len(groups)} images")
    x = np.zeros((len(groups), 1))
    return [(sorted(int(i) for i in tr), sorted(int(i) for i in te))
            for tr, te in GroupKFold(n_splits=folds).split(x, groups=list(groups))]


def dataset_groups(dataset: Dataset, n: int | None = None) -> list[str] | None:
    """The group keys of the first ``n`` images (:meth:`Dataset.groups
    <workbench.datasets.base.Dataset.groups>`); None when the images are not grouped."""
    keys = dataset.groups()
    return None if keys is None else keys[: len(keys) if n is None else n]


def combined_groups(parts: Sequence[Dataset]) -> list[str] | None:
    """The group keys of :func:`~workbench.datasets.base.concat` ``(parts)``.

    Each part's groups stay apart from every other part's; the images of a part
    without a rule are each their own group. None when no part has a rule.
    """
    keys = [p.groups() for p in parts]
    if all(k is None for k in keys):
        return None
    return [f"{j}/{key}" for j, (p, k) in enumerate(zip(parts, keys))
            for key in (k if k is not None else [f"image:{i}" for i in range(len(p))])]


def split_folds(n: int, folds: int, seed: int,
                groups: Sequence[str] | None = None) -> list[Split]:
    """Cross-validation splits of ``range(n)``: grouped when ``groups`` are given
    (:func:`group_kfold_indices` of the first ``n``), shuffled with ``seed`` otherwise."""
    if groups is None:
        return kfold_indices(n, folds, seed)
    return group_kfold_indices(list(groups)[:n], folds)


def dataset_folds(dataset: Dataset, folds: int, seed: int, *, n: int | None = None) -> list[Split]:
    """Cross-validation splits of the first ``n`` images of ``dataset`` (all by default).

    Grouped by the data set's :attr:`~workbench.datasets.base.Dataset.group_rule`
    (the spec's ``groups=`` option) when it has one, shuffled k-fold with ``seed``
    otherwise.
    """
    n = len(dataset) if n is None else n
    try:
        return split_folds(n, folds, seed, dataset_groups(dataset, n))
    except WorkbenchError as e:
        raise WorkbenchError(f"cannot split {dataset.name!r} into folds: {e}") from None
