"""``workbench reproduce``: run chapter 6 and write the report beside the thesis's numbers."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.experiments.cache import ResultCache
from workbench.experiments.chapter6 import (
    PRIORS,
    TRUE_LAYOUT_ROW,
    ReproduceOptions,
    build_tasks,
    estimated_cost,
    layout_tasks,
    needs_layouts,
    share_training,
    shared_result,
)
from workbench.experiments.parallel import run_tasks
from workbench.experiments.report import (
    Figure,
    Report,
    Table,
    curves_figure,
    software_versions,
    thesis_columns,
    write_report,
)
from workbench.metrics.bootstrap import (
    RankedMatches,
    ap_interval,
    paired_ap_difference,
    verdict,
)

__all__ = ["reproduce", "ReproduceResult"]

THESIS_COLS = ["thesis AP", "ours AP", "Δ AP", "thesis LAMR", "ours LAMR", "Δ LAMR"]


@dataclass
class ReproduceResult:
    """What a run produced: results per experiment and row, and the report paths."""

    results: dict[str, dict[str, Any]]
    report_md: Path
    report_html: Path
    seconds: float
    cache_hits: int
    cache_misses: int


def _ev(result: dict[str, Any], cls: str) -> dict[str, Any]:
    return result.get("per_class", {}).get(cls, {})


def _mean_ev(result: dict[str, Any]) -> tuple[float | None, float | None]:
    """Mean AP (VOC) and LAMR over the classes of one result."""
    evs = list(result.get("per_class", {}).values())
    aps = [e["ap_voc"] for e in evs if e.get("ap_voc") is not None]
    lamrs = [e["lamr"] for e in evs if e.get("lamr") is not None]
    return (float(np.mean(aps)) if aps else None, float(np.mean(lamrs)) if lamrs else None)


def _matches(result: dict[str, Any]) -> list[Any] | None:
    """The ranked matches of every class of one result, or None if one has none."""
    evs = list(result.get("per_class", {}).values())
    if not evs or any("matches" not in e for e in evs):
        return None
    return [RankedMatches.from_json(e["matches"]) for e in evs]


def ap_interval_of(result: dict[str, Any]) -> tuple[float, float] | None:
    """95 % bootstrap interval of a result's mean AP over its test images, or None
    (no ranked matches, no ground truth)."""
    m = _matches(result)
    if m is None:
        return None
    lo, hi = ap_interval(m)
    return None if not np.isfinite(lo) else (lo, hi)


def _interval_text(ci: tuple[float, float] | None) -> str | None:
    return None if ci is None else f"{ci[0]:.3f}–{ci[1]:.3f}"


def _feature_section(rows: dict[str, Any]) -> list[Any]:
    table = Table(
        "Feature extractors for label propagation (thesis 6.2.1)",
        ["detector", *THESIS_COLS, "propagation IoU", "drift px/frame", "train images"],
        [])
    for name, r in rows.items():
        ap, lamr = _mean_ev(r)
        thesis_row = {"exact": None}.get(name, name)
        table.rows.append([name, *thesis_columns("feature_extractors", thesis_row or "", ap, lamr),
                           r.get("mean_propagation_iou"), r.get("drift_px_per_frame_slope"),
                           r.get("n_train_images")])
    table.note = ("`exact` trains on the renderer's exact labels (perfect propagation). "
                  "OpenCV's wheels carry no SURF, so the thesis's SURF row has no counterpart; "
                  "FAST, ORB and SIFT are added.")
    fig = Figure("Precision-recall and miss rate per seed detector",
                 curves_figure("feature extractors", [(n, _ev(r, "door")) for n, r in
                                                       rows.items()]), "feature_extractors")
    return [table, fig]


def _training_size_section(rows: dict[str, Any]) -> list[Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.experiments.report import png_of

    table = Table("Effect of training size (thesis 6.2.2)",
                  ["thesis train images", "our train images", *THESIS_COLS, AP_CI_COL,
                   "train s"], [])
    sizes, aps, lamrs = [], [], []
    for name, r in rows.items():
        ap, lamr = _mean_ev(r)
        table.rows.append([name, r.get("n_train_images"),
                           *thesis_columns("training_size", name, ap, lamr),
                           _interval_text(ap_interval_of(r)), r.get("train_seconds")])
        sizes.append(int(r.get("n_train_images") or name))
        aps.append(np.nan if ap is None else ap)
        lamrs.append(np.nan if lamr is None else lamr)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(sizes, aps, "o-", label="AP (ours)")
    ax.plot(sizes, lamrs, "s-", label="LAMR (ours)")
    ax.set(xlabel="training images", ylabel="value", ylim=(0, 1.05),
           title="AP and LAMR against training size")
    ax.grid(alpha=0.3)
    ax.legend()
    table.note = " ".join(n for n in (CI_NOTE, _thin_note(rows)) if n)
    return [table, Figure("AP and LAMR against training size", png_of(fig), "training_size")]


def _scene_section(rows: dict[str, Any]) -> list[Any]:
    table = Table("Scene analysis + ACF (thesis 6.3)", ["case / prior", *THESIS_COLS,
                                                        AP_CI_COL, "train s", "detect s/img"],
                  [])
    figs = []
    for name, r in rows.items():
        ap, lamr = _mean_ev(r)
        table.rows.append([name, *thesis_columns("scene_analysis", name, ap, lamr),
                           _interval_text(ap_interval_of(r)), r.get("train_seconds"),
                           r.get("detect_seconds_per_image")])
    for case in sorted({n.split("/")[0] for n in rows}):
        curves = []
        for prior in (*PRIORS, TRUE_LAYOUT_ROW):
            r = rows.get(f"{case}/{prior}")
            if r:
                for cls, ev in r.get("per_class", {}).items():
                    curves.append((f"{prior} {cls}", ev))
        title = f"{case}: raw vs overlay vs prior" + (
            " vs prior on true layouts" if f"{case}/{TRUE_LAYOUT_ROW}" in rows else "")
        figs.append(Figure(title, curves_figure(case, curves), f"scene_{case}"))
    lead = ("The thesis reports only its 'scene analysis' (overlay) rows and the raw "
            "baseline for fully visible doors (fig. 6.6); 'prior' is ours: surface-label "
            "confidences as channels and windows gated to walls (softly: a window where the "
            "layout says the class cannot be keeps a quarter of its confidence). The "
            "findings also give "
            "what the gate adds: the same prior detector evaluated without it.")
    table.note = " ".join(n for n in (lead, CI_NOTE, _thin_note(rows), _views_note(rows),
                                      _aim_note(rows), _true_note(rows),
                                      _layout_model_note(rows)) if n)
    return [table, scene_findings(rows), *figs]


def _thin_note(rows: dict[str, Any]) -> str:
    """Which rows' detectors have thin-object models, for a table's note."""
    with_thin = [n for n, r in rows.items()
                 if isinstance(r, dict) and (r.get("thin") or {}).get("n_models")]
    if not with_thin:
        return ""
    stretch = rows[with_thin[0]]["thin"]["stretch"]
    return (f"Rows {', '.join(with_thin)} also have thin-object models: windows for the "
            f"doors seen nearly edge-on, trained and scanned on the image stretched "
            f"{stretch:g}x horizontally (AcfOptions.thin_stretch); their training is part "
            "of 'train s'.")


def _views_note(rows: dict[str, Any]) -> str:
    """Which rows' detectors also scan the wall views, for a table's note."""
    with_views = {n: r["wall_views"] for n, r in rows.items()
                  if isinstance(r, dict) and r.get("wall_views")}
    if not with_views:
        return ""
    names = ", ".join(f"{n} ({', '.join(c)})" for n, c in with_views.items())
    return (f"Rows {names} also scan the wall views for those classes: each wall of the "
            "recovered layout warped to a fronto-parallel view by its vanishing directions, "
            "the boxes mapped back and pooled with the image's (AcfOptions.wall_views); "
            "part of 'detect s/img'.")


def _aim_note(rows: dict[str, Any]) -> str:
    """Which rows train on plate and sign scenes aimed at both classes equally often."""
    balanced = [n for n, r in rows.items()
                if isinstance(r, dict) and "aim=balanced" in str(r.get("train", ""))]
    if not balanced:
        return ""
    return (f"Rows {', '.join(balanced)} train on scenes whose camera is aimed at a sign or a "
            "plate with equal chance (synthetic option aim=balanced; by default a sign is "
            "aimed at in about one scene in five); their test scenes are the preset's "
            "default.")


def _true_note(rows: dict[str, Any]) -> str:
    """What the ``prior-true`` rows are, for a table's note."""
    true = [n for n in rows if n.endswith(f"/{TRUE_LAYOUT_ROW}")]
    if not true:
        return ""
    return (f"Rows {', '.join(true)} are prior mode trained and tested on the renderer's "
            "exact layouts (its label maps) instead of recovered ones (reproduce "
            "--true-layouts). No photo has one, so they are never the best mode; they "
            "bound what the layout knowledge is worth, and their gap to the prior rows is "
            "what the layout recovery's errors cost. Their line channels still come from "
            "the image's own line segments, and their wall views (if any) are the true "
            "layout's walls warped by the vanishing directions of those segments.")


