"""The experiment report: the paper's claim tested with rliable, curves, anchors, tables.

``clipmotion report RUNS_DIR`` reads every run folder below ``RUNS_DIR`` (a folder with
``config.json`` and ``metrics.csv``), groups the runs by (task, reward) over seeds and
writes ``REPORT.md`` with PNG plots next to it:

* the probability of improvement of every reward over Metaworld's default reward, with a
  95% stratified-bootstrap interval: the one number that answers the paper's claim;
* per-task success-rate curves: mean over seeds and a 95% bootstrap interval of that mean
  (the paper's Figure 3), with the published TD-MPC2 and SAC evaluations as markers at
  their measured points (Metaworld v2, agent steps x 2 = environment samples), and a
  table against them where our evaluations fall on the same environment samples;
* samples to 80% success per (task, reward), counting the seeds that never get there;
* an aggregate over tasks: the interquartile mean (IQM) with stratified bootstrap
  intervals, and performance profiles.

All statistics come from ``rliable`` (Agarwal et al. 2021, "Deep RL at the Edge of the
Statistical Precipice"), whose stratified bootstrap needs the same seeds on every task:
an aggregate uses the seeds common to the reward's tasks and says how many runs it left out.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from clipmotion.experiments.run_dir import MetricsError, read_metrics
from clipmotion.files import atomic_write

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


def config_value(config: dict[str, Any], field: str, source: Path) -> Any:
    """The value at a dotted path of a run's config (``agent.precision``); a :class:`ReportError`
    that lists the keys there if it is missing."""
    value: Any = config
    for i, key in enumerate(field.split(".")):
        if not isinstance(value, dict) or key not in value:
            where = ".".join(field.split(".")[:i]) or "the top level"
            known = ", ".join(sorted(value)) if isinstance(value, dict) else "none (not a mapping)"
            raise ReportError(f"{source}: no field {field!r} to split by (keys at {where}: {known})")
        value = value[key]
    return value


OPTIONAL_SPLIT = "reward_options."
"""Split fields under here may be missing from a run: each reward takes its own options (a
state reward has no ``refresh_steps``), so such a run's label leaves the field out. That at
least one run has the field is checked by :func:`load_groups` (a misspelt field is an error)."""


def split_label(reward: str, config: dict[str, Any], split: Sequence[str], source: Path) -> str:
    """``reward`` with the values of the ``split`` fields appended: "motion-state (precision=bf16)"."""
    parts = [
        f"{f.rsplit('.', 1)[-1]}={config_value(config, f, source)}"
        for f in split
        if not (f.startswith(OPTIONAL_SPLIT) and f.removeprefix(OPTIONAL_SPLIT) not in config.get("reward_options", {}))
    ]
    return f"{reward} ({', '.join(parts)})" if parts else reward


def read_run(run: Path, metric: str = "success_rate", split: Sequence[str] = ()) -> Curve:
    """One run folder's curve; a missing or malformed file is a :class:`ReportError`.

    With ``split`` (dotted config fields), the curve's reward is labelled with their values,
    so that runs differing in them form separate groups (see :func:`split_label`)."""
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
    try:
        rows = read_metrics(metrics_path, require=("samples", metric))
    except MetricsError as e:
        raise ReportError(str(e)) from None
    samples, success = [], []
    for line, row in enumerate(rows, start=2):
        try:
            samples.append(int(row["samples"]))
            success.append(float(row[metric]))
        except ValueError:
            raise ReportError(
                f"{metrics_path}: line {line}: 'samples' must be an integer and {metric!r} a number, "
                f"got {row['samples']!r}, {row[metric]!r}"
            ) from None
    s = np.array(success)
    if len(samples) != len(set(samples)) or any(b <= a for a, b in zip(samples, samples[1:], strict=False)):
        raise ReportError(f"{metrics_path}: 'samples' must strictly increase (one row per evaluation)")
    if len(s) and not np.all((s >= 0) & (s <= 1)):
        raise ReportError(f"{metrics_path}: {metric} must lie in [0, 1]")
    reward = split_label(str(config["reward"]), config, split, config_path)
    return Curve(str(config["task"]), reward, int(config["seed"]), np.array(samples), s, run)


def _reward_options(run: Path) -> dict[str, Any]:
    try:
        options = json.loads((run / "config.json").read_text()).get("reward_options", {})
    except (OSError, json.JSONDecodeError):
        return {}  # read_run reports the broken file
    return options if isinstance(options, dict) else {}


def find_runs(root: Path) -> list[Path]:
    """Run folders below ``root``: folders holding a ``config.json`` and a ``metrics.csv``
    (or a ``config.json`` alone, so that a run missing its metrics is reported, not skipped)."""
    if not root.is_dir():
        raise ReportError(f"{root}: not a folder")
    runs = sorted({p.parent for p in root.rglob("config.json") if "checkpoints" not in p.parts})
    if not runs:
        raise ReportError(f"{root}: no run folders (folders with config.json and metrics.csv) below it")
    return runs


def load_groups(root: Path, metric: str = "success_rate", split: Sequence[str] = ()) -> dict[tuple[str, str], Group]:
    if metric not in SUCCESS_METRICS:
        raise ReportError(f"unknown metric {metric!r}; allowed: {', '.join(SUCCESS_METRICS)}")
    groups: dict[tuple[str, str], Group] = {}
    runs = find_runs(Path(root))
    for name in (f for f in split if f.startswith(OPTIONAL_SPLIT)):
        key = name.removeprefix(OPTIONAL_SPLIT)
        if not any(key in _reward_options(run) for run in runs):
            raise ReportError(f"{root}: no run has {name!r} to split by (no reward takes option {key!r})")
    for run in runs:
        c = read_run(run, metric, split)
        if len(c.samples) == 0:
            continue  # started, not yet evaluated
        g = groups.setdefault((c.task, c.reward), Group(c.task, c.reward))
        if c.seed in g.seeds:
            raise ReportError(f"{run}: a second run of {c.task} / {c.reward} / seed {c.seed}")
        g.curves.append(c)
    return groups


# ------------------------------------------------------------------ statistics
#
# Every interval comes from rliable's stratified bootstrap (Agarwal et al. 2021). rliable
# draws its resamples from numpy's *global* RNG (``np.random.choice``), so each estimate
# seeds it from the caller's generator and restores it afterwards: the same seed gives the
# same report, on any machine with the same numpy.


@contextmanager
def _seeded_global_rng(rng: np.random.Generator) -> Iterator[None]:
    state = np.random.get_state()
    np.random.seed(int(rng.integers(2**32 - 1)))
    try:
        yield
    finally:
        np.random.set_state(state)


def _estimate(
    scores: np.ndarray | list[np.ndarray],
    func: Callable[..., np.ndarray],
    rng: np.random.Generator,
    reps: int,
    level: float = 0.95,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(point, lower, upper)`` of ``func(scores)`` by rliable's stratified bootstrap.

    ``scores`` is a ``(runs, tasks, ...)`` array (runs resampled within each task), or a
    list of such arrays resampled independently (``func`` then takes one per array).
    """
    from rliable import library

    with _seeded_global_rng(rng):
        point, ci = library.get_interval_estimates({"x": scores}, func, reps=reps, confidence_interval_size=level)
    return np.atleast_1d(np.asarray(point["x"], dtype=float)), ci["x"][0], ci["x"][1]


