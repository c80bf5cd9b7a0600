"""The ``--against`` output of ``evaluate-detector`` and ``evaluate-boxes``: two
detectors on the same images, compared by the paired bootstrap
(:func:`workbench.metrics.bootstrap.compare_evaluations`)."""

from __future__ import annotations

from typing import Any

from workbench.metrics.bootstrap import LEVEL, N_BOOT, compare_evaluations


def compare(a: dict[str, Any], b: dict[str, Any], name_a: str, name_b: str
            ) -> dict[str, Any]:
    """JSON-ready comparison of the evaluations ``a`` (of ``name_a``) and ``b``."""
    out = compare_evaluations(a, b)

    def rounded(row: dict[str, Any]) -> dict[str, Any]:
        return {k: ([round(v, 6) for v in x] if isinstance(x, list)
                    else round(x, 6) if isinstance(x, float) else x) for k, x in row.items()}

    return {"a": name_a, "b": name_b, "draws": N_BOOT, "level": LEVEL,
            "classes": {c: rounded(r) for c, r in out["classes"].items()},
            "mean": rounded(out["mean"])}


def print_comparison(comparison: dict[str, Any]) -> None:
    """The comparison as a table: each class, then the mean over them."""
    print(f"\nB = {comparison['b']} against A = {comparison['a']}: AP (VOC) B - A, "
          f"{comparison['level'] * 100:g} % interval of the paired bootstrap over the images "
          f"({comparison['draws']} draws, both on the same draws)")
    print(f"{'class':<20} {'AP A':>6} {'AP B':>6} {'B - A':>7} {'interval':>17}  verdict")
    rows = {**comparison["classes"], "(mean)": comparison["mean"]}
    for c, r in rows.items():
        lo, hi = r["difference_95"]
        print(f"{c:<20} {r['ap_a']:6.3f} {r['ap_b']:6.3f} {r['difference']:+7.3f} "
              f"{f'{lo:+.3f} to {hi:+.3f}':>17}  {r['verdict']}")