def _layout_model_note(rows: dict[str, Any]) -> str:
    """Which rows recover their layouts with a layout model of the run's own."""
    own = {n: r["layout_model"] for n, r in rows.items()
           if isinstance(r, dict) and isinstance(r.get("layout_model"), dict)
           and r["layout_model"].get("source") == "own"}
    if not own:
        return ""
    models = {m["fingerprint"]: m for m in own.values()}
    said = "; ".join(f"fingerprint {fp}, trained on {', '.join(map(str, m.get('data') or []))}"
                     for fp, m in models.items())
    return (f"Rows {', '.join(own)} recover their layouts with the run's own layout model "
            f"(reproduce --layout-model; {said}) instead of the shipped one, which was "
            "trained on Hedau's photos.")


#: Column of the 95 % bootstrap interval of a row's AP.
AP_CI_COL = "AP 95 % interval"
CI_NOTE = ("'AP 95 % interval': the 2.5 and 97.5 percentiles of the AP over 1000 draws of "
           "the test images with replacement (workbench.metrics.bootstrap; for several "
           "classes, of their mean AP). It is the spread the choice of test images causes, "
           "not the spread of training (another seed or other training scenes).")

#: The issue's targets for the scene-analysis rows: (minimum AP, maximum LAMR).
SCENE_TARGETS = {"doors-full": (0.99, 0.05), "doors-partial": (0.9, 0.3),
                 "text-sign": (0.95, 0.15)}


