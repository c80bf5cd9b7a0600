"""``workbench reproduce``: the thesis's chapter 6 as one report."""

from __future__ import annotations

import argparse
import json
import os


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="run the thesis's chapter-6 experiments and write report.md / report.html",
        description="Regenerate the thesis's results (feature extractors, training size, "
                    "scene analysis + ACF, real data) beside the published numbers.")
    p.add_argument("--quick", action="store_true",
                   help="every experiment at small sizes (about 5 minutes on 2 cores)")
    p.add_argument("--out", default="out/reproduce", help="report folder (default %(default)s)")
    p.add_argument("--cache", default=None,
                   help="cache folder for intermediate results (default OUT/cache)")
    p.add_argument("--experiment", action="append", dest="experiments", default=None,
                   metavar="NAME", help="run only this experiment (repeatable): "
                   "feature_extractors, training_size, scene_analysis, real_data")
    p.add_argument("--data-real", action="append", default=[], metavar="SPEC",
                   help="a real data set for the real_data experiment (repeatable), "
                        "e.g. yolo:../shared/data/doordetect")
    p.add_argument("--folds", type=int, default=3, help="cross-validation folds for real data")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="local worker processes (joblib)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the tasks on an existing Dask scheduler instead")
    p.add_argument("--acf", default=None, metavar="JSON",
                   help='AcfOptions overrides for every detector, e.g. \'{"n_jitter": 12}\' '
                        "(default: the toolbox's options; the rendered-door rows add "
                        'thin-object models, \'{"thin_stretch": null}\' turns them off; the '
                        "text + sign prior row scans the wall views, "
                        '\'{"wall_views": false}\' turns them off)')
    p.add_argument("--true-layouts", action="store_true",
                   help="add a 'prior-true' row to each scene-analysis case: prior mode on "
                        "the renderer's exact layouts instead of recovered ones, what the "
                        "layout knowledge is worth when the layout is right (one more "
                        "training per case)")
    p.add_argument("--layout-model", default=None, metavar="MODEL",
                   help="a layout model of your own (.npz of `workbench train-layout`, e.g. "
                        "trained on rendered rooms) that recovers the layouts of every "
                        "overlay and prior row instead of the shipped model")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def _acf_overrides(text: str | None) -> dict:
    """The ``--acf`` JSON object, checked by building the AcfOptions it describes."""
    from workbench.errors import WorkbenchError
    from workbench.experiments.detection import acf_options

    if not text:
        return {}
    try:
        acf = json.loads(text)
    except json.JSONDecodeError as e:
        raise WorkbenchError(f"--acf is not JSON ({e.msg}): {text!r}") from e
    if not isinstance(acf, dict):
        raise WorkbenchError(f'--acf must be a JSON object like {{"n_jitter": 12}}, got {text!r}')
    try:
        acf_options(acf)
    except TypeError as e:
        raise WorkbenchError(f"--acf names an option AcfOptions does not have: {e}") from e
    return acf


def run(args: argparse.Namespace) -> int:
    from workbench.experiments import EXPERIMENTS, ReproduceOptions, reproduce
    from workbench.runtime import tune_process

    tune_process()  # this process runs the tasks itself when --jobs is 1
    experiments = tuple(args.experiments) if args.experiments else EXPERIMENTS
    options = ReproduceOptions(quick=args.quick, seed=args.seed, experiments=experiments,
                               real=tuple(args.data_real), folds=args.folds,
                               acf=_acf_overrides(args.acf), true_layouts=args.true_layouts,
                               layout_model=args.layout_model)
    result = reproduce(options, args.out, cache_dir=args.cache, n_jobs=args.jobs,
                       dask_address=args.dask, progress=not args.no_progress)
    summary = {
        "report_md": str(result.report_md),
        "report_html": str(result.report_html),
        "seconds": round(result.seconds, 1),
        "cache_hits": result.cache_hits,
        "cache_misses": result.cache_misses,
        "experiments": {
            e: {row: {c: {"ap_voc": ev.get("ap_voc"), "lamr": ev.get("lamr")}
                      for c, ev in r.get("per_class", {}).items()}
                for row, r in rows.items()}
            for e, rows in result.results.items()},
    }
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"report: {result.report_md} and {result.report_html} "
              f"({result.seconds:.0f} s, {result.cache_hits} cached results reused)")
    return 0
