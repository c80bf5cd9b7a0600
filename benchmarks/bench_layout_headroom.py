"""Where the layout error comes from: the scorer's ranking against the candidates' best.

K-fold cross-validation on Hedau's images (image ``i`` in fold ``i % K``, as
``workbench evaluate-layout --folds K``). For every test image the fold's model
ranks the candidates (``rank_candidates``: coarse-to-fine scoring plus the
refinement); the script prints, per fold and overall, the mean and median pixel
error of

- ``top1``: the box the recovery returns (the refined best candidate),
- ``oracle top-N``: the best of the refined box and the N best-scored candidates
  (pixel error measured on every second pixel),
- ``oracle all``: the best of all 4096 candidates (every fourth pixel),

and the ten worst images. ``--rerank`` also trains two re-rankers of the top
``--top`` candidates (gradient-boosted regression of each candidate's regret,
``HistGradientBoostingRegressor``; a pairwise logistic ranker on standardised
feature differences) on lists that are honest: the training images' lists come
from models fit without them (``--inner`` folds inside the training folds), so
their linear scores look like a test image's. It prints the re-ranked error
beside ``top1``.

Usage::

    python benchmarks/bench_layout_headroom.py [--data hedau:DIR] [--folds 5] [--limit N]
        [--candidates 0] [--rerank --inner 4 --top 32]

Slow: one model fit per fold (with ``--rerank`` ``1 + inner`` per fold); run it
under ``nice``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from workbench.layout.candidates import candidate_features_fast, label_grid
from workbench.layout.evaluate import layout_samples
from workbench.layout.options import LayoutOptions
from workbench.layout.recover import rank_candidates, surface_confidences
from workbench.layout.scoring import expand_features, grid_channels, grid_points
from workbench.layout.train import TrainOptions, fit_model, prepare_image
from workbench.metrics.layout import hedau_pixel_error


def _sub_error(vp, params, fields, stride):
    h, w = fields.shape
    ys, xs = np.mgrid[0:h:stride, 0:w:stride]
    lab = label_grid(vp, params, np.column_stack([xs.ravel(), ys.ravel()]).astype(float))
    g = fields[::stride, ::stride].ravel()
    m = (g >= 1) & (g <= 5)
    return ((lab != g[None]) & m[None]).sum(1) / g.size


def _record(p, fields, model, opts):
    w, h = p.size
    conf = surface_confidences(p.ctx, model, p.region_x)
    r = rank_candidates(p.vp_image, w, h, conf, p.ctx.line_maps, model.scorer, opts)
    top = r.order[: int(np.isfinite(r.scores).sum())]
    params = np.vstack([r.refined[None], r.cands.params[top]])
    lin = np.concatenate([[r.refined_score], r.scores[top]])
    ch = grid_channels(conf, p.ctx.line_maps, opts.scoring)
    feats = candidate_features_fast(p.vp_image, params, grid_points(w, h, opts.scoring), ch,
                                    (opts.scoring.grid_h, opts.scoring.grid_w))
    yy, xx = np.mgrid[0:h, 0:w]
    lm = label_grid(p.vp_image, r.refined[None],
                    np.column_stack([xx.ravel(), yy.ravel()]).astype(float))[0].reshape(h, w)
    return {"exact": hedau_pixel_error(lm, fields).error, "lin": lin, "feats": feats,
            "err": _sub_error(p.vp_image, params, fields, 2),
            "oracle_all": float(_sub_error(p.vp_image, r.cands.params, fields, 4).min())}


def _rerank_x(rec, top):
    f = rec["feats"][: top + 1].astype(np.float64)
    e = expand_features(f, 1)[:, f.shape[1]:]
    margin = rec["lin"][: top + 1] - rec["lin"][: top + 1].max()
    return np.column_stack([f, e, margin, f - f[:1], e - e[:1]])


def _rerankers(train_recs, top, seed):
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.linear_model import LogisticRegression

    xs = [_rerank_x(r, top) for r in train_recs]
    ys = [r["err"][: top + 1] for r in train_recs]
    hgb = HistGradientBoostingRegressor(max_iter=100, learning_rate=0.05, max_depth=3,
                                        min_samples_leaf=60, random_state=seed)
    hgb.fit(np.concatenate(xs), np.concatenate([y - y.min() for y in ys]))
    allx = np.concatenate(xs)
    mu, sd = allx.mean(0), allx.std(0) + 1e-6
    a, lab, wt = [], [], []
    for x, y in zip(xs, ys):
        z = (x - mu) / sd
        i, j = np.triu_indices(len(y), 1)
        d = y[i] - y[j]
        k = np.abs(d) > 0.005
        a.append(z[i[k]] - z[j[k]])
        lab.append((d[k] < 0).astype(int))
        wt.append(np.abs(d[k]))
    a, lab, wt = np.concatenate(a), np.concatenate(lab), np.concatenate(wt)
    pair = LogisticRegression(C=0.01, fit_intercept=False, max_iter=1000).fit(
        np.concatenate([a, -a]), np.concatenate([lab, 1 - lab]),
        sample_weight=np.concatenate([wt, wt]) / wt.mean())
    return {"rerank_hgb": lambda x: -hgb.predict(x),
            "rerank_pairwise": lambda x: ((x - mu) / sd) @ pair.coef_[0]}


def _fmt(v):
    v = np.asarray(v)
    return f"{100 * v.mean():6.2f} / {100 * np.median(v):6.2f}"


def main() -> int:
    root = Path(os.environ.get("SCENE_WORKBENCH_DATA",
                               Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=f"hedau:{root / 'hedau'}")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--candidates", type=int, default=TrainOptions().candidates_per_image,
                    help="TrainOptions.candidates_per_image (0: all)")
    ap.add_argument("--rerank", action="store_true")
    ap.add_argument("--inner", type=int, default=4)
    ap.add_argument("--top", type=int, default=32)
    args = ap.parse_args()
    from workbench.datasets import load

    t0 = time.perf_counter()
    opts = LayoutOptions()
    train = TrainOptions(candidates_per_image=args.candidates, reestimate=False)
    rng = np.random.default_rng(train.rng)
    samples = list(layout_samples(load(args.data)))
    if args.limit:
        samples = samples[: args.limit]
    names = [s[0] for s in samples]
    fields = [s[2] for s in samples]
    prepared = [prepare_image(im, f, lab, options=opts, n_keep=train.candidates_per_image,
                              rng=rng, name=n) for n, im, f, lab in samples]
    del samples
    print(f"{args.data}: {len(prepared)} images prepared in {time.perf_counter() - t0:.0f} s; "
          f"load average {os.getloadavg()[0]:.1f}; candidates per training image "
          f"{args.candidates or 'all'}", flush=True)
    rows = {}
    cols = ["top1", "oracle top5", "oracle top20", "oracle top128", "oracle all"]
    if args.rerank:
        cols += ["rerank_hgb", "rerank_pairwise"]
    print(f"{'fold':>4} {'n':>3}  " + "  ".join(f"{c:>15}" for c in cols) + "   (mean / median %)")
    for k in range(args.folds):
        trn = [i for i in range(len(prepared)) if i % args.folds != k and prepared[i] is not None]
        tst = [i for i in range(len(prepared)) if i % args.folds == k and prepared[i] is not None]
        model = fit_model([prepared[i] for i in trn], options=opts, train=train)
        recs = {i: _record(prepared[i], fields[i], model, opts) for i in tst}
        for i, r in recs.items():
            rows[i] = {"fold": k, "top1": r["exact"], "oracle all": r["oracle_all"],
                       **{f"oracle top{n}": float(r["err"][: n + 1].min()) for n in (5, 20, 128)}}
        if args.rerank:
            inner = []
            for j in range(args.inner):
                held = [i for n, i in enumerate(trn) if n % args.inner == j]
                m = fit_model([prepared[i] for n, i in enumerate(trn) if n % args.inner != j],
                              options=opts, train=train)
                inner += [_record(prepared[i], fields[i], m, opts) for i in held]
            for name, score in _rerankers(inner, args.top, train.rng).items():
                for i, r in recs.items():
                    rows[i][name] = float(r["err"][int(np.argmax(score(_rerank_x(r, args.top))))])
        print(f"{k:>4} {len(tst):>3}  " + "  ".join(
            f"{_fmt([rows[i][c] for i in tst]):>15}" for c in cols), flush=True)
    ok = sorted(rows)
    print(f"{'all':>4} {len(ok):>3}  " + "  ".join(
        f"{_fmt([rows[i][c] for i in ok]):>15}" for c in cols))
    top1 = np.array([rows[i]["top1"] for i in ok])
    worst = np.argsort(-top1)[:10]
    print(f"ten worst images (their share of the summed error {top1[worst].sum() / top1.sum():.2f};"
          f" mean without them {100 * np.delete(top1, worst).mean():.2f} %):")
    for w in worst:
        i = ok[w]
        print(f"  {names[i]:40s} fold {rows[i]['fold']}  top1 {100 * rows[i]['top1']:5.1f} %  "
              f"oracle top20 {100 * rows[i]['oracle top20']:5.1f} %  "
              f"oracle all {100 * rows[i]['oracle all']:5.1f} %")
    print(f"{len(prepared) - len(ok)} images without vanishing points; "
          f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
