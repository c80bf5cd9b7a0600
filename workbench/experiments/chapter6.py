"""The experiments of the thesis's chapter 6 as task lists, at full or quick size.

=====================  =============================================  ==================
experiment             thesis                                         sizes (train/test)
=====================  =============================================  ==================
feature_extractors     6.2.1: labels propagated by a point tracker     130 / 50
                       seeded by Min. Eigenvalue, Harris, SURF
training_size          6.2.2: 130, 170, 300, 900 training images       N / 50
scene_analysis         6.3: doors fully / partially visible, text +    900/300, 500/150
                       signs; layout prior modes raw, overlay, prior
real_data              ours: the same comparison on real data sets,   k-fold
                       cross-validated
=====================  =============================================  ==================

Where the thesis labelled its training images with Harris-seeded propagation,
experiments 2 and 3 use the renderer's exact labels; experiment 1 measures what
propagation costs separately.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from workbench.datasets.folds import dataset_folds, kfold_indices
from workbench.errors import WorkbenchError
from workbench.experiments.detection import (
    LAYOUT_PRIORS,
    pin_layout_model,
    recover_layouts,
    train_and_evaluate,
)
from workbench.experiments.parallel import Task
from workbench.experiments.propagation import DETECTORS, propagate_train_and_evaluate

__all__ = ["EXPERIMENTS", "PRIORS", "TRUE_LAYOUT_ROW", "ReproduceOptions", "build_tasks",
           "kfold_indices", "estimated_cost", "layout_tasks", "needs_layouts", "share_training",
           "shared_result"]

EXPERIMENTS = ("feature_extractors", "training_size", "scene_analysis", "real_data")
PRIORS = ("raw", "overlay", "prior")
#: Name of the scene-analysis row of ``prior`` mode on the renderer's true layouts
#: (``ReproduceOptions.true_layouts``): not a mode a photo can have, so never a "best mode".
TRUE_LAYOUT_ROW = "prior-true"
THESIS_TRAIN_SIZES = (130, 170, 300, 900)
#: AcfOptions of the rendered-door experiments (training size, doors fully and partially
#: visible) under the run's ``acf`` overrides: thin-object models for the doors seen
#: nearly edge-on (:mod:`workbench.acf.thin`; 900 / 300 fully visible doors, ``raw``:
#: AP 0.925 -> 0.967 for 63 s more training). ``--acf '{"thin_stretch": null}'``
#: turns them off. Not for text + sign (plates and signs are not thin) nor real data
#: (no gain on the real doors, docs/acf.md "Eleventh session").
DOOR_ACF: dict[str, Any] = {"thin_stretch": 3.0}
#: AcfOptions of the text + sign experiment under the run's ``acf`` overrides: in
#: ``prior`` mode the detector also scans each wall warped to a fronto-parallel view
#: (:mod:`workbench.acf.wall_views`), where a plate or sign seen at an angle looks as
#: it does head-on (500 / 150 scenes: AP 0.822 -> 0.861, docs/acf.md "Twelfth
#: session"). Detection only: the training is the same. ``raw`` and ``overlay`` have no
#: views; ``--acf '{"wall_views": false}'`` turns them off. Not for doors (a loss on
#: rendered doors) nor real data (no change on the exit signs).
TEXT_SIGN_ACF: dict[str, Any] = {"wall_views": True, "wall_view_classes": ["text", "sign"]}
#: Preset options of the text + sign experiment's *training* scenes: the camera aimed at a
#: sign or a plate with equal chance (``aim=balanced``), where the preset's default aims
#: at one of the plan's objects, each equally likely, so at a sign in one scene in five
#: (125 sign boxes against 467 plates in 500 scenes). The test scenes stay the preset's
#: default. Measured on 450 fresh scenes (seeds 5000-7000) with three training seeds,
#: ``prior`` mode: mean AP 0.911 -> 0.920, higher in 8 of the 9 pairs, and the training
#: seeds' spread on a draw at most 0.015 instead of 0.043 (docs/acf.md, "Eighteenth
#: session").
TEXT_SIGN_TRAIN: dict[str, Any] = {"aim": "balanced"}


@dataclass(frozen=True)
class ReproduceOptions:
    """Sizes and seeds of one reproduction run.

    Attributes
    ----------
    quick : bool
        Small sizes for CI and a first look (every experiment still runs).
    seed : int
        Seed of the training data; test data use ``seed + 1000``.
    experiments : tuple of str
        Which of :data:`EXPERIMENTS` to run.
    real : tuple of str
        Dataset specs of real data for the ``real_data`` experiment.
    folds : int
        Cross-validation folds for real data: shuffled, or grouped by a spec's
        ``groups=`` rule (frames of one walk in one fold; :mod:`workbench.datasets.folds`).
    width, height : int
        Size of the synthetic images (the thesis's 640 x 480; quick runs use half).
    acf : dict
        :class:`workbench.acf.AcfOptions` overrides for every detector; the rendered-door
        experiments apply them over :data:`DOOR_ACF` (thin-object models), text + sign
        over :data:`TEXT_SIGN_ACF` (wall views in ``prior`` mode).
    true_layouts : bool
        Add to each scene-analysis case a row ``prior-true``: ``prior`` mode trained and
        tested on the renderer's exact layouts (label maps) instead of recovered ones.
        It bounds what the layout knowledge itself is worth, and its gap to ``prior``
        is what the layout recovery's errors cost. Off by default: one more training
        per case (about half an hour more of the full run on 2 cores).
    layout_model : str, optional
        A layout model file of one's own (``workbench train-layout``) that recovers the
        layouts of every ``overlay`` and ``prior`` row, synthetic and real, instead of
        the shipped model (trained on Hedau's photos). The tasks pin it by content
        (:func:`workbench.experiments.detection.pin_layout_model`).
    """

    quick: bool = False
    seed: int = 0
    experiments: tuple[str, ...] = EXPERIMENTS
    real: tuple[str, ...] = ()
    folds: int = 3
    width: int = 640
    height: int = 480
    acf: dict[str, Any] = field(default_factory=dict)
    true_layouts: bool = False
    layout_model: str | None = None

    def __post_init__(self) -> None:
        import difflib

        for e in self.experiments:
            if e not in EXPERIMENTS:
                hint = difflib.get_close_matches(e, EXPERIMENTS, n=1)
                raise WorkbenchError(
                    f"unknown experiment {e!r}"
                    + (f"; did you mean {hint[0]!r}?" if hint else "")
                    + f" (choose from {', '.join(EXPERIMENTS)})")
        if self.folds < 2:
            raise WorkbenchError(f"folds must be >= 2, got {self.folds}")

    @property
    def sizes(self) -> dict[str, Any]:
        if self.quick:
            return {"fe_sequences": 3, "fe_frames": 6, "fe_test": 12,
                    "train_sizes": (12, 18, 32, 48), "ts_test": 12,
                    "doors": (48, 16), "text_sign": (48, 16), "real_max": 48}
        return {"fe_sequences": 13, "fe_frames": 10, "fe_test": 50,
                "train_sizes": (130, 170, 300, 900), "ts_test": 50,
                "doors": (900, 300), "text_sign": (500, 150), "real_max": None}

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` of the synthetic images: half size in quick runs."""
        return (self.width // 2, self.height // 2) if self.quick else (self.width, self.height)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _synth(preset: str, n: int, seed: int, o: ReproduceOptions, **extra: Any) -> str:
    width, height = o.image_size
    q = "&".join([f"n={n}", f"seed={seed}", f"width={width}", f"height={height}"]
                 + [f"{k}={v}" for k, v in extra.items()])
    return f"synth:{preset}?{q}"


def build_tasks(o: ReproduceOptions) -> dict[str, list[tuple[str, Task]]]:
    """Task lists per experiment: ``{experiment: [(row name, Task), ...]}``."""
    s, acf, seed, test_seed = o.sizes, dict(o.acf), o.seed, o.seed + 1000
    door_acf = {**DOOR_ACF, **acf}
    # the recovered-layout rows' own layout model, pinned by content (None: the shipped one)
    own = {} if o.layout_model is None else {"layout_model": pin_layout_model(o.layout_model)}
    out: dict[str, list[tuple[str, Task]]] = {}
    if "feature_extractors" in o.experiments:
        n = s["fe_sequences"] * s["fe_frames"]
        seq = _synth("corridor", n, seed, o, frames_per_sequence=s["fe_frames"])
        test = _synth("corridor", s["fe_test"], test_seed, o, frames_per_sequence=s["fe_frames"])
        out["feature_extractors"] = [
            (d, Task("propagate", propagate_train_and_evaluate,
                     dict(sequences=seq, test=test, detector=d, classes=["door"], acf=acf,
                          seed=seed)))
            for d in ("exact", *DETECTORS)]
    if "training_size" in o.experiments:
        test = _synth("doors", s["ts_test"], test_seed, o, visibility="full")
        # rows are named by the thesis's sizes; quick runs train on smaller ones
        out["training_size"] = [
            (str(thesis_n), Task("detect", train_and_evaluate,
                                 dict(train=_synth("doors", n, seed, o, visibility="full"),
                                      test=test, classes=["door"], prior="raw",
                                      acf=door_acf, seed=seed)))
            for thesis_n, n in zip(THESIS_TRAIN_SIZES, s["train_sizes"])]
    if "scene_analysis" in o.experiments:
        rows = []
        cases = {
            "doors-full": ("doors", s["doors"], ["door"], {"visibility": "full"}, door_acf),
            "doors-partial": ("doors", s["doors"], ["door"], {"visibility": "partial"},
                              door_acf),
            "text-sign": ("plates-signs", s["text_sign"], ["text", "sign"], {},
                          {**TEXT_SIGN_ACF, **acf}),
        }
        train_extra = {"text-sign": TEXT_SIGN_TRAIN}
        for case, (preset, (ntr, nte), classes, extra, case_acf) in cases.items():
            train = _synth(preset, ntr, seed, o, **extra, **train_extra.get(case, {}))
            test = _synth(preset, nte, test_seed, o, **extra)
            for prior in PRIORS:
                rows.append((f"{case}/{prior}", Task(
                    "detect", train_and_evaluate,
                    dict(train=train, test=test, classes=classes, prior=prior, acf=case_acf,
                         seed=seed, **(own if prior in LAYOUT_PRIORS else {})))))
            if o.true_layouts:
                rows.append((f"{case}/{TRUE_LAYOUT_ROW}", Task(
                    "detect", train_and_evaluate,
                    dict(train=train, test=test, classes=classes, prior="prior",
                         acf=case_acf, seed=seed, layouts="annotation"))))
        out["scene_analysis"] = rows
    if "real_data" in o.experiments and o.real:
        from workbench.datasets import load

        rows = []
        for spec in o.real:
            ds = load(spec)
            n = len(ds) if s["real_max"] is None else min(len(ds), s["real_max"])
            classes = ds.classes
            if not classes:
                raise WorkbenchError(f"real data set {spec!r} has no labelled boxes")
            for k, (tr, te) in enumerate(dataset_folds(ds, o.folds, seed, n=n)):
                for prior in PRIORS:
                    rows.append((f"{spec}/{prior}/fold{k}", Task(
                        "detect", train_and_evaluate,
                        dict(train=spec, test=spec, classes=classes, prior=prior, acf=acf,
                             seed=seed, train_indices=tr, test_indices=te,
                             **(own if prior in LAYOUT_PRIORS else {})))))
        out["real_data"] = rows
    return out


def needs_layouts(task: Task) -> bool:
    """Whether ``task`` trains or evaluates a detector on recovered layouts (overlay, prior).

    A task on the annotations' layouts (``layouts="annotation"``, the ``prior-true``
    rows) recovers none.
    """
    return (task.function is train_and_evaluate and task.config.get("prior") in LAYOUT_PRIORS
            and task.config.get("layouts", "recover") == "recover")


def layout_tasks(tasks: list[Task], *, chunk: int = 50) -> list[Task]:
    """The layout stage of ``tasks``: every image a layout-mode task uses, once, in chunks.

    Each image (data set spec and index) appears in one chunk however many tasks
    use it; chunks of ``chunk`` images spread the recovery over the workers. Run
    them before the tasks (:func:`workbench.experiments.reproduce.reproduce` does)
    so the layout-mode tasks find every layout in the shared disk cache.
    """
    from workbench.datasets import load

    if chunk < 1:
        raise WorkbenchError(f"chunk must be >= 1, got {chunk}")
    # images per (spec, layout model): a layout is the model's, not only the image's
    images: dict[tuple[str, str], set[int]] = {}
    models: dict[str, dict[str, str] | None] = {}
    sizes: dict[str, int] = {}  # each spec loaded once, however many tasks use it
    for task in tasks:
        if not needs_layouts(task):
            continue
        model = task.config.get("layout_model")
        mkey = "" if model is None else model["fingerprint"]
        models[mkey] = model
        for role in ("train", "test"):
            spec, idx = task.config[role], task.config.get(f"{role}_indices")
            if idx is None:
                if spec not in sizes:
                    sizes[spec] = len(load(spec))
                idx = range(sizes[spec])
            images.setdefault((spec, mkey), set()).update(idx)
    out = []
    for (spec, mkey), idx in images.items():
        order = sorted(idx)
        own = {} if models[mkey] is None else {"layout_model": models[mkey]}
        for k in range(0, len(order), chunk):
            out.append(Task("layouts", recover_layouts,
                            dict(spec=spec, indices=order[k:k + chunk], **own)))
    return out


#: Configuration keys of a detection task that do not change the trained detector.
_TEST_KEYS = ("test", "test_indices", "also_test")


def share_training(tasks: list[Task]) -> tuple[list[Task], list[tuple[int, str | None]]]:
    """Merge detection tasks that train the same detector into one task.

    Two rows of different experiments may train on the same data with the same
    options and differ only in their test set: the training-size row of 900
    images and the scene-analysis row of fully visible doors in ``raw`` mode are
    one detector evaluated on 50 and on 300 test images. The merged task trains
    once and evaluates on every test set (``also_test``); training does not see
    the test data, so each row's figures are those of its own task.

    Returns
    -------
    unique : list of Task
        The tasks to run; merged ones carry ``also_test``.
    refs : list of (int, str or None)
        Per input task: the index of its task in ``unique`` and the test spec whose
        evaluation is its result (None: the task's own ``test``); see
        :func:`shared_result`.

    Examples
    --------
    >>> from workbench.experiments.detection import train_and_evaluate
    >>> a = Task("detect", train_and_evaluate, {"train": "A", "test": "T50", "seed": 0})
    >>> b = Task("detect", train_and_evaluate, {"train": "A", "test": "T300", "seed": 0})
    >>> unique, refs = share_training([a, b])
    >>> len(unique), unique[0].config["also_test"], refs
    (1, ['T300'], [(0, None), (0, 'T300')])
    """
    import json

    unique: list[Task] = []
    refs: list[tuple[int, str | None]] = []
    first: dict[str, int] = {}
    for task in tasks:
        c = task.config
        shareable = (task.function is train_and_evaluate and c.get("test_indices") is None
                     and not c.get("also_test"))
        key = json.dumps({k: v for k, v in c.items() if k not in _TEST_KEYS},
                         sort_keys=True, default=str) if shareable else None
        j = first.get(key) if key is not None else None
        if j is None or c["test"] == unique[j].config["test"]:
            if j is not None:  # the same task twice: run it once
                refs.append((j, None))
                continue
            if key is not None:
                first[key] = len(unique)
            refs.append((len(unique), None))
            unique.append(task)
            continue
        primary = unique[j]
        also = list(primary.config.get("also_test", []))
        if c["test"] not in also:
            also.append(c["test"])
        unique[j] = Task(primary.kind, primary.function, {**primary.config, "also_test": also},
                         primary.context)
        refs.append((j, c["test"]))
    return unique, refs


def shared_result(result: Any, test: str | None) -> Any:
    """The result of one row of :func:`share_training` from its task's result.

    ``test`` None: the task's own result (without the other rows' evaluations);
    otherwise the evaluation on ``test`` with the task's training figures. Its
    ``task_seconds`` is 0, so the experiment timings count the training once.
    """
    if not isinstance(result, dict):
        return result
    own = {k: v for k, v in result.items() if k != "also"}
    if test is None:
        return own
    return {**own, **result["also"][test], "test": test, "task_seconds": 0.0,
            "shared_training_with": result.get("test")}


#: Rough seconds per image of each kind of task, from the fourth session's full-size
#: run (training 900 doors ~0.6 s per image in ``raw`` mode, ~1.2x that in the layout
#: modes; detection ~0.2 s; one layout recovery ~0.25 s; propagation + training ~0.65 s;
#: thin-object models ~0.11 s per training image, twelfth session).
_SECONDS_PER_IMAGE = {"train": 0.6, "layout_train": 0.75, "test": 0.2, "layouts": 0.25,
                      "propagate": 0.65, "thin": 0.11}


def _spec_size(spec: str, indices: list[int] | None) -> int:
    """Images of a data set spec: the subset's size, else its ``n=`` (otherwise 100).

    Only an estimate for ordering tasks, so a spec that does not parse counts 100
    rather than failing here (it fails, with its message, when the task loads it).
    """
    from workbench.datasets.spec import parse_spec

    if indices is not None:
        return len(indices)
    try:
        n = parse_spec(spec).options.get("n", "")
    except WorkbenchError:
        return 100
    return int(n) if n.isdigit() else 100


def estimated_cost(task: Task) -> float:
    """A rough run time of ``task`` in seconds, to start the longest tasks first.

    With a few long tasks among many short ones, running them in the order given
    can leave one worker alone on a long task at the end of a stage; starting
    in order of decreasing cost (the LPT rule) keeps both workers busy. Only the
    order depends on this estimate, never a result.

    Examples
    --------
    >>> from workbench.experiments.detection import train_and_evaluate
    >>> small = Task("detect", train_and_evaluate, {"train": "synth:doors?n=130", "test": "x"})
    >>> big = Task("detect", train_and_evaluate, {"train": "synth:doors?n=900", "test": "x"})
    >>> estimated_cost(big) > estimated_cost(small)
    True
    """
    c, w = task.config, _SECONDS_PER_IMAGE
    if task.function is recover_layouts:
        return w["layouts"] * len(c["indices"])
    if task.function is propagate_train_and_evaluate:
        return w["propagate"] * (_spec_size(c["sequences"], None) + _spec_size(c["test"], None))
    if task.function is train_and_evaluate:
        per = w["layout_train"] if c.get("prior") in LAYOUT_PRIORS else w["train"]
        if (c.get("acf") or {}).get("thin_stretch") is not None:
            per += w["thin"]
        tests = _spec_size(c["test"], c.get("test_indices")) + sum(
            _spec_size(t, None) for t in c.get("also_test") or [])
        return per * _spec_size(c["train"], c.get("train_indices")) + w["test"] * tests
    return 0.0