def scene_findings(rows: dict[str, Any], *, tolerance: float = 0.01) -> str:
    """Plain statements of what the layout knowledge did, computed from the rows.

    For each case: the AP change of ``overlay`` (the thesis's method) and ``prior``
    (ours) over ``raw``; what the ``prior`` mode's gating adds, from the same detector
    evaluated without it (``result["ungated"]``); with a ``prior-true`` row
    (``ReproduceOptions.true_layouts``) also its change over ``raw`` and over ``prior``
    (what the layout recovery's errors cost); and whether the best mode (of raw,
    overlay and prior: a photo has no true layout) meets the target of
    :data:`SCENE_TARGETS`. When both rows keep their ranked matches, the change is
    a gain or a loss only if its 95 % paired-bootstrap interval over the test images
    (:func:`workbench.metrics.bootstrap.paired_ap_difference`: both modes on the same
    draws) excludes 0, and otherwise "not resolved by the test set"; without them,
    only if it exceeds ``tolerance``. The best mode's AP comes with its own interval,
    and a missed target says whether it lies inside that interval. Nothing here is
    written by hand, so the report cannot claim a gain the run did not show.

    Examples
    --------
    >>> rows = {"doors-full/raw": {"per_class": {"door": {"ap_voc": 0.8, "lamr": 0.4}}},
    ...         "doors-full/overlay": {"per_class": {"door": {"ap_voc": 0.805, "lamr": 0.4}}}}
    >>> text = scene_findings(rows)
    >>> "overlay vs raw AP +0.005 (no change beyond ±0.01)" in text
    True
    >>> text.endswith("target AP ≥ 0.99, LAMR ≤ 0.05 not met.")
    True
    """
    parts = []
    for case in sorted({n.split("/")[0] for n in rows}):
        ev = {p: _mean_ev(rows[f"{case}/{p}"]) for p in PRIORS if f"{case}/{p}" in rows}
        if not ev:
            continue
        pairs = [("raw", mode, f"{mode} vs raw") for mode in ("overlay", "prior")]
        pairs += [("raw", TRUE_LAYOUT_ROW, "prior on true layouts vs raw"),
                  ("prior", TRUE_LAYOUT_ROW,
                   "true vs recovered layouts in prior mode (what the recovery's errors cost)")]
        compared = [(rows[f"{case}/{base}"], rows[f"{case}/{other}"], label)
                    for base, other, label in pairs
                    if f"{case}/{base}" in rows and f"{case}/{other}" in rows]
        for mode, label in (("prior", "prior's gating"),
                            (TRUE_LAYOUT_ROW, "the gating on true layouts")):
            r = rows.get(f"{case}/{mode}")
            if isinstance(r, dict) and r.get("ungated"):
                compared.append((r["ungated"], r, f"{label} (the same detector with vs "
                                                  "without its gate)"))
        words = [w for a, b, label in compared
                 if (w := _change(a, b, label, tolerance)) is not None]
        scored = [(ap, p) for p, (ap, _) in ev.items() if ap is not None]
        if scored:
            best_ap, best = max(scored)
            lamr = ev[best][1]
            target = SCENE_TARGETS.get(case)
            ci = ap_interval_of(rows[f"{case}/{best}"])
            text = f"best mode {best} AP {best_ap:.3f}" + (
                f" (95 % interval {ci[0]:.3f}–{ci[1]:.3f})" if ci else "") + (
                f", LAMR {lamr:.3f}" if lamr is not None else "")
            if target:
                met = best_ap >= target[0] and lamr is not None and lamr <= target[1]
                text += (f" — target AP ≥ {target[0]:g}, LAMR ≤ {target[1]:g} "
                         f"{'met' if met else 'not met'}")
                if not met and ci and best_ap < target[0]:
                    text += (" (the target AP lies inside the interval)" if ci[1] >= target[0]
                             else " (the target AP lies above the interval)")
            words.append(text)
        parts.append(f"{case}: " + "; ".join(words))
    return "Findings (computed from the table): " + ". ".join(parts) + "."


