"""Several aspect-ratio models per class, clustered from the training boxes.

Real doors span w/h from about 0.1 to 0.8; one window shape caps recall near
0.8 at IoU 0.5 (a 0.4 window on a 0.15 door has IoU 0.375). Each class gets
1 to 6 models whose aspects are the k-means centres of ``log(w / h)``, as many
as needed for neighbouring centres to be at most 1.5x apart; every model has
the same area (``object_training_size`` squared).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import WorkbenchError

__all__ = ["ShapeSpec", "cluster_aspects", "shape_specs", "assign_shapes", "COVER_RATIO"]

#: Smallest box side, as a fraction of the window side, that ``cover`` lets a
#: window reach at scale 1 (IoU 0.64 on a centred box of the window's aspect).
COVER_RATIO: float = 0.8


@dataclass(frozen=True)
class ShapeSpec:
    """One detector window of a class.

    Attributes
    ----------
    label : str
    aspect : float, w / h of the object window
    model_ds : (h, w) int, object window in pixels
    model_ds_pad : (h, w) int, window with context in pixels (multiples of shrink)
    stretch : float, horizontal stretch of the image the window is scanned on (1: the
        image itself; > 1: a thin-object model, :mod:`workbench.acf.thin`); the
        window and aspect are in pixels of that stretched image
    """

    label: str
    aspect: float
    model_ds: tuple[int, int]
    model_ds_pad: tuple[int, int]
    stretch: float = 1.0


def _lloyd(la: np.ndarray, centres: np.ndarray, iterations: int = 50) -> np.ndarray:
    """Lloyd's k-means iterations in one dimension from the given centres."""
    centres = np.array(centres, float)
    for _ in range(iterations):
        assign = np.argmin(np.abs(la[:, None] - centres[None, :]), axis=1)
        new = np.array([la[assign == j].mean() if np.any(assign == j) else centres[j]
                        for j in range(len(centres))])
        if np.allclose(new, centres):
            break
        centres = new
    return centres


