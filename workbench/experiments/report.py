"""The reproduction report: thesis value | ours | difference, plots, versions.

Writes ``report.md`` (figures as PNG files beside it) and a self-contained
``report.html`` (figures embedded), both atomically; if writing fails (disk full,
permission denied) the files of this run are removed and a WorkbenchError says why.
"""

from __future__ import annotations

import base64
import html
import io
import platform
from collections.abc import Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import WorkbenchError
from workbench.experiments.thesis import thesis_value
from workbench.fileio import atomic_write_bytes, atomic_write_text

__all__ = ["Report", "Table", "Figure", "write_report", "software_versions"]


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[Any]]
    note: str = ""


@dataclass
class Figure:
    title: str
    png: bytes
    name: str


@dataclass
class Report:
    title: str
    intro: str
    sections: list[tuple[str, list[Table | Figure | str]]] = field(default_factory=list)


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "–" if not np.isfinite(v) else f"{v:.3f}"
    return str(v)


def diff(ours: float | None, theirs: float | None) -> float | None:
    """ours - theirs, or None when either is missing."""
    if ours is None or theirs is None:
        return None
    return float(ours) - float(theirs)


def thesis_columns(experiment: str, row: str, ap: float | None,
                   lamr: float | None) -> list[Any]:
    """``[thesis AP, our AP, diff, thesis LAMR, our LAMR, diff]`` for one row."""
    t = thesis_value(experiment, row)
    tap, tlamr = (t.ap, t.lamr) if t else (None, None)
    return [tap, ap, diff(ap, tap), tlamr, lamr, diff(lamr, tlamr)]


def software_versions() -> dict[str, str]:
    """Versions of Python and the libraries the results depend on."""
    import importlib.metadata as md

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("scene-workbench", "numpy", "scipy", "opencv-python-headless",
                "scikit-image", "scikit-learn", "numba"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def png_of(fig: Any) -> bytes:
    """A matplotlib figure as PNG bytes (the figure is closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def curves_figure(title: str, curves: Sequence[tuple[str, dict[str, Any]]]) -> bytes:
    """Precision-recall and miss-rate/FPPI plots side by side, drawn by :mod:`workbench.viz`
    (titled like the thesis's figures when there is one curve)."""
    import matplotlib

    matplotlib.use("Agg")
    from types import SimpleNamespace

    import matplotlib.pyplot as plt

    from workbench.viz import plot_miss_rate, plot_precision_recall

    def as_eval(name: str, ev: dict[str, Any]) -> SimpleNamespace:
        nan = float("nan")
        return SimpleNamespace(
            label=name, recall=np.asarray(ev.get("recall") or [], float),
            precision=np.asarray(ev.get("precision") or [], float),
            fppi=np.asarray(ev.get("fppi") or [], float),
            miss_rate=np.asarray(ev.get("miss_rate") or [], float),
            ap_voc=nan if ev.get("ap_voc") is None else ev["ap_voc"],
            lamr=nan if ev.get("lamr") is None else ev["lamr"])

    evals = [as_eval(n, ev) for n, ev in curves]
    panels = [plot_precision_recall(evals, ap="voc"), plot_miss_rate(evals, lamr="bbgt")]
    images = []
    for panel in panels:
        buf = io.BytesIO()
        panel.savefig(buf, format="png", dpi=90)
        images.append(plt.imread(io.BytesIO(buf.getvalue())))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, im in zip(axes, images):
        ax.imshow(im)
        ax.axis("off")
    fig.suptitle(title)
    return png_of(fig)


def _md_table(t: Table) -> str:
    lines = [f"**{t.title}**", "", "| " + " | ".join(t.columns) + " |",
             "|" + "---|" * len(t.columns)]
    lines += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in t.rows]
    if t.note:
        lines += ["", t.note]
    return "\n".join(lines) + "\n"


def _html_table(t: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in t.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in r) + "</tr>"
                   for r in t.rows)
    note = f"<p>{html.escape(t.note)}</p>" if t.note else ""
    return (f"<h3>{html.escape(t.title)}</h3><table><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>{note}")


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
        "padding:3px 8px;text-align:right}th{background:#eee}img{max-width:100%}")


def write_report(report: Report, out_dir: str | PathLike[str]) -> tuple[Path, Path]:
    """Write ``report.md`` (+ PNGs) and a self-contained ``report.html`` to ``out_dir``."""
    out = Path(out_dir)
    written: list[Path] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        md = [f"# {report.title}", "", report.intro, ""]
        body = [f"<h1>{html.escape(report.title)}</h1><p>{html.escape(report.intro)}</p>"]
        for heading, items in report.sections:
            md += [f"## {heading}", ""]
            body.append(f"<h2>{html.escape(heading)}</h2>")
            for item in items:
                if isinstance(item, Table):
                    md.append(_md_table(item))
                    body.append(_html_table(item))
                elif isinstance(item, Figure):
                    p = out / f"{item.name}.png"
                    atomic_write_bytes(p, item.png, keep_previous=False)
                    written.append(p)
                    md += [f"![{item.title}]({p.name})", ""]
                    b64 = base64.b64encode(item.png).decode()
                    body.append(f"<figure><img alt='{html.escape(item.title)}' "
                                f"src='data:image/png;base64,{b64}'><figcaption>"
                                f"{html.escape(item.title)}</figcaption></figure>")
                else:
                    md += [str(item), ""]
                    body.append(f"<p>{html.escape(str(item))}</p>")
        md_path = atomic_write_text(out / "report.md", "\n".join(md), keep_previous=False)
        written.append(md_path)
        page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
                f"{html.escape(report.title)}</title><style>{_CSS}</style></head><body>"
                + "".join(body) + "</body></html>")
        html_path = atomic_write_text(out / "report.html", page, keep_previous=False)
        return md_path, html_path
    except (OSError, WorkbenchError) as e:
        for p in written:
            try:
                p.unlink()
            except OSError:
                pass
        raise WorkbenchError(f"cannot write the report ({e}); partial files removed",
                             path=out) from e
