"""Teaching views of the detector: channels, pyramid, weak learners, detections.

Plain functions returning images or matplotlib figures; the notebook calls them.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from workbench.acf.channels import channel_names, compute_channels
from workbench.acf.detect import Detector, base_channels
from workbench.acf.options import AcfOptions, PyramidOptions
from workbench.acf.pyramid import chns_pyramid
from workbench.annotation import Box
from workbench.imageio import as_rgb_uint8

__all__ = ["draw_detections", "plot_channels", "plot_pyramid", "plot_weak_learners",
           "plot_curves"]

_COLOURS = {"door": (255, 140, 0), "text": (0, 160, 255), "sign": (0, 200, 80)}


def draw_detections(image: np.ndarray, boxes: Sequence[Box], *, min_score: float = 0.0,
                    thickness: int = 2) -> np.ndarray:
    """The image with boxes and "Confidence = 0.9" labels (thesis figure 6.5 style).

    Returns
    -------
    (H, W, 3) uint8 RGB copy
    """
    out = as_rgb_uint8(image).copy()
    for b in boxes:
        if b.score is not None and b.score < min_score:
            continue
        c = _COLOURS.get(b.label, (255, 0, 255))
        x0, y0, x1, y1 = (int(round(v)) for v in b.xyxy)
        cv2.rectangle(out, (x0, y0), (x1, y1), c, thickness)
        text = b.label if b.score is None else f"{b.label} Confidence = {b.score:.2f}"
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        ty = max(y0, th + 4)
        cv2.rectangle(out, (x0, ty - th - 4), (x0 + tw + 4, ty), c, -1)
        cv2.putText(out, text, (x0 + 2, ty - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                    cv2.LINE_AA)
    return out


def plot_channels(image: np.ndarray, *, options: AcfOptions | None = None):
    """The ten aggregated channels of an image (Dollár et al. 2014, figure 2)."""
    import matplotlib.pyplot as plt

    o = options or AcfOptions()
    chns = compute_channels(image, options=o.channels)
    names = channel_names(o.channels)
    fig, axes = plt.subplots(2, 6, figsize=(14, 4.5))
    axes = axes.ravel()
    axes[0].imshow(as_rgb_uint8(image))
    axes[0].set_title("image")
    for k in range(chns.shape[0]):
        axes[k + 1].imshow(chns[k], cmap="gray")
        axes[k + 1].set_title(names[k], fontsize=8)
    for ax in axes:
        ax.axis("off")
    fig.tight_layout()
    return fig


def plot_pyramid(image: np.ndarray, *, channel: int = 3, min_ds: tuple[int, int] = (32, 32),
                 options: AcfOptions | None = None, levels: Sequence[int] = (1, 3, 5, 7)):
    """Exact vs power-law approximated channels at the same scales, side by side."""
    import matplotlib.pyplot as plt

    o = options or AcfOptions()
    approx = chns_pyramid(image, min_ds=min_ds, channel_options=o.channels, options=o.pyramid)
    exact = chns_pyramid(image, min_ds=min_ds, channel_options=o.channels,
                         options=PyramidOptions(**{**o.pyramid.__dict__, "n_approx": 0}))
    levels = [lv for lv in levels if lv < len(approx.data)]
    fig, axes = plt.subplots(2, len(levels), figsize=(3.2 * len(levels), 5.5), squeeze=False)
    for j, lv in enumerate(levels):
        a, e = approx.data[lv][channel], exact.data[lv][channel]
        vmax = float(max(a.max(), e.max(), 1e-6))
        axes[0, j].imshow(e, cmap="gray", vmin=0, vmax=vmax)
        axes[0, j].set_title(f"exact, scale {approx.scales[lv]:.2f}", fontsize=9)
        kind = "computed" if approx.exact[lv] else "approximated"
        rel = float(np.abs(a - e).mean() / max(e.mean(), 1e-9))
        axes[1, j].imshow(a, cmap="gray", vmin=0, vmax=vmax)
        axes[1, j].set_title(f"{kind}, mean rel. diff {rel:.2f}", fontsize=9)
    for ax in axes.ravel():
        ax.axis("off")
    fig.tight_layout()
    return fig


def plot_weak_learners(detector: Detector, *, model: int = 0, n: int = 10):
    """The features of the first ``n`` trees drawn on the model window, per channel."""
    import matplotlib.pyplot as plt

    m = detector.models[model]
    copts = detector.options.channels
    base = channel_names(copts, base_channels(detector.options, detector.prior) - copts.n_channels)
    if detector.filters is None:
        sh, names = copts.shrink, base
    else:  # LDCF: channel f * C + c is channel c through filter f, at 2 * shrink
        sh = 2 * copts.shrink
        names = [f"{b} * filter {f}" for f in range(detector.filters.shape[1]) for b in base]
    mh, mw = m.spec.model_ds_pad[0] // sh, m.spec.model_ds_pad[1] // sh
    n_ch = int(m.trees.fids.max()) // (mh * mw) + 1 if m.trees.n_weak else 1
    n_ch = max(n_ch, len(names))
    names = names + [f"channel {c}" for c in range(len(names), n_ch)]
    counts = np.zeros((n_ch, mh, mw))
    for t in range(min(n, m.trees.n_weak)):
        for f in m.trees.fids[t]:
            c, rem = divmod(int(f), mh * mw)
            counts[c, rem // mw, rem % mw] += 1
    fig, axes = plt.subplots(1, n_ch, figsize=(1.3 * n_ch, 3.2))
    for c in range(n_ch):
        axes[c].imshow(counts[c], cmap="hot", vmin=0, vmax=max(counts.max(), 1))
        axes[c].set_title(names[c], fontsize=7)
        axes[c].axis("off")
    fig.suptitle(f"{m.spec.label} model {model}: features of the first {n} trees "
                 f"({mw}x{mh} cells)", fontsize=9)
    return fig


def plot_curves(results: dict):
    """Precision-recall and miss-rate-vs-FPPI curves of ``evaluate_detector`` results."""
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for label, e in results.items():
        if len(e.recall):
            ax1.plot(e.recall, e.precision, label=f"{label} AP={e.ap_voc:.2f}")
            ax2.loglog(np.maximum(e.fppi, 1e-3), np.maximum(e.miss_rate, 1e-3),
                       label=f"{label} LAMR={e.lamr:.2f}")
    ax1.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02),
            title="precision-recall")
    ax2.set(xlabel="false positives per image", ylabel="miss rate", xlim=(1e-2, 1e1),
            title="miss rate vs FPPI")
    ax1.legend()
    ax2.legend()
    fig.tight_layout()
    return fig