def _change(base: dict[str, Any], other: dict[str, Any], label: str,
            tolerance: float) -> str | None:
    """``label AP +d (95 % interval lo to hi: verdict)`` of row ``other`` over row ``base``.

    With both rows' ranked matches on the same test images the verdict is the paired
    bootstrap's; without them a change beyond ``tolerance`` is called a gain or a loss.
    None when either row has no AP.
    """
    a, b = _mean_ev(base)[0], _mean_ev(other)[0]
    if a is None or b is None:
        return None
    d = b - a
    ma, mb = _matches(base), _matches(other)
    if ma is not None and mb is not None and ma[0].n_images == mb[0].n_images:
        lo, hi = paired_ap_difference(ma, mb)
        return f"{label} AP {d:+.3f} (95 % interval {lo:+.3f} to {hi:+.3f}: {verdict(lo, hi)})"
    said = ("gain" if d > tolerance else "loss" if d < -tolerance
            else f"no change beyond ±{tolerance:g}")
    return f"{label} AP {d:+.3f} ({said})"


def _real_section(rows: dict[str, Any]) -> list[Any]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for name, r in rows.items():
        spec, prior, _ = name.rsplit("/", 2)
        groups.setdefault((spec, prior), []).append(r)
    table = Table("Real data, cross-validated (mean ± std over folds)",
                  ["data", "prior", "class", "AP (VOC)", "± AP", "LAMR", "± LAMR", "images"], [])
    gate_rows = False
    for (spec, prior), rs in groups.items():
        n = sum(r.get("n_test_images", 0) for r in rs)
        versions = [(prior, rs)]
        if rs and all(isinstance(r.get("ungated"), dict) for r in rs):
            versions.append((f"{prior}, gate off", [r["ungated"] for r in rs]))
            gate_rows = True
        for name, results in versions:
            classes = sorted({c for r in results for c in r.get("per_class", {})})
            table.rows += [[spec, name, cls, *_fold_stats(results, cls), n] for cls in classes]
    notes = [_folds_note([spec for spec, _ in groups]), _layout_model_note(rows)]
    if gate_rows:
        notes.insert(0, "'prior, gate off': the same fold detectors as the prior rows, "
                        "evaluated without the gating (AcfOptions.gate), so the two rows show "
                        "what the gate adds to the layout channels.")
    table.note = " ".join(n for n in notes if n)
    return [table]


def _folds_note(specs: list[str]) -> str:
    """How the real data were split: shuffled k-fold, or grouped by a spec's ``groups=``."""
    from urllib.parse import parse_qsl

    rules = {}
    for spec in dict.fromkeys(specs):  # the specs loaded already: read the option alone
        rule = dict(parse_qsl(spec.partition("?")[2])).get("groups", "none")
        if rule != "none":
            rules[spec] = rule
    if not rules:
        return ("Folds: shuffled k-fold over the images (no data set gives a groups= rule, "
                "so frames of one sequence can fall on both sides of a split).")
    named = ", ".join(f"{spec} by groups={rule}" for spec, rule in rules.items())
    return (f"Folds: grouped for {named}: every group of related images lies in one fold, so "
            "no test image has a near copy among its fold's training images "
            "(workbench.datasets.folds); other data sets shuffled k-fold.")


