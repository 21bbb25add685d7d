"""The experiment report: success curves, aggregate IQM with stratified bootstrap, tables.

``clipmotion report RUNS_DIR`` reads every run folder below ``RUNS_DIR`` (a folder with
``config.json`` and ``metrics.csv``), groups the runs by (task, reward) over seeds and
writes ``REPORT.md`` with PNG plots next to it:

* per-task success-rate curves: mean over seeds and a 95% percentile-bootstrap interval
  of that mean (the paper's Figure 3), with the published TD-MPC2 and SAC curves as
  reference lines (Metaworld v2, agent steps x 2 = environment steps);
* an aggregate over tasks: the interquartile mean (IQM) of all (task, seed) scores with
  a 95% *stratified* bootstrap interval (seeds resampled within each task), the method
  of ``rliable`` (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical Precipice");
* samples needed to reach 80% success (first evaluation whose seed-mean is >= 0.8);
* a table of final success rates.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

SUCCESS_METRICS = ("success_rate", "success_rate_early")
"""``metrics.csv`` columns a report can plot: success at the 500-step horizon, or within 100."""
THRESHOLD = 0.8


class ReportError(ValueError):
    """A runs folder that cannot be reported on; the message names the file."""


@dataclass(frozen=True)
class Curve:
    """One run's success curve."""

    task: str
    reward: str
    seed: int
    samples: np.ndarray
    success: np.ndarray
    source: Path


@dataclass
class Group:
    """All seeds of one (task, reward)."""

    task: str
    reward: str
    curves: list[Curve] = field(default_factory=list)

    @property
    def seeds(self) -> list[int]:
        return sorted(c.seed for c in self.curves)

    def table(self) -> tuple[np.ndarray, list[np.ndarray]]:
        """Evaluation points and, at each, the success of the seeds that reached it."""
        points = sorted({int(s) for c in self.curves for s in c.samples})
        values = []
        for p in points:
            values.append(np.array([c.success[c.samples == p][0] for c in self.curves if p in c.samples]))
        return np.array(points), values


# ------------------------------------------------------------------ reading runs


def read_run(run: Path, metric: str = "success_rate") -> Curve:
    """One run folder's curve; a missing or malformed file is a :class:`ReportError`."""
    config_path, metrics_path = run / "config.json", run / "metrics.csv"
    try:
        config = json.loads(config_path.read_text())
    except FileNotFoundError:
        raise ReportError(f"{config_path}: missing (every run folder has config.json)") from None
    except json.JSONDecodeError as e:
        raise ReportError(f"{config_path}: not valid JSON: {e}") from None
    for key in ("task", "reward", "seed"):
        if key not in config:
            raise ReportError(f"{config_path}: no field {key!r}")
    if not metrics_path.is_file():
        raise ReportError(f"{metrics_path}: missing (the run has config.json but no metrics.csv)")
    with metrics_path.open(newline="") as f:
        reader = csv.DictReader(f)
        columns = reader.fieldnames or []
        if "samples" not in columns or metric not in columns:
            raise ReportError(f"{metrics_path}: needs columns 'samples' and {metric!r}, has {columns}")
        samples, success = [], []
        for line, row in enumerate(reader, start=2):
            try:
                samples.append(int(row["samples"]))
                success.append(float(row[metric]))
            except (TypeError, ValueError):
                raise ReportError(
                    f"{metrics_path}: line {line}: 'samples' must be an integer and {metric!r} a number, "
                    f"got {row.get('samples')!r}, {row.get(metric)!r}"
                ) from None
    s = np.array(success)
    if len(samples) != len(set(samples)) or any(b <= a for a, b in zip(samples, samples[1:], strict=False)):
        raise ReportError(f"{metrics_path}: 'samples' must strictly increase (one row per evaluation)")
    if len(s) and not np.all((s >= 0) & (s <= 1)):
        raise ReportError(f"{metrics_path}: {metric} must lie in [0, 1]")
    return Curve(str(config["task"]), str(config["reward"]), int(config["seed"]), np.array(samples), s, run)


def find_runs(root: Path) -> list[Path]:
    """Run folders below ``root``: folders holding a ``config.json`` and a ``metrics.csv``
    (or a ``config.json`` alone, so that a run missing its metrics is reported, not skipped)."""
    if not root.is_dir():
        raise ReportError(f"{root}: not a folder")
    runs = sorted({p.parent for p in root.rglob("config.json") if "checkpoints" not in p.parts})
    if not runs:
        raise ReportError(f"{root}: no run folders (folders with config.json and metrics.csv) below it")
    return runs


