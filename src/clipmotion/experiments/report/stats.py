"""The report's statistics: rliable's stratified bootstrap over the runs of each group.

Per group: the seed-mean curve with its interval and the samples to 80% success; over tasks:
the IQM, the probability of improvement over a baseline (overall and task by task: the
paper's claim), and performance profiles."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from clipmotion.experiments.report.runs import Group
from clipmotion.experiments.report.style import fmt_samples, order_rewards

THRESHOLD = 0.8
"""The success rate that counts as solved (samples to 80%)."""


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
        at = fmt_samples(int(median)) if math.isfinite(median) else f"> {fmt_samples(self.final_samples)}"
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
    for reward in order_rewards({r for _, r in groups}):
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
    for reward in order_rewards({r for _, r in groups}):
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
        """ "higher"/"lower" where the interval of P excludes 0.5; "level" where every run of both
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
        """ "holds" (faster, and ends higher or level), "no difference" (as fast and level), "does not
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
    order = order_rewards({r for _, r in groups})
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
    for reward in order_rewards({r for _, r in groups}):
        m = score_matrix(groups, reward)
        if m is None or not len(m.points):
            continue
        final = m.scores[:, :, -1]
        with _seeded_global_rng(rng):
            prof, cis = library.create_performance_profile({"x": final}, TAUS, reps=reps)
        out.append(Profile(reward, int(m.points[-1]), prof["x"], cis["x"][0], cis["x"][1], len(m.tasks), final.size))
    return out
