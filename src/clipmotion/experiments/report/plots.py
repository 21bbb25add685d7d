"""The report's figures: success curves per task, the aggregate IQM, performance profiles."""

from __future__ import annotations

import math
from pathlib import Path

from clipmotion.experiments.report.anchors import ANCHOR_ALGOS, ANCHOR_LABEL, anchor_curve
from clipmotion.experiments.report.stats import TAUS, Aggregate, GroupStats, Profile
from clipmotion.experiments.report.style import (
    REWARD_LABEL,
    fmt_samples,
    line_style,
    order_rewards,
    reward_color,
    samples_formatter,
)


def _pyplot():
    """``matplotlib.pyplot`` on the file-only Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Write a figure as a PNG (110 dpi) and free it."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_curves(stats: list[GroupStats], out: Path, anchors: Path | None, metric: str) -> Path:
    plt = _pyplot()

    tasks = sorted({s.task for s in stats})
    cols = min(3, len(tasks))
    rows = math.ceil(len(tasks) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    xmax = max(s.points.max() for s in stats)
    for ax, task in zip(axes.ravel(), tasks, strict=False):
        mine = {s.reward: s for s in stats if s.task == task}
        for i, s in enumerate(mine[r] for r in order_rewards(mine)):
            style = line_style(s.reward, i)
            (line,) = ax.plot(s.points, s.mean, label=REWARD_LABEL.get(s.reward, s.reward), **style)
            # the band in the line's own colour (a reward without a fixed colour takes the next of the cycle)
            ax.fill_between(s.points, s.lo, s.hi, color=line.get_color(), alpha=0.2, linewidth=0)
        for algo, marker in zip(ANCHOR_ALGOS, ("x", "+"), strict=True):
            curve = anchor_curve(algo, task, anchors)
            if curve is not None:  # their measured points only: no line into the gaps between them
                x, y = curve
                keep = x <= xmax * 1.04
                ax.plot(x[keep], y[keep], ls="none", color="grey", marker=marker, ms=6, mew=1.5,
                        label=f"{ANCHOR_LABEL[algo]} (published, Metaworld v2, agent steps ×2)")  # fmt: skip
        lo, hi = min(len(s.seeds) for s in mine.values()), max(len(s.seeds) for s in mine.values())
        ax.set_title(f"{task} ({lo if lo == hi else f'{lo}–{hi}'} seed{'s' if hi > 1 else ''})")
        ax.set_xlim(0, xmax * 1.04)
        ax.xaxis.set_major_formatter(samples_formatter())
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("environment samples")
        ax.set_ylabel("success rate")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(tasks) :]:
        ax.axis("off")
    handles, labels = {}, {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
            labels[lab] = lab
    fig.legend(handles.values(), labels.values(), loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"Success rate ({metric}): mean over seeds, 95% bootstrap interval")
    fig.tight_layout(rect=(0, 0.05 + 0.03 * math.ceil(len(labels) / 2), 1, 0.96))
    return _save(fig, out / "success_curves.png")


def plot_aggregate(aggs: list[Aggregate], out: Path) -> Path:
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(6, 4))
    for i, a in enumerate(aggs):
        style = line_style(a.reward, i)
        label = f"{REWARD_LABEL.get(a.reward, a.reward)} ({a.tasks} task{'s' if a.tasks != 1 else ''})"
        (line,) = ax.plot(a.points, a.iqm, label=label, **style)
        ax.fill_between(a.points, a.lo, a.hi, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_ylim(-0.03, 1.03)
    ax.xaxis.set_major_formatter(samples_formatter())
    ax.set_xlabel("environment samples")
    ax.set_ylabel("IQM success rate")
    ax.set_title("Aggregate over tasks: IQM, 95% stratified bootstrap (rliable)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out / "aggregate_iqm.png")


def plot_profiles(profs: list[Profile], out: Path) -> Path:
    plt = _pyplot()
    from rliable import plot_utils

    fig, ax = plt.subplots(figsize=(6, 4))
    labels = {
        p.reward: f"{REWARD_LABEL.get(p.reward, p.reward)} ({p.runs} runs, {fmt_samples(p.samples)})" for p in profs
    }
    plot_utils.plot_performance_profiles(
        {labels[p.reward]: p.fraction for p in profs},
        TAUS,
        performance_profile_cis={labels[p.reward]: (p.lo, p.hi) for p in profs},
        colors={labels[p.reward]: reward_color(p.reward, i) for i, p in enumerate(profs)},
        ax=ax,
        xlabel=r"success rate $\tau$",
        ylabel=r"fraction of runs with success $> \tau$",
        labelsize="medium",
        ticklabelsize="medium",
    )
    ax.set_title("Performance profiles at the last common evaluation (rliable)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out / "performance_profiles.png")