def cluster_aspects(
    aspects: np.ndarray, *, n_shapes: int | None = None, min_per_shape: int = 8,
    max_shapes: int = 6,
) -> tuple[np.ndarray, np.ndarray]:
    """k-means (Lloyd, quantile start) on ``log(aspect)``.

    Parameters
    ----------
    aspects : (n,) ndarray, w / h of the training boxes
    n_shapes : number of clusters; None = enough clusters that neighbouring centres
        differ by at most 1.5x over the 2-98 % range of the aspects (a window whose
        aspect is off by 1.5 / 2 = 1.22x from a centred box still has IoU 0.82, while
        one model over doors of w/h 0.1-0.8 caps IoU far below 0.5), at most
        ``max_shapes``; never more than ``n / min_per_shape``
    max_shapes : cap of the automatic number of clusters (6)

    Returns
    -------
    centres : (k,) ndarray, aspects (w / h) in increasing order
    assignment : (n,) int ndarray, cluster of each box

    Examples
    --------
    >>> aspects = np.array([0.2, 0.21, 0.19, 0.2, 0.6, 0.62, 0.6, 0.58] * 5)
    >>> c, a = cluster_aspects(aspects, n_shapes=2)
    >>> np.round(c, 2).tolist(), a[:8].tolist()
    ([0.2, 0.6], [0, 0, 0, 0, 1, 1, 1, 1])
    >>> len(cluster_aspects(aspects)[0])  # 0.2 to 0.6 is 3x: three models 1.44x apart
    3
    """
    la = np.log(np.asarray(aspects, float))
    n = len(la)
    if n == 0:
        raise WorkbenchError("cluster_aspects needs at least one box")
    if n_shapes is None:
        spread = float(np.percentile(la, 98) - np.percentile(la, 2))
        n_shapes = int(np.clip(np.ceil(spread / np.log(1.5) - 1e-9), 1, max_shapes))
    k = int(max(1, min(n_shapes, n // max(min_per_shape, 1), len(np.unique(la)))))
    centres = _lloyd(la, np.quantile(la, (np.arange(k) + 0.5) / k))
    # quantile starts on tied aspects can give equal centres or empty clusters: move
    # such a centre to the box farthest from its centre and iterate again, so that no
    # two models are the same window and the outliers get a model of their own
    for _ in range(k):
        assign = np.argmin(np.abs(la[:, None] - centres[None, :]), axis=1)
        used = np.zeros(k, bool)
        used[assign] = True
        _, first = np.unique(np.round(centres, 9), return_index=True)
        dup = np.ones(k, bool)
        dup[first] = False
        bad = np.nonzero(dup | ~used)[0]
        if len(bad) == 0:
            break
        far = np.abs(la - centres[assign])
        if far.max() <= 1e-9:
            break
        centres[bad[0]] = la[int(np.argmax(far))]
        centres = _lloyd(la, centres)
    centres = np.unique(np.round(centres, 9))
    assign = np.argmin(np.abs(la[:, None] - centres[None, :]), axis=1)
    centres = centres[np.unique(assign)]
    assign = np.argmin(np.abs(la[:, None] - centres[None, :]), axis=1)
    return np.exp(centres), assign


def shape_specs(
    label: str,
    wh: np.ndarray,
    *,
    shrink: int = 4,
    object_training_size: int | None = None,
    model_ds: tuple[int, int] | None = None,
    pad_frac: float = 0.15,
    n_shapes: int | None = None,
    cover: float | None = None,
    min_per_shape: int = 8,
    ldcf: bool = False,
) -> tuple[list[ShapeSpec], np.ndarray]:
    """The aspect models of one class from its training box sizes.

    Parameters
    ----------
    wh : (n, 2) ndarray, box widths and heights in pixels
    object_training_size : side of a square of the models' area, pixels; None = the
        10th percentile of the boxes' ``sqrt(w h)``, lowered to the cover rule below,
        clipped to [20, 48]
    cover : fraction of the boxes a window must reach at scale 1, or None
        (``AcfOptions.window_cover``). A window of side ``s`` overlaps a centred
        box of side ``b < s`` by IoU ``(b / s)^2``, under 0.5 for ``b < 0.71 s``, and
        no pyramid level is larger than the image: with ``cover`` the side is at most
        the ``1 - cover`` quantile of ``sqrt(w h)`` divided by :data:`COVER_RATIO`
        (0.8, IoU 0.64 on a centred box of the model's aspect). Only used when
        ``object_training_size`` is None.
    min_per_shape : never more aspect models than boxes / this
        (``AcfOptions.min_shape_boxes``, 8)
    ldcf : bool
        LDCF channels (``AcfOptions.filters`` set) are at ``2 * shrink``: ``model_ds`` and
        ``model_ds_pad`` are then multiples of ``2 * shrink`` (a given ``model_ds`` is
        rounded up to them, the computed sizes are rounded to the nearest); False
        (default) keeps the multiples of ``shrink``.

    Two aspects may round to the same ``model_ds`` (aspects closer than the
    ``shrink`` grid resolves); both models are kept, as before: trained on
    different random feature subsets they are two chances to find an object, and
    merging them was not measurably better or worse (docs/acf.md, "Recall of signs
    and text plates").

    Returns
    -------
    specs : list of ShapeSpec, aspects increasing
    assignment : (n,) int ndarray, model of each box

    Examples
    --------
    >>> specs, _ = shape_specs("door", np.array([[40.0, 100.0]] * 6), object_training_size=48)
    >>> specs[0].model_ds, specs[0].model_ds_pad
    ((76, 32), (100, 48))
    """
    wh = np.asarray(wh, float).reshape(-1, 2)
    grid = 2 * shrink if ldcf else shrink
    if model_ds is not None:
        centres = np.array([model_ds[1] / model_ds[0]])
        assign = np.zeros(len(wh), np.int64)
        sizes = [tuple(int(v) if not ldcf else -(-int(v) // grid) * grid for v in model_ds)]
    else:
        centres, assign = cluster_aspects(wh[:, 0] / wh[:, 1], n_shapes=n_shapes,
                                          min_per_shape=min_per_shape)
        if object_training_size is None:
            sides = np.sqrt(wh[:, 0] * wh[:, 1])
            side = float(np.percentile(sides, 10))
            if cover is not None:
                side = min(side, float(np.quantile(sides, 1 - cover, method="lower"))
                           / COVER_RATIO)
            side = float(np.clip(side, 20, 48))
        else:
            side = float(object_training_size)
        sizes = []
        for a in centres:
            h = _round_to(side / np.sqrt(a), grid)
            w = _round_to(side * np.sqrt(a), grid)
            sizes.append((max(h, 2 * shrink), max(w, 2 * shrink)))
    specs = []
    for h, w in sizes:
        ph = h + 2 * grid * int(np.ceil(pad_frac * h / grid))
        pw = w + 2 * grid * int(np.ceil(pad_frac * w / grid))
        specs.append(ShapeSpec(label, float(w / h), (int(h), int(w)), (int(ph), int(pw))))
    return specs, assign


def assign_shapes(specs: list[ShapeSpec], wh: np.ndarray) -> np.ndarray:
    """Index of the spec whose aspect is nearest (in log) to each box ``wh (n, 2)``."""
    wh = np.asarray(wh, float).reshape(-1, 2)
    la = np.log(wh[:, 0] / wh[:, 1])
    centres = np.log([s.aspect for s in specs])
    return np.argmin(np.abs(la[:, None] - centres[None, :]), axis=1)


def _round_to(v: float, m: int) -> int:
    return int(max(m, m * round(v / m)))
