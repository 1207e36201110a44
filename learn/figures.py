"""The figures of `crankcrack evaluate` (PNG, matplotlib Agg): ROC per depth band, probability of
detection with a90/95, depth parity with intervals, location confusion (also with mirror-image
webs merged), reliability diagram, AUC per speed bin."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from sklearn.metrics import roc_curve  # noqa: E402

from simulate.atomic import save_figure  # noqa: E402

from .metrics import pod_curve  # noqa: E402

DEPTH_BANDS = ((0.02, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.5))


def write_figures(out_dir: Path, methods: dict, t: dict, per_speed: list[dict], web_elements) -> list[Path]:
    cracked, depth = t["cracked"], t["depth"]
    model = methods["model"]
    paths = []

    fig, axes = plt.subplots(1, len(DEPTH_BANDS), figsize=(4 * len(DEPTH_BANDS), 3.6), sharey=True)
    for ax, (lo, hi) in zip(axes, DEPTH_BANDS):
        keep = ~cracked | ((depth >= lo) & (depth < hi))
        for name, m in methods.items():
            if cracked[keep].any():
                fpr, tpr, _ = roc_curve(cracked[keep], m.score[keep])
                ax.plot(fpr, tpr, label=name, lw=1.5 if name == "model" else 1.0)
        ax.plot([0, 1], [0, 1], "k:", lw=0.8)
        ax.set_title(f"a/h {lo:g}–{hi:g}")
        ax.set_xlabel("false-alarm rate")
    axes[0].set_ylabel("detection rate")
    _legend(axes[-1])
    paths.append(_save(fig, out_dir / "roc_by_depth.png"))

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, m in methods.items():
        fit = pod_curve(depth[cracked], m.decision[cracked])
        if fit is not None:
            ax.semilogx(100 * fit[0], fit[1], label=f"{name} (a90 = {100 * fit[2]:.1f}%)" if np.isfinite(fit[2]) else name)
    ax.axhline(0.9, color="k", lw=0.7, ls=":")
    ax.set_xlabel("crack depth a/h (%)")
    ax.set_ylabel("probability of detection at 1% false alarms")
    _legend(ax)
    paths.append(_save(fig, out_dir / "pod.png"))

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    c = cracked
    lo, hi = model.interval
    below = np.maximum(model.depth[c] - lo[c], 0.0)  # the median may sit at the clipped bound
    above = np.maximum(hi[c] - model.depth[c], 0.0)
    ax.errorbar(100 * depth[c], 100 * model.depth[c], yerr=[100 * below, 100 * above],
                fmt=".", ms=2, elinewidth=0.3, alpha=0.5)
    ax.plot([0, 50], [0, 50], "k:")
    ax.set_xlabel("true a/h (%)")
    ax.set_ylabel("predicted a/h (%), 90% interval")
    paths.append(_save(fig, out_dir / "depth_parity.png"))

    deep = cracked & (depth >= 0.2)
    n = len(web_elements)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, merged in zip(axes, (False, True)):
        true, pred = t["web"][deep], model.location[deep]
        labels = [str(e) for e in web_elements]
        if merged:  # mirror-image webs about the crank's middle: position i ↔ n − 1 − i
            true, pred = np.minimum(true, n - 1 - true), np.minimum(pred, n - 1 - pred)
            labels = [f"{web_elements[i]}/{web_elements[n - 1 - i]}" for i in range((n + 1) // 2)]
        k = len(labels)
        mat = np.zeros((k, k))
        for a, b in zip(true, pred):
            mat[a, b] += 1
        mat = mat / np.maximum(mat.sum(axis=1, keepdims=True), 1)
        ax.imshow(mat, vmin=0, vmax=1, cmap="Blues")
        ax.set_xticks(range(k), labels, rotation=45, fontsize=7)
        ax.set_yticks(range(k), labels, fontsize=7)
        ax.set_xlabel("predicted web")
        ax.set_ylabel("true web")
        ax.set_title("location, a/h ≥ 20%" + (" (mirror webs merged)" if merged else ""))
    paths.append(_save(fig, out_dir / "location_confusion.png"))

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    edges = np.linspace(0, 1, 11)
    for name, m in methods.items():
        if m.prob is None:
            continue
        which = np.clip(np.digitize(m.prob, edges[1:-1]), 0, 9)
        xs = [m.prob[which == b].mean() for b in range(10) if (which == b).any()]
        ys = [cracked[which == b].mean() for b in range(10) if (which == b).any()]
        ax.plot(xs, ys, "o-", ms=3, label=name)
    ax.plot([0, 1], [0, 1], "k:")
    ax.set_xlabel("predicted probability of a crack")
    ax.set_ylabel("observed frequency")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / "reliability.png"))

    fig, ax = plt.subplots(figsize=(5.5, 4))
    mids = [0.5 * sum(r["rpm"]) for r in per_speed]
    for name in methods:
        ax.plot(mids, [np.nan if r[name] is None else r[name] for r in per_speed], "o-", label=name)
    ax.set_xlabel("rpm (reported)")
    ax.set_ylabel("presence AUC, a/h ≥ 10%")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / "metrics_by_speed.png"))
    return paths


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
