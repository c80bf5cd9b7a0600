"""The data set interface every loader returns: a sequence of samples.

A :class:`Dataset` knows its annotations without decoding images (fast counts,
training-set selection), and decodes an image only when a sample is indexed.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from workbench.annotation import Annotation, Sample
from workbench.datasets.folds import GroupRule, combined_groups, image_groups
from workbench.errors import WorkbenchError

__all__ = ["Dataset", "ListDataset", "concat", "labelling_only"]


class Dataset(Sequence[Sample]):
    """Abstract data set: ``len(ds)``, ``ds[i] -> Sample``, ``ds.annotation(i)``.

    Subclasses implement :meth:`__len__`, :meth:`annotation` and :meth:`image`.

    Attributes
    ----------
    name : str
        The spec string or folder it came from (for reports and provenance).
    group_rule : GroupRule or None
        Which images belong together in cross-validation (the spec's ``groups=``
        option, :mod:`workbench.datasets.folds`); None: every image on its own.
    """

    name: str = "dataset"
    group_rule: GroupRule | None = None

    def __len__(self) -> int:  # pragma: no cover - abstract
        raise NotImplementedError

    def annotation(self, index: int) -> Annotation:  # pragma: no cover - abstract
        """The annotation of sample ``index`` (no image decoding)."""
        raise NotImplementedError

    def image(self, index: int) -> np.ndarray:  # pragma: no cover - abstract
        """The ``(H, W, 3)`` uint8 RGB image of sample ``index``."""
        raise NotImplementedError

    def extras(self, index: int) -> dict[str, np.ndarray]:
        """Dense ground truth beyond the annotation (depth, ...); empty by default."""
        return {}

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        n = len(self)
        if not -n <= index < n:
            raise IndexError(f"sample index {index} out of range for {n} samples")
        index %= n
        return Sample(self.image(index), self.annotation(index), self.extras(index))

    def __iter__(self) -> Iterator[Sample]:
        for i in range(len(self)):
            yield self[i]

    def annotations(self) -> list[Annotation]:
        """All annotations, without decoding images."""
        return [self.annotation(i) for i in range(len(self))]

    @property
    def classes(self) -> list[str]:
        """Sorted class names that occur in the boxes."""
        return sorted({b.label for a in self.annotations() for b in a.boxes})

    def class_counts(self) -> Counter[str]:
        return Counter(b.label for a in self.annotations() for b in a.boxes)

    def subset(self, indices: Sequence[int]) -> Dataset:
        """A view of some samples (e.g. a cross-validation fold)."""
        return _Subset(self, list(indices))

    def groups(self) -> list[str] | None:
        """The cross-validation group of every image, by :attr:`group_rule`.

        None when the images are not grouped (no rule, or ``none``): each is its own.
        Subsets keep their parent's groups and :func:`concat` keeps each part's.
        """
        if self.group_rule is None or self.group_rule.kind == "none":
            return None
        return image_groups([self.annotation(i).file_name for i in range(len(self))],
                            self.group_rule)


@dataclass
class _Subset(Dataset):
    parent: Dataset
    indices: list[int]

    def __post_init__(self) -> None:
        self.name = f"{self.parent.name}[{len(self.indices)}]"
        self.group_rule = self.parent.group_rule

    def groups(self) -> list[str] | None:
        # the parent's groups, found over all of its images (a fold of walks stays grouped)
        keys = self.parent.groups()
        return None if keys is None else [keys[i] for i in self.indices]

    def __len__(self) -> int:
        return len(self.indices)

    def annotation(self, index: int) -> Annotation:
        return self.parent.annotation(self.indices[index])

    def image(self, index: int) -> np.ndarray:
        return self.parent.image(self.indices[index])

    def extras(self, index: int) -> dict[str, np.ndarray]:
        return self.parent.extras(self.indices[index])


@dataclass
class ListDataset(Dataset):
    """A data set held in memory, or with images produced by a callable.

    Parameters
    ----------
    annotations_ : list of Annotation
    images : list of ndarray, or callable ``index -> ndarray``
    name : str

    Examples
    --------
    >>> a = Annotation("a.png", 4, 3)
    >>> ds = ListDataset([a], [np.zeros((3, 4, 3), np.uint8)], name="tiny")
    >>> len(ds), ds[0].image.shape
    (1, (3, 4, 3))
    """

    annotations_: list[Annotation]
    images: list[np.ndarray] | Callable[[int], np.ndarray]
    name: str = "memory"
    extras_: list[dict[str, np.ndarray]] | None = field(default=None)
    group_keys: list[str] | None = field(default=None)

    def __len__(self) -> int:
        return len(self.annotations_)

    def groups(self) -> list[str] | None:
        return list(self.group_keys) if self.group_keys is not None else super().groups()

    def annotation(self, index: int) -> Annotation:
        return self.annotations_[index]

    def image(self, index: int) -> np.ndarray:
        if callable(self.images):
            return self.images(index)
        return self.images[index]

    def extras(self, index: int) -> dict[str, np.ndarray]:
        return {} if self.extras_ is None else self.extras_[index]


def concat(datasets: Sequence[Dataset]) -> Dataset:
    """One data set of the images of ``datasets`` in order (one is returned as is).

    Annotations are read once (cheap, no image decoding); images are read from the
    part they belong to when asked, so nothing is copied into memory.

    Examples
    --------
    >>> a = ListDataset([Annotation("a.png", 4, 3)], [np.zeros((3, 4, 3), np.uint8)], name="a")
    >>> b = ListDataset([Annotation("b.png", 2, 2)], [np.ones((2, 2, 3), np.uint8)], name="b")
    >>> ab = concat([a, b])
    >>> len(ab), ab.name, ab.image(1).shape
    (2, 'a+b', (2, 2, 3))
    """
    if not datasets:
        raise WorkbenchError("concat needs at least one data set")
    if len(datasets) == 1:
        return datasets[0]
    index = [(k, i) for k, ds in enumerate(datasets) for i in range(len(ds))]
    anns = [datasets[k].annotation(i) for k, i in index]
    return ListDataset(anns, lambda j: datasets[index[j][0]].image(index[j][1]),
                       name="+".join(ds.name for ds in datasets),
                       group_keys=combined_groups(datasets))


@dataclass
class _Labelling(Dataset):
    parent: Dataset
    mapping: dict[str, str]  # source label -> class
    filter_boxes: bool

    def __post_init__(self) -> None:
        self.name = self.parent.name

    def __len__(self) -> int:
        return len(self.parent)

    def annotation(self, index: int) -> Annotation:
        ann = self.parent.annotation(index)
        boxes = ann.boxes if not self.filter_boxes else [
            replace(b, label=self.mapping[b.label]) for b in ann.boxes if b.label in self.mapping]
        if ann.labelled is None:
            labelled = set(self.mapping.values())
        else:  # a file that says what it labels: keep only what it and classes= both name
            labelled = {self.mapping[c] for c in ann.labelled if c in self.mapping}
        return replace(ann, boxes=boxes, labelled=sorted(labelled))

    def image(self, index: int) -> np.ndarray:
        return self.parent.image(index)

    def extras(self, index: int) -> dict[str, np.ndarray]:
        return self.parent.extras(index)


def labelling_only(dataset: Dataset, classes: Sequence[str] | dict[str, str], *,
                   filter_boxes: bool = False) -> Dataset:
    """The data set with its annotations marked as labelling only ``classes``.

    What ``classes=`` in a spec means: the set's images are exhaustively labelled
    for those classes and for no other (:attr:`Annotation.labelled`), so training
    takes no negatives of other classes from them and evaluation counts no false
    positives of other classes in them.

    Parameters
    ----------
    dataset : Dataset
    classes : list of class names, or a mapping ``source label -> class`` (the
        classes are its values). An annotation that already says what it labels
        keeps only the classes both name.
    filter_boxes : bool
        Also keep only the boxes of ``classes`` (renamed by the mapping), for
        loaders that do not filter themselves.

    Examples
    --------
    >>> from workbench.annotation import Box
    >>> a = Annotation("a.png", 9, 9, [Box(0, 0, 4, 4, "Exit_sign"), Box(5, 5, 4, 4, "door")])
    >>> ds = labelling_only(ListDataset([a], [np.zeros((9, 9, 3), np.uint8)]),
    ...                     {"Exit_sign": "sign"}, filter_boxes=True)
    >>> ann = ds.annotation(0)
    >>> [b.label for b in ann.boxes], ann.labelled, ann.labels("door")
    (['sign'], ['sign'], False)
    """
    mapping = dict(classes) if isinstance(classes, dict) else {c: c for c in classes}
    return _Labelling(dataset, mapping, filter_boxes)