def _fold_stats(results: list[dict[str, Any]], cls: str) -> list[float | None]:
    """Mean and standard deviation over folds of a class's AP and LAMR."""
    out: list[float | None] = []
    for key in ("ap_voc", "lamr"):
        v = [r["per_class"][cls][key] for r in results
             if cls in r.get("per_class", {}) and r["per_class"][cls][key] is not None]
        out += [float(np.mean(v)) if v else None, float(np.std(v)) if v else None]
    return out


def _sample_figure(title: str, name: str, result: dict[str, Any]) -> Figure | None:
    """The first test images of a result with detections (thesis style) and ground truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.annotation import Box
    from workbench.datasets import load
    from workbench.experiments.report import png_of
    from workbench.viz import draw_boxes

    samples = result.get("samples") or []
    if not samples:
        return None
    ds = load(result["test"])
    fig, axes = plt.subplots(1, len(samples), figsize=(4 * len(samples), 3.2), squeeze=False)
    for ax, sample in zip(axes[0], samples):
        image = ds.image(sample["index"])
        gt = [Box(*b[:4], label=b[4]) for b in sample["gt"]]
        pred = [Box(*b[:4], label=b[4], score=b[5]) for b in sample["pred"][:5]]
        shown = draw_boxes(draw_boxes(image, gt, labels=False, colours={b.label: (0, 255, 0)
                                                                        for b in gt}), pred)
        ax.imshow(shown)
        ax.axis("off")
    fig.suptitle(f"{title} (green: ground truth; top 5 detections with confidence)")
    return Figure(title, png_of(fig), name)


def _samples_section(results: dict[str, dict[str, Any]]) -> list[Any]:
    items: list[Any] = []
    scene = results.get("scene_analysis", {})
    for row in ("doors-full/prior", "doors-partial/prior", "text-sign/prior"):
        if row in scene:
            fig = _sample_figure(f"Sample detections: {row}", "samples_" + row.replace("/", "_"),
                                 scene[row])
            if fig is not None:
                items.append(fig)
    return items


def _layout_section(seed: int, quick: bool) -> list[Any]:
    """Room layout recovery on a synthetic room: the thesis's figures 5.7 to 5.9."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.datasets import load
    from workbench.experiments.report import png_of
    from workbench.layout import recover
    from workbench.layout.plots import (
        plot_best_box,
        plot_candidate_grid,
        plot_surface_labels,
        plot_vanishing_lines,
    )
    from workbench.metrics import hedau_pixel_error

    size = "width=320&height=240" if quick else "width=640&height=480"
    room = load(f"synth:rooms?n=1&seed={seed + 7}&{size}")[0]
    layout = recover(room.image)
    if not layout.found:
        return [f"Layout recovery found no layout on the sample room: {layout.reason}"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    plot_vanishing_lines(axes[0], room.image, layout)
    plot_best_box(axes[1], room.image, layout)
    plot_surface_labels(axes[2], room.image, layout)
    for ax, t in zip(axes, ("vanishing lines by VP", "best box (fig. 5.8)",
                            "surface labels (fig. 5.9)")):
        ax.set_title(t)
        ax.axis("off")
    gt = room.annotation.layout.face_map(room.image.shape[1], room.image.shape[0])
    err = hedau_pixel_error(layout.label_map, gt).error
    grid = plot_candidate_grid(room.image, layout)
    timing = ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in layout.timings.items())
    return [Figure("Room layout recovery", png_of(fig), "layout_recovery"),
            Figure("Top candidates with scores (fig. 5.7)", png_of(grid), "layout_candidates"),
            f"Hedau pixel error on this room: {err:.3f}. Timings: {timing}."]


SECTIONS = {
    "feature_extractors": ("1. Feature extractors (6.2.1)", _feature_section),
    "training_size": ("2. Training size (6.2.2)", _training_size_section),
    "scene_analysis": ("3. Scene analysis + ACF (6.3)", _scene_section),
    "real_data": ("4. Real data", _real_section),
}