def iqm(scores: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% (25% trimmed from each end).

    The same as rliable's ``metrics.aggregate_iqm`` (``scipy.stats.trim_mean(x, 0.25)``):
    ``int(0.25 * n)`` values are cut from each end (for n < 4 nothing is cut).
    """
    x = np.sort(np.asarray(scores, dtype=float).ravel())
    if x.size == 0:
        raise ValueError("IQM of no scores")
    cut = int(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def _iqm_per_point(scores: np.ndarray) -> np.ndarray:
    """IQM over runs and tasks of a ``(runs, tasks, points)`` array, one per point."""
    from scipy.stats import trim_mean

    return np.atleast_1d(trim_mean(scores.reshape(-1, scores.shape[-1]), 0.25, axis=0))


def bootstrap_mean_ci(values: np.ndarray, rng: np.random.Generator, reps: int = 1000, level: float = 0.95):
    """Percentile-bootstrap interval of the mean of ``values`` (one per seed; rliable, one task)."""
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 1:
        return float(v[0]), float(v[0])
    _, lo, hi = _estimate(v[:, None], lambda s: np.array([s.mean()]), rng, reps, level)
    return float(lo[0]), float(hi[0])


def _runs_by_tasks(per_task: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    if isinstance(per_task, np.ndarray) and per_task.ndim == 2:
        return per_task.astype(float)
    tasks = [np.asarray(t, dtype=float).ravel() for t in per_task]
    if not tasks or not all(len(t) for t in tasks):
        raise ValueError("no scores")
    if len({len(t) for t in tasks}) > 1:
        raise ValueError(
            f"a stratified bootstrap needs the same number of runs on every task, got {[len(t) for t in tasks]}"
        )
    return np.stack(tasks, axis=1)


def stratified_iqm_ci(
    per_task: Sequence[np.ndarray] | np.ndarray, rng: np.random.Generator, reps: int = 1000, level: float = 0.95
) -> tuple[float, float, float]:
    """IQM over all (task, seed) scores and its stratified-bootstrap interval (rliable).

    ``per_task``: one array of seed scores per task (all of one length), or a ``(runs,
    tasks)`` matrix. Each replicate resamples the seeds *within* each task, so every task
    keeps its weight.
    """
    from rliable import metrics

    scores = _runs_by_tasks(per_task)
    point, lo, hi = _estimate(scores, lambda s: np.array([metrics.aggregate_iqm(s)]), rng, reps, level)
    return float(point[0]), float(lo[0]), float(hi[0])


def probability_of_improvement(
    x: np.ndarray, y: np.ndarray, rng: np.random.Generator, reps: int = 1000, level: float = 0.95
) -> tuple[float, float, float]:
    """P(X > Y) of two ``(runs, tasks)`` score matrices with its interval (rliable).

    Per task, the chance that a random run of X beats a random run of Y, ties counting
    half (Mann-Whitney U / (n_x n_y)); averaged over tasks. The runs of X and Y are
    resampled independently, each within its tasks.
    """
    from rliable import metrics

    point, lo, hi = _estimate(
        [np.asarray(x, float), np.asarray(y, float)],
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        rng,
        reps,
        level,
    )
    return float(point[0]), float(lo[0]), float(hi[0])


def samples_to_reach(points: np.ndarray, means: np.ndarray, threshold: float = THRESHOLD) -> int | None:
    """First evaluation point whose (mean) success is >= ``threshold``; None if never."""
    hit = np.flatnonzero(np.asarray(means) >= threshold)
    return int(points[hit[0]]) if hit.size else None


def median_reach(reach: Sequence[int | None]) -> float:
    """Median over all seeds of the samples at which each first reached 80% success; a seed
    that never did counts as later than any (inf), so it is inf when half of them or more never did."""
    return float(np.median([np.inf if r is None else r for r in reach]))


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
    reach: list[int | None]
    """Per seed (in ``seeds`` order): samples at which it first reached 80% success, None if never."""

    def reach_text(self) -> str:
        """``"2/3 seeds; median 60K"``: seeds that never get there count (as later than any
        evaluation), so the median is ``> budget`` when half of the seeds or more never do."""
        hits = [r for r in self.reach if r is not None]
        median = median_reach(self.reach)
        at = _fmt_samples(int(median)) if math.isfinite(median) else f"> {_fmt_samples(self.final_samples)}"
        return f"{len(hits)}/{len(self.reach)} seeds; median {at}"


def group_stats(g: Group, rng: np.random.Generator, reps: int = 1000) -> GroupStats:
    points, values = g.table()
    mean = np.array([v.mean() for v in values])
    lo, hi = mean.copy(), mean.copy()
    n = np.array([v.size for v in values])
    full = np.flatnonzero(n == len(g.curves))
    if len(g.curves) > 1 and full.size:  # the points every seed reached: one bootstrap of (seeds, 1, points)
        scores = np.stack([values[i] for i in full], axis=1)[:, None, :]
        _, lo[full], hi[full] = _estimate(scores, lambda s: s.mean(axis=(0, 1)), rng, reps)
    for i in np.flatnonzero((n != len(g.curves)) & (n > 1)):
        lo[i], hi[i] = bootstrap_mean_ci(values[i], rng, reps)
    curves = sorted(g.curves, key=lambda c: c.seed)
    return GroupStats(
        task=g.task,
        reward=g.reward,
        seeds=g.seeds,
        points=points,
        mean=mean,
        lo=lo,
        hi=hi,
        n=n,
        final=np.array([c.success[-1] for c in curves]),
        final_samples=int(min(c.samples[-1] for c in g.curves)),
        reach=[samples_to_reach(c.samples, c.success) for c in curves],
    )


@dataclass(frozen=True)
class ScoreMatrix:
    """One reward's scores as rliable wants them: the seeds every one of its tasks has."""

    reward: str
    tasks: list[str]
    seeds: list[int]
    points: np.ndarray
    """Evaluation points every (task, seed) reached."""
    scores: np.ndarray
    """``(seeds, tasks, points)`` success."""
    left_out: int
    """Runs of these tasks left out because not every task has their seed."""

    def at(self, samples: int) -> np.ndarray:
        """``(seeds, tasks)`` success at one evaluation point."""
        return self.scores[:, :, list(self.points).index(samples)]


def score_matrix(
    groups: dict[tuple[str, str], Group], reward: str, tasks: Iterable[str] | None = None
) -> ScoreMatrix | None:
    """The ``(seeds, tasks, points)`` scores of ``reward`` (on ``tasks``, default all it ran);
    None when no seed is common to all its tasks."""
    mine = {t: g for (t, r), g in groups.items() if r == reward and (tasks is None or t in set(tasks))}
    if not mine:
        return None
    names = sorted(mine)
    seeds = sorted(set.intersection(*(set(g.seeds) for g in mine.values())))
    if not seeds:
        return None
    curves = {(t, c.seed): c for t, g in mine.items() for c in g.curves}
    points = sorted(set.intersection(*(set(curves[(t, s)].samples.tolist()) for t in names for s in seeds)))
    scores = np.array(
        [[[curves[(t, s)].success[curves[(t, s)].samples == p][0] for p in points] for t in names] for s in seeds]
    ).reshape(len(seeds), len(names), len(points))
    left_out = sum(len(g.curves) for g in mine.values()) - len(seeds) * len(names)
    return ScoreMatrix(reward, names, seeds, np.array(points, dtype=int), scores, left_out)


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

REWARD_ORDER = ("motion-progress", "motion-state", "motion-image", "zsrm", "default")
REWARD_LABEL = {
    "motion-progress": "motion-progress (state, unfarmable)",
    "motion-state": "CLIP-Motion (state)",
    "motion-image": "CLIP-Motion (image)",
    "zsrm": "ZSRM",
    "default": "Metaworld default",
}
REWARD_COLOR = {"motion-progress": "C4", "motion-state": "C0", "motion-image": "C2", "zsrm": "C3", "default": "C1"}
REWARD_MARKER = {"motion-progress": "P", "motion-state": "o", "motion-image": "s", "zsrm": "^", "default": "D"}


def _line_style(reward: str, i: int) -> dict[str, Any]:
    """Colour and marker of a reward's curve; markers shrink with the drawing order ``i``, so
    curves that coincide (all at 0, say) stay visible."""
    return {"color": _color(reward, i), "marker": REWARD_MARKER.get(reward, "o"), "ms": max(7.0 - 1.5 * i, 2.5)}


VARIANT_COLORS = ("C9", "C6", "C8", "C5", "C7")
"""Colours of labels without a fixed one (``--split`` variants), by their order: cyan, pink, olive…"""


def _color(reward: str, i: int) -> str:
    """A reward's fixed colour, else the ``i``-th of :data:`VARIANT_COLORS`."""
    return REWARD_COLOR.get(reward, VARIANT_COLORS[i % len(VARIANT_COLORS)])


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
    seeds: list[int]
    left_out: int
    """Runs not in the aggregate (their seed is missing on another task of the reward)."""


def aggregate(groups: dict[tuple[str, str], Group], rng: np.random.Generator, reps: int = 1000) -> list[Aggregate]:
    """Per reward, the IQM over its tasks (rliable, stratified bootstrap) at each evaluation
    point every (task, seed) reached, over the seeds all its tasks have."""
    out = []
    for reward in _order({r for _, r in groups}):
        m = score_matrix(groups, reward)
        if m is None or not len(m.points):
            continue
        point, lo, hi = _estimate(m.scores, _iqm_per_point, rng, reps)
        out.append(Aggregate(reward, m.points, point, lo, hi, len(m.tasks), m.seeds, m.left_out))
    return out


@dataclass(frozen=True)
class Improvement:
    """P(reward > baseline) on the tasks both ran, at the last evaluation all their runs reached."""

    reward: str
    baseline: str
    tasks: list[str]
    seeds: tuple[list[int], list[int]]
    samples: int
    p: float
    lo: float
    hi: float


def improvements(
    groups: dict[tuple[str, str], Group], rng: np.random.Generator, reps: int = 1000, baseline: str = "default"
) -> list[Improvement]:
    """The probability of improvement of every other reward over ``baseline`` (rliable)."""
    out = []
    base_tasks = {t for t, r in groups if r == baseline}
    for reward in _order({r for _, r in groups}):
        tasks = sorted({t for t, r in groups if r == reward} & base_tasks)
        if reward == baseline or not tasks:
            continue
        mx, my = score_matrix(groups, reward, tasks), score_matrix(groups, baseline, tasks)
        if mx is None or my is None:
            continue
        common = sorted(set(mx.points.tolist()) & set(my.points.tolist()))
        if not common:
            continue
        at = common[-1]
        p, lo, hi = probability_of_improvement(mx.at(at), my.at(at), rng, reps)
        out.append(Improvement(reward, baseline, mx.tasks, (mx.seeds, my.seeds), at, p, lo, hi))
    return out


@dataclass(frozen=True)
class TaskClaim:
    """The paper's claim on one task ("learns faster and ends higher"): one reward against the baseline.

    Both are compared at the last evaluation every run of both reached (``samples``), and the
    samples to 80% success are counted within that budget, so a longer run is not favoured.
    """

    task: str
    reward: str
    baseline: str
    samples: int
    final: tuple[np.ndarray, np.ndarray]
    """Each seed's success at ``samples``: (reward, baseline)."""
    p: float
    lo: float
    hi: float
    """P(reward > baseline) on this task alone, with its 95% bootstrap interval."""
    reach: tuple[list[int | None], list[int | None]]
    """Per seed, the samples at which it first reached 80% success (None: never, within ``samples``)."""

    @property
    def ends(self) -> str:
        """"higher"/"lower" where the interval of P excludes 0.5; "level" where every run of both
        ends at one value; else "not shown"."""
        if self.lo > 0.5:
            return "higher"
        if self.hi < 0.5:
            return "lower"
        values = np.concatenate(self.final)
        return "level" if np.all(values == values[0]) else "not shown"

    @property
    def learns(self) -> str:
        """Median samples to 80% over all seeds (a seed that never gets there counts as later than any)."""
        x, y = median_reach(self.reach[0]), median_reach(self.reach[1])
        if math.isinf(x) and math.isinf(y):
            return "neither reaches 80%"
        return "faster" if x < y else "slower" if x > y else "as fast"

    @property
    def verdict(self) -> str:
        """"holds" (faster, and ends higher or level), "no difference" (as fast and level), "does not
        hold" (ends lower, or slower or as fast without ending higher), else "not shown"."""
        if self.learns == "faster" and self.ends in ("higher", "level"):
            return "holds"
        if self.learns == "as fast" and self.ends == "level":
            return "no difference"
        if self.ends == "lower" or (self.learns in ("slower", "as fast") and self.ends != "higher"):
            return "does not hold"
        return "not shown"


def task_claims(
    groups: dict[tuple[str, str], Group], rng: np.random.Generator, reps: int = 1000, baseline: str = "default"
) -> list[TaskClaim]:
    """A :class:`TaskClaim` for every (task, reward) that the baseline ran too."""
    out = []
    order = _order({r for _, r in groups})
    for task, reward in sorted(groups, key=lambda k: (k[0], order.index(k[1]))):
        if reward == baseline or (task, baseline) not in groups:
            continue
        gx, gy = groups[(task, reward)], groups[(task, baseline)]
        common = set.intersection(*(set(c.samples.tolist()) for c in gx.curves + gy.curves))
        if not common:
            continue
        at = max(common)
        finals, reach = [], []
        for g in (gx, gy):
            curves = sorted(g.curves, key=lambda c: c.seed)
            finals.append(np.array([c.success[c.samples == at][0] for c in curves]))
            reach.append([samples_to_reach(c.samples[c.samples <= at], c.success[c.samples <= at]) for c in curves])
        p, lo, hi = probability_of_improvement(finals[0][:, None], finals[1][:, None], rng, reps)
        out.append(TaskClaim(task, reward, baseline, at, (finals[0], finals[1]), p, lo, hi, (reach[0], reach[1])))
    return out


TAUS = np.linspace(0.0, 1.0, 21)


@dataclass(frozen=True)
class Profile:
    """A performance profile: the fraction of (task, seed) runs with final success > tau."""

    reward: str
    samples: int
    fraction: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    tasks: int
    runs: int


def profiles(groups: dict[tuple[str, str], Group], rng: np.random.Generator, reps: int = 1000) -> list[Profile]:
    """Per reward, its score distribution (rliable) at the last evaluation all its runs reached."""
    from rliable import library

    out = []
    for reward in _order({r for _, r in groups}):
        m = score_matrix(groups, reward)
        if m is None or not len(m.points):
            continue
        final = m.scores[:, :, -1]
        with _seeded_global_rng(rng):
            prof, cis = library.create_performance_profile({"x": final}, TAUS, reps=reps)
        out.append(Profile(reward, int(m.points[-1]), prof["x"], cis["x"][0], cis["x"][1], len(m.tasks), final.size))
    return out


def plot_aggregate(aggs: list[Aggregate], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for i, a in enumerate(aggs):
        style = _line_style(a.reward, i)
        label = f"{REWARD_LABEL.get(a.reward, a.reward)} ({a.tasks} task{'s' if a.tasks != 1 else ''})"
        (line,) = ax.plot(a.points, a.iqm, label=label, **style)
        ax.fill_between(a.points, a.lo, a.hi, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_ylim(-0.03, 1.03)
    ax.xaxis.set_major_formatter(_k_formatter())
    ax.set_xlabel("environment samples")
    ax.set_ylabel("IQM success rate")
    ax.set_title("Aggregate over tasks: IQM, 95% stratified bootstrap (rliable)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "aggregate_iqm.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_profiles(profs: list[Profile], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    fig, ax = plt.subplots(figsize=(6, 4))
    labels = {
        p.reward: f"{REWARD_LABEL.get(p.reward, p.reward)} ({p.runs} runs, {_fmt_samples(p.samples)})" for p in profs
    }
    plot_utils.plot_performance_profiles(
        {labels[p.reward]: p.fraction for p in profs},
        TAUS,
        performance_profile_cis={labels[p.reward]: (p.lo, p.hi) for p in profs},
        colors={labels[p.reward]: _color(p.reward, i) for i, p in enumerate(profs)},
        ax=ax,
        xlabel=r"success rate $\tau$",
        ylabel=r"fraction of runs with success $> \tau$",
        labelsize="medium",
        ticklabelsize="medium",
    )
    ax.set_title("Performance profiles at the last common evaluation (rliable)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "performance_profiles.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _anchor_rows(stats: list[GroupStats], anchors: Path | None, rewards: list[str]) -> list[str]:
    """Table rows: our seed-mean success at the anchors' measured points (after 0) where we
    have an evaluation at exactly those environment samples."""
    rows = []
    for task in sorted({s.task for s in stats}):
        mine = {s.reward: s for s in stats if s.task == task}
        published = {a: anchor_curve(a, task, anchors) for a in ANCHOR_ALGOS}
        xs = sorted({int(x) for c in published.values() if c is not None for x in c[0] if x > 0})
        for x in xs:
            ours = []
            for r in rewards:
                s = mine.get(r)
                hit = np.flatnonzero(s.points == x) if s is not None else []
                ours.append(f"{s.mean[hit[0]]:.2f} (n={s.n[hit[0]]})" if len(hit) else "—")
            if all(o == "—" for o in ours):
                continue
            theirs = []
            for a in ANCHOR_ALGOS:
                c = published[a]
                at = np.flatnonzero(c[0] == x) if c is not None else []
                theirs.append(f"{c[1][at[0]]:.2f}" if len(at) else "—")
            rows.append(f"| {task} | {_fmt_samples(x)} | " + " | ".join(ours + theirs) + " |")
    return rows


def _first_anchor_point(anchors: Path | None, tasks: Iterable[str]) -> int | None:
    xs = [
        int(x) for t in tasks for a in ANCHOR_ALGOS if (c := anchor_curve(a, t, anchors)) is not None
        for x in c[0] if x > 0
    ]  # fmt: skip
    return min(xs) if xs else None


def write_report(
    root: str | Path,
    out: str | Path | None = None,
    metric: str = "success_rate",
    anchors: str | Path | None = None,
    seed: int = 0,
    reps: int = 1000,
    split: Sequence[str] = (),
    baseline: str = "default",
) -> Path:
    """Write ``REPORT.md`` and its PNGs into ``out`` (default: ``root``); returns the report path.

    ``split``: dotted config fields (``agent.precision``) whose values split a (task, reward)
    into separate groups, drawn and tabled side by side as if they were rewards.
    ``baseline``: the group label every other is compared with by the probability of
    improvement (with ``split``, a labelled one such as "motion-state (precision=fp32)").

    The same runs, ``seed`` and ``reps`` give the same tables (the regeneration test of
    ``results/`` relies on it): the one generator is drawn from in a fixed order — the
    groups' statistics, the aggregates, the improvements, the profiles, then the final
    success table.
    """
    root = Path(root)
    out = Path(out) if out else root
    out.mkdir(parents=True, exist_ok=True)
    groups = load_groups(root, metric, split)
    if not groups:
        raise ReportError(f"{root}: no run has an evaluation yet")
    labels = sorted({r for _, r in groups})
    if baseline != "default" and baseline not in labels:
        raise ReportError(f"--baseline {baseline!r} is none of the groups' rewards: {', '.join(map(repr, labels))}")
    rng = np.random.default_rng(seed)
    stats = [group_stats(groups[k], rng, reps) for k in sorted(groups)]
    anchor_dir = Path(anchors) if anchors else None
    curves_png = plot_curves(stats, out, anchor_dir, metric)
    aggs = aggregate(groups, rng, reps)
    agg_png = plot_aggregate(aggs, out)
    gains = improvements(groups, rng, reps, baseline)
    profs = profiles(groups, rng, reps)
    prof_png = plot_profiles(profs, out)

    # its own generator, so that adding this section left every table above and below as it was
    claims = task_claims(groups, np.random.default_rng([seed, 1]), reps, baseline)

    table = _Table(stats)
    lines = [
        *_intro_lines(root, metric, stats, seed, reps, split),
        *_improvement_lines(gains, baseline),
        *_claim_lines(claims, baseline),
        *_curve_lines(curves_png),
        *_final_lines(table, rng, reps),
        *_reach_lines(table),
        *_published_lines(stats, anchor_dir, table),
        *_aggregate_lines(aggs, agg_png),
        *_profile_lines(groups, profs, prof_png),
        *_run_lines(stats),
    ]
    path = out / "REPORT.md"
    atomic_write(path, "\n".join(lines) + "\n")
    return path


class _Table:
    """The (task x reward) layout the report's per-task tables share."""

    def __init__(self, stats: list[GroupStats]) -> None:
        self.tasks = sorted({s.task for s in stats})
        self.rewards = _order({s.reward for s in stats})
        self.label = {r: REWARD_LABEL.get(r, r) for r in self.rewards}
        self.by = {(s.task, s.reward): s for s in stats}
        self.header = [
            "| task | " + " | ".join(self.label[r] for r in self.rewards) + " |",
            "|---|" + "---|" * len(self.rewards),
        ]


def _intro_lines(
    root: Path, metric: str, stats: list[GroupStats], seed: int, reps: int, split: Sequence[str] = ()
) -> list[str]:
    split_line = (
        [f"Runs are grouped by (task, reward, {', '.join(f'`{f}`' for f in split)}): the config values "
         "follow the reward's name.", ""] if split else []
    )  # fmt: skip
    return [
        "# CLIP-Motion experiment report",
        "",
        f"Runs folder: `{root}` · metric: `{metric}` · {sum(len(s.seeds) for s in stats)} runs in "
        f"{len(stats)} (task, reward) groups. All intervals: 95% stratified percentile bootstrap "
        f"(rliable, {reps} replicates, seed {seed}); with one seed the interval is the point itself.",
        "",
        *split_line,
    ]


def _improvement_lines(gains: list[Improvement], baseline: str = "default") -> list[str]:
    title = (
        "Does a motion reward beat the default reward?"
        if baseline == "default"
        else f"Does anything beat {REWARD_LABEL.get(baseline, baseline)}?"
    )
    lines = [
        f"## {title} (probability of improvement)",
        "",
        "P(X > Y): on a task drawn uniformly from the tasks both rewards ran, the chance that a run of X "
        "ends with a higher success rate than a run of Y, ties counting half (rliable's probability of "
        "improvement). 0.5 means no difference; a claim that X is better needs the lower end of the "
        "interval above 0.5.",
        "",
        "| reward X | over Y | tasks | seeds X / Y | at samples | P(X > Y) [95% CI] |",
        "|---|---|---|---|---|---|",
    ]
    for g in gains:
        lines.append(
            f"| {REWARD_LABEL.get(g.reward, g.reward)} | {REWARD_LABEL.get(g.baseline, g.baseline)} | "
            f"{len(g.tasks)} | {len(g.seeds[0])} / {len(g.seeds[1])} | {_fmt_samples(g.samples)} | "
            f"**{g.p:.2f}** [{g.lo:.2f}, {g.hi:.2f}] |"
        )
    if not gains:
        lines.append(f"| — | — | — | — | — | no reward shares a task with {REWARD_LABEL.get(baseline, baseline)} |")
    return lines


def _reach_cell(reach: list[int | None]) -> str:
    hits = sum(r is not None for r in reach)
    median = median_reach(reach)
    return f"{hits}/{len(reach)}, {_fmt_samples(int(median)) if math.isfinite(median) else 'never'}"


def _claim_lines(claims: list[TaskClaim], baseline: str = "default") -> list[str]:
    if not claims:
        return []
    y = REWARD_LABEL.get(baseline, baseline)
    lines = [
        "",
        f"## Task by task: does it learn faster and end higher than {y}?",
        "",
        "The paper's claim, per task. Each pair is compared at the last evaluation all its runs reached. "
        "*Ends*: higher or lower where the 95% interval of P(X > Y) on that task alone excludes 0.5, level "
        "where every run of both ends at the same success, else not shown. *Learns*: the median over all "
        "seeds of the samples to 80% success (a seed that never gets there counts as later than any; "
        "`never` where half of the seeds or more never do). *Verdict*: holds = faster and ends higher or "
        "level; no difference = as fast and level; does not hold = ends lower, or slower (or as fast) without "
        "ending higher; else not shown. "
        "With one seed a side the interval is the point itself: read those rows as one trial each.",
        "",
        "| task | reward X | seeds X / Y | at samples | final X / Y | P(X > Y) [95% CI] "
        "| 80%: seeds, median X / Y | ends | learns | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        fx, fy = c.final
        lines.append(
            f"| {c.task} | {REWARD_LABEL.get(c.reward, c.reward)} | {len(fx)} / {len(fy)} | "
            f"{_fmt_samples(c.samples)} | {fx.mean():.2f} / {fy.mean():.2f} | {c.p:.2f} [{c.lo:.2f}, {c.hi:.2f}] | "
            f"{_reach_cell(c.reach[0])} / {_reach_cell(c.reach[1])} | {c.ends} | {c.learns} | **{c.verdict}** |"
        )
    return lines


def _curve_lines(curves_png: Path) -> list[str]:
    return [
        "",
        f"![success curves]({curves_png.name})",
        "",
        "Grey markers: the published TD-MPC2 (×) and SAC (+) evaluations from the TD-MPC2 repository, "
        "**Metaworld v2**, at their measured points only, x-axis converted from agent steps (action repeat 2) "
        "to environment samples (×2).",
    ]


def _final_lines(table: _Table, rng: np.random.Generator, reps: int) -> list[str]:
    lines = ["", "## Final success rate", "", *table.header]
    for t in table.tasks:
        cells = []
        for r in table.rewards:
            s = table.by.get((t, r))
            if s is None:
                cells.append("—")
            else:
                lo, hi = bootstrap_mean_ci(s.final, rng, reps)
                n, at = len(s.seeds), _fmt_samples(s.final_samples)
                cells.append(f"{s.final.mean():.2f} [{lo:.2f}, {hi:.2f}] (n={n}, {at})")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    return lines


def _reach_lines(table: _Table) -> list[str]:
    lines = [
        "",
        f"## Samples to reach {THRESHOLD:.0%} success, per seed",
        "",
        f"How many seeds ever reach {THRESHOLD:.0%} success at an evaluation, and the median over *all* seeds "
        "of the samples at which they first do (a seed that never does counts as later than its last "
        "evaluation, so the median is `> budget` unless more than half get there).",
        "",
        *table.header,
    ]
    for t in table.tasks:
        cells = [table.by[(t, r)].reach_text() if (t, r) in table.by else "—" for r in table.rewards]
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    return lines


def _published_lines(stats: list[GroupStats], anchor_dir: Path | None, table: _Table) -> list[str]:
    anchor_rows = _anchor_rows(stats, anchor_dir, table.rewards)
    lines = ["", "## Against the published curves at matching environment samples", ""]
    if anchor_rows:
        return lines + [
            "Seed-mean success of ours where we have an evaluation at one of their measured points "
            "(TD-MPC2 and SAC: mean of their three seeds; Metaworld v2, environment samples = agent steps × 2).",
            "",
            "| task | env samples | " + " | ".join(table.label[r] for r in table.rewards) + " | TD-MPC2 | SAC |",
            "|---|---|" + "---|" * (len(table.rewards) + 2),
            *anchor_rows,
        ]
    first = _first_anchor_point(anchor_dir, table.tasks)
    last = max(int(s.points.max()) for s in stats)
    lines.append(
        f"None: their first measured point after 0 is at {_fmt_samples(first)} environment samples, "
        f"our last evaluation at {_fmt_samples(last)}."
        if first is not None
        else "No published curves for these tasks."
    )
    return lines


def _aggregate_lines(aggs: list[Aggregate], agg_png: Path) -> list[str]:
    lines = [
        "",
        "## Aggregate over tasks (IQM, stratified bootstrap)",
        "",
        f"![aggregate]({agg_png.name})",
        "",
        "| reward | tasks | seeds used | runs left out | at samples | IQM [95% CI] |",
        "|---|---|---|---|---|---|",
    ]
    for a in aggs:
        lines.append(
            f"| {REWARD_LABEL.get(a.reward, a.reward)} | {a.tasks} | {', '.join(map(str, a.seeds))} | {a.left_out} | "
            f"{_fmt_samples(int(a.points[-1]))} | {a.iqm[-1]:.2f} [{a.lo[-1]:.2f}, {a.hi[-1]:.2f}] |"
        )
    lines += [
        "",
        "rliable's stratified bootstrap needs the same seeds on every task, so each reward's aggregate uses "
        "the seeds all its tasks have; the other runs are counted under *runs left out*.",
    ]
    if len({a.tasks for a in aggs}) > 1:
        lines += [
            "",
            "The rewards above were run on different numbers of tasks, so their IQMs average over "
            "different task sets; compare them per task in the tables above.",
        ]
    return lines


def _profile_lines(groups: dict[tuple[str, str], Group], profs: list[Profile], prof_png: Path) -> list[str]:
    lines = [
        "",
        "## Performance profiles",
        "",
        f"![performance profiles]({prof_png.name})",
        "",
        "The fraction of (task, seed) runs whose success rate exceeds τ at the last evaluation all of the "
        "reward's runs reached (rliable's score distributions, with 95% stratified-bootstrap bands).",
        "",
        "| reward | runs | at samples | > 0 | > 0.5 | ≥ 0.8 success |",
        "|---|---|---|---|---|---|",
    ]
    for pr in profs:
        final = score_matrix(groups, pr.reward)
        assert final is not None
        f = final.scores[:, :, -1]
        lines.append(
            f"| {REWARD_LABEL.get(pr.reward, pr.reward)} | {pr.runs} | {_fmt_samples(pr.samples)} | "
            f"{np.mean(f > 0):.2f} | {np.mean(f > 0.5):.2f} | {np.mean(f >= THRESHOLD):.2f} |"
        )
    return lines


def _run_lines(stats: list[GroupStats]) -> list[str]:
    lines = ["", "## Runs", "", "| task | reward | seeds | evaluations |", "|---|---|---|---|"]
    for s in stats:
        lines.append(f"| {s.task} | {s.reward} | {', '.join(map(str, s.seeds))} | {len(s.points)} |")
    return lines