def load_groups(root: Path, metric: str = "success_rate") -> dict[tuple[str, str], Group]:
    if metric not in SUCCESS_METRICS:
        raise ReportError(f"unknown metric {metric!r}; allowed: {', '.join(SUCCESS_METRICS)}")
    groups: dict[tuple[str, str], Group] = {}
    for run in find_runs(Path(root)):
        c = read_run(run, metric)
        if len(c.samples) == 0:
            continue  # started, not yet evaluated
        g = groups.setdefault((c.task, c.reward), Group(c.task, c.reward))
        if c.seed in g.seeds:
            raise ReportError(f"{run}: a second run of {c.task} / {c.reward} / seed {c.seed}")
        g.curves.append(c)
    return groups


# ------------------------------------------------------------------ statistics


def iqm(scores: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% (25% trimmed from each end).

    Follows ``scipy.stats.trim_mean(x, 0.25)``: ``int(0.25 * n)`` values are cut from each
    end (for n < 4 nothing is cut, and the IQM is the mean).
    """
    x = np.sort(np.asarray(scores, dtype=float).ravel())
    if x.size == 0:
        raise ValueError("IQM of no scores")
    cut = int(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def bootstrap_mean_ci(values: np.ndarray, rng: np.random.Generator, reps: int = 2000, level: float = 0.95):
    """Percentile-bootstrap interval of the mean of ``values`` (one per seed)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return float(v[0]), float(v[0])
    means = v[rng.integers(0, v.size, (reps, v.size))].mean(axis=1)
    a = (1 - level) / 2
    return float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


def stratified_iqm_ci(
    per_task: Sequence[np.ndarray], rng: np.random.Generator, reps: int = 2000, level: float = 0.95
) -> tuple[float, float, float]:
    """IQM over all (task, seed) scores and its stratified-bootstrap interval.

    Each replicate resamples the seeds *within* each task with replacement and computes
    the IQM of the pooled scores, so every task keeps its weight.
    """
    tasks = [np.asarray(t, dtype=float) for t in per_task if len(t)]
    if not tasks:
        raise ValueError("no scores")
    point = iqm(np.concatenate(tasks))
    stats = np.empty(reps)
    for r in range(reps):
        stats[r] = iqm(np.concatenate([t[rng.integers(0, t.size, t.size)] for t in tasks]))
    a = (1 - level) / 2
    return point, float(np.quantile(stats, a)), float(np.quantile(stats, 1 - a))


def samples_to_reach(points: np.ndarray, means: np.ndarray, threshold: float = THRESHOLD) -> int | None:
    """First evaluation point whose mean success is >= ``threshold``; None if never."""
    hit = np.flatnonzero(np.asarray(means) >= threshold)
    return int(points[hit[0]]) if hit.size else None


@dataclass(frozen=True)
class GroupStats:
    task: str
    reward: str
    seeds: list[int]
    points: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n: np.ndarray
    final: np.ndarray
    """Each seed's last evaluated success."""
    final_samples: int
    to_threshold: int | None


def group_stats(g: Group, rng: np.random.Generator, reps: int = 2000) -> GroupStats:
    points, values = g.table()
    mean = np.array([v.mean() for v in values])
    cis = [bootstrap_mean_ci(v, rng, reps) for v in values]
    final = np.array([c.success[-1] for c in g.curves])
    return GroupStats(
        task=g.task,
        reward=g.reward,
        seeds=g.seeds,
        points=points,
        mean=mean,
        lo=np.array([c[0] for c in cis]),
        hi=np.array([c[1] for c in cis]),
        n=np.array([v.size for v in values]),
        final=final,
        final_samples=int(min(c.samples[-1] for c in g.curves)),
        to_threshold=samples_to_reach(points, mean),
    )


# ------------------------------------------------------------------ anchors


ANCHOR_ALGOS = ("tdmpc2", "sac")
ANCHOR_LABEL = {"tdmpc2": "TD-MPC2", "sac": "SAC"}


def anchor_curve(algo: str, task: str, anchors: Path | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """Mean published success over seeds against *environment* steps (agent steps x 2)."""
    base = task.removesuffix("-v3").removesuffix("-v2")
    root = anchors or Path(str(resources.files("clipmotion.experiments") / "anchors"))
    path = root / f"{algo}-{base}.csv"
    if not path.is_file():
        return None
    by_step: dict[int, list[float]] = defaultdict(list)
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            by_step[int(float(row["step"]))].append(float(row["success"]))
    steps = np.array(sorted(by_step))
    return steps * 2, np.array([np.mean(by_step[s]) for s in steps])


# ------------------------------------------------------------------ the report

REWARD_ORDER = ("motion-state", "motion-image", "zsrm", "default")
REWARD_LABEL = {
    "motion-state": "CLIP-Motion (state)",
    "motion-image": "CLIP-Motion (image)",
    "zsrm": "ZSRM",
    "default": "Metaworld default",
}
REWARD_COLOR = {"motion-state": "C0", "motion-image": "C2", "zsrm": "C3", "default": "C1"}
REWARD_MARKER = {"motion-state": "o", "motion-image": "s", "zsrm": "^", "default": "D"}


def _line_style(reward: str, i: int) -> dict[str, Any]:
    """Colour and marker of a reward's curve; markers shrink with the drawing order ``i``, so
    curves that coincide (all at 0, say) stay visible."""
    return {"color": REWARD_COLOR.get(reward), "marker": REWARD_MARKER.get(reward, "o"), "ms": max(7.0 - 1.5 * i, 2.5)}


def _order(rewards: Iterable[str]) -> list[str]:
    rewards = set(rewards)
    return [r for r in REWARD_ORDER if r in rewards] + sorted(rewards - set(REWARD_ORDER))


def _fmt_samples(n: int | None) -> str:
    if n is None:
        return "not reached"
    return f"{n / 1000:.0f}K" if n < 1_000_000 else f"{n / 1e6:.2f}M"


def _k_formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda x, _: f"{x / 1e6:g}M" if x >= 1e6 else f"{x / 1e3:g}K")


def plot_curves(stats: list[GroupStats], out: Path, anchors: Path | None, metric: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({s.task for s in stats})
    cols = min(3, len(tasks))
    rows = math.ceil(len(tasks) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    xmax = max(s.points.max() for s in stats)
    for ax, task in zip(axes.ravel(), tasks, strict=False):
        mine = {s.reward: s for s in stats if s.task == task}
        for i, s in enumerate(mine[r] for r in _order(mine)):
            style = _line_style(s.reward, i)
            ax.plot(s.points, s.mean, label=REWARD_LABEL.get(s.reward, s.reward), **style)
            ax.fill_between(s.points, s.lo, s.hi, color=style["color"], alpha=0.2, linewidth=0)
        for algo, style in zip(ANCHOR_ALGOS, (":", "--"), strict=True):
            curve = anchor_curve(algo, task, anchors)
            if curve is not None:
                x, y = curve
                keep = np.arange(len(x)) <= np.searchsorted(x, xmax)  # through the first point past xmax
                ax.plot(x[keep], y[keep], style, color="grey", lw=1.2, marker="x", ms=4,
                        label=f"{ANCHOR_LABEL[algo]} (published, Metaworld v2, agent steps ×2)")  # fmt: skip
        lo, hi = min(len(s.seeds) for s in mine.values()), max(len(s.seeds) for s in mine.values())
        ax.set_title(f"{task} ({lo if lo == hi else f'{lo}–{hi}'} seed{'s' if hi > 1 else ''})")
        ax.set_xlim(0, xmax * 1.04)
        ax.xaxis.set_major_formatter(_k_formatter())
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
    path = out / "success_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class Aggregate:
    reward: str
    points: np.ndarray
    iqm: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    tasks: int


def aggregate(stats: list[GroupStats], groups: dict[tuple[str, str], Group], rng, reps: int = 2000) -> list[Aggregate]:
    """IQM over tasks at each evaluation point every task of a reward reached."""
    out = []
    for reward in _order({s.reward for s in stats}):
        mine = [g for (t, r), g in groups.items() if r == reward]
        common = sorted(set.intersection(*(set(int(p) for p in g.table()[0]) for g in mine)))
        pts, vals, los, his = [], [], [], []
        for p in common:
            per_task = [g.table()[1][list(g.table()[0]).index(p)] for g in mine]
            point, lo, hi = stratified_iqm_ci(per_task, rng, reps)
            pts.append(p)
            vals.append(point)
            los.append(lo)
            his.append(hi)
        out.append(Aggregate(reward, np.array(pts), np.array(vals), np.array(los), np.array(his), len(mine)))
    return out


def plot_aggregate(aggs: list[Aggregate], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    shown = [a for a in aggs if len(a.points)]
    for i, a in enumerate(shown):
        style = _line_style(a.reward, i)
        label = f"{REWARD_LABEL.get(a.reward, a.reward)} ({a.tasks} task{'s' if a.tasks != 1 else ''})"
        ax.plot(a.points, a.iqm, label=label, **style)
        ax.fill_between(a.points, a.lo, a.hi, color=style["color"], alpha=0.2, linewidth=0)
    ax.set_ylim(-0.03, 1.03)
    ax.xaxis.set_major_formatter(_k_formatter())
    ax.set_xlabel("environment samples")
    ax.set_ylabel("IQM success rate")
    ax.set_title("Aggregate over tasks: IQM, 95% stratified bootstrap")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "aggregate_iqm.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(
    root: str | Path,
    out: str | Path | None = None,
    metric: str = "success_rate",
    anchors: str | Path | None = None,
    seed: int = 0,
    reps: int = 2000,
) -> Path:
    """Write ``REPORT.md`` and its PNGs into ``out`` (default: ``root``); returns the report path."""
    root = Path(root)
    out = Path(out) if out else root
    out.mkdir(parents=True, exist_ok=True)
    groups = load_groups(root, metric)
    if not groups:
        raise ReportError(f"{root}: no run has an evaluation yet")
    rng = np.random.default_rng(seed)
    stats = [group_stats(groups[k], rng, reps) for k in sorted(groups)]
    anchor_dir = Path(anchors) if anchors else None
    curves_png = plot_curves(stats, out, anchor_dir, metric)
    aggs = aggregate(stats, groups, rng, reps)
    agg_png = plot_aggregate(aggs, out)

    tasks = sorted({s.task for s in stats})
    rewards = _order({s.reward for s in stats})
    by = {(s.task, s.reward): s for s in stats}
    lines = [
        "# CLIP-Motion experiment report",
        "",
        f"Runs folder: `{root}` · metric: `{metric}` · {sum(len(s.seeds) for s in stats)} runs in "
        f"{len(stats)} (task, reward) groups. Intervals: 95% percentile bootstrap over seeds "
        f"({reps} replicates); with one seed the interval is the point itself.",
        "",
        f"![success curves]({curves_png.name})",
        "",
        "Grey lines: published TD-MPC2 (dotted) and SAC (dashed) curves from the TD-MPC2 repository, "
        "**Metaworld v2**, x-axis converted from agent steps (action repeat 2) to environment steps (×2).",
        "",
        "## Final success rate",
        "",
        "| task | " + " | ".join(REWARD_LABEL.get(r, r) for r in rewards) + " |",
        "|---|" + "---|" * len(rewards),
    ]
    for t in tasks:
        cells = []
        for r in rewards:
            s = by.get((t, r))
            if s is None:
                cells.append("—")
            else:
                lo, hi = bootstrap_mean_ci(s.final, rng, reps)
                n, at = len(s.seeds), _fmt_samples(s.final_samples)
                cells.append(f"{s.final.mean():.2f} [{lo:.2f}, {hi:.2f}] (n={n}, {at})")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"## Samples to reach {THRESHOLD:.0%} success (seed-mean)",
        "",
        "| task | " + " | ".join(REWARD_LABEL.get(r, r) for r in rewards) + " |",
        "|---|" + "---|" * len(rewards),
    ]
    for t in tasks:
        lines.append(
            f"| {t} | "
            + " | ".join(_fmt_samples(by[(t, r)].to_threshold) if (t, r) in by else "—" for r in rewards)
            + " |"
        )
    lines += [
        "",
        "## Aggregate over tasks (IQM, stratified bootstrap)",
        "",
        f"![aggregate]({agg_png.name})",
        "",
        "| reward | tasks | at samples | IQM [95% CI] |",
        "|---|---|---|---|",
    ]
    for a in aggs:
        if len(a.points):
            lines.append(
                f"| {REWARD_LABEL.get(a.reward, a.reward)} | {a.tasks} | {_fmt_samples(int(a.points[-1]))} | "
                f"{a.iqm[-1]:.2f} [{a.lo[-1]:.2f}, {a.hi[-1]:.2f}] |"
            )
    if len({a.tasks for a in aggs if len(a.points)}) > 1:
        lines += [
            "",
            "The rewards above were run on different numbers of tasks, so their IQMs average over "
            "different task sets; compare them per task in the tables above.",
        ]
    lines += ["", "## Runs", "", "| task | reward | seeds | evaluations |", "|---|---|---|---|"]
    for s in stats:
        lines.append(f"| {s.task} | {s.reward} | {', '.join(map(str, s.seeds))} | {len(s.points)} |")
    path = out / "REPORT.md"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path