def _longest_first(tasks: list[Any], **kwargs: Any) -> list[Any]:
    """:func:`run_tasks` started in order of decreasing estimated cost; results in task order."""
    order = sorted(range(len(tasks)), key=lambda k: -estimated_cost(tasks[k]))
    out: list[Any] = [None] * len(tasks)
    for k, v in zip(order, run_tasks([tasks[k] for k in order], **kwargs)):
        out[k] = v
    return out


def reproduce(
    options: ReproduceOptions,
    out_dir: str | PathLike[str],
    *,
    cache_dir: str | PathLike[str] | None = None,
    n_jobs: int = 1,
    dask_address: str | None = None,
    progress: bool = True,
) -> ReproduceResult:
    """Run the selected experiments and write ``report.md`` and ``report.html``.

    Results are cached in ``cache_dir`` (default ``out_dir/cache``) by a hash of
    each task's configuration: an interrupted run resumes, a second run reuses
    what is unchanged.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    cache = ResultCache(out / "cache" if cache_dir is None else cache_dir)
    plan = build_tasks(options)
    # shared disk caches of the worker processes: layouts, and renderings of the
    # synthetic images (many tasks read the same generated data sets)
    context = {} if cache.folder is None else {
        "layout_cache": str(Path(cache.folder) / "layouts"),
        "render_cache": str(Path(cache.folder) / "renders")}
    # one task list over all experiments, so the workers stay busy to the end
    flat = [(experiment, name, replace(task, context={**task.context, **context}))
            for experiment, rows in plan.items() for name, task in rows]
    # rows that train the same detector (training size 900 = doors-full raw) train once
    tasks, refs = share_training([task for _, _, task in flat])
    # two stages: the layouts the overlay / prior tasks need are recovered first, in
    # chunks, beside the tasks that need none; then the layout-mode tasks read them
    # from the shared disk cache instead of each recovering the same images at once
    late = [i for i, t in enumerate(tasks) if context and needs_layouts(t)]
    early = [i for i, t in enumerate(tasks) if not (context and needs_layouts(t))]
    stage1 = [replace(t, context=context) for t in layout_tasks([tasks[i] for i in late])]
    values: list[Any] = [None] * len(tasks)
    run = dict(cache=cache, n_jobs=n_jobs, dask_address=dask_address, progress=progress)
    done = _longest_first(stage1 + [tasks[i] for i in early],
                          description="layouts + layout-free tasks", **run)
    layout_seconds = sum(float(v.get("seconds", 0.0)) for v in done[:len(stage1)])
    for i, v in zip(early, done[len(stage1):]):
        values[i] = v
    for i, v in zip(late, _longest_first([tasks[i] for i in late],
                                         description="layout-mode tasks", **run)):
        values[i] = v
    results: dict[str, dict[str, Any]] = {experiment: {} for experiment in plan}
    timings: dict[str, float] = dict.fromkeys(plan, 0.0)
    for (experiment, name, _), (j, test) in zip(flat, refs):
        v = shared_result(values[j], test)
        results[experiment][name] = v
        if isinstance(v, dict):
            timings[experiment] += float(v.get("task_seconds", 0.0))
    report = Report(
        "Scene Workbench: thesis chapter 6 reproduced",
        ("Each table puts the thesis's published value beside ours and the difference. "
         f"Run: {'quick' if options.quick else 'full'} sizes, seed {options.seed}. "
         "Synthetic data are generated by workbench.scene; real data as given."))
    for experiment, rows in results.items():
        heading, build = SECTIONS[experiment]
        report.sections.append((heading, build(rows)))
    samples = _samples_section(results)
    if samples:
        report.sections.append(("Sample detections", samples))
    report.sections.append(("Room layout recovery (thesis 5.3.1)",
                            _layout_section(options.seed, options.quick)))
    seconds = time.perf_counter() - t0
    report.sections.append(("Run", [
        Table("Timings", ["experiment", "seconds"], [[k, v] for k, v in timings.items()]
              + [["layout recovery (shared by overlay and prior)", layout_seconds],
                 ["total (wall)", seconds]]),
        Table("Software", ["package", "version"], [[k, v] for k, v in
                                                   software_versions().items()]),
        Table("Options", ["option", "value"], [[k, str(v)] for k, v in
                                               options.as_dict().items()]),
        f"Cache: {cache.hits} results reused, {cache.misses} computed.",
    ]))
    md, page = write_report(report, out)
    return ReproduceResult(results, md, page, seconds, cache.hits, cache.misses)
