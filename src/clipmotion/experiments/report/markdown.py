"""``REPORT.md``: the statistics and figures of a runs folder written as one Markdown report."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from clipmotion.experiments.report.anchors import ANCHOR_ALGOS, anchor_curve
from clipmotion.experiments.report.plots import plot_aggregate, plot_curves, plot_profiles
from clipmotion.experiments.report.runs import Curve, Group, ReportError, load_groups
from clipmotion.experiments.report.stats import (
    THRESHOLD,
    Aggregate,
    GroupStats,
    Improvement,
    Profile,
    TaskClaim,
    aggregate,
    bootstrap_mean_ci,
    group_stats,
    improvements,
    median_reach,
    profiles,
    score_matrix,
    task_claims,
)
from clipmotion.experiments.report.style import REWARD_LABEL, fmt_samples, order_rewards
from clipmotion.files import atomic_write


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
            rows.append(f"| {task} | {fmt_samples(x)} | " + " | ".join(ours + theirs) + " |")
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
    include_unfinished: bool = False,
    left_out: list[Curve] | None = None,
) -> Path:
    """Write ``REPORT.md`` and its PNGs into ``out`` (default: ``root``); returns the report path.

    Runs evaluated short of their config's ``steps`` (still running, or stopped) are left out and
    listed in the report (and appended to ``left_out`` when given), unless ``include_unfinished``.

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
    left_out = [] if left_out is None else left_out
    groups = load_groups(root, metric, split, include_unfinished, left_out)
    if not groups:
        if left_out:
            raise ReportError(
                f"{root}: no finished run ({len(left_out)} evaluated short of their steps: still running or "
                "stopped); include_unfinished (--include-unfinished) reports on them as they are"
            )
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
        *_left_out_lines(left_out, root),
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
        self.rewards = order_rewards({s.reward for s in stats})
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


def _left_out_lines(left_out: list[Curve], root: Path) -> list[str]:
    """The unfinished runs the report leaves out (none: no lines, so finished folders' reports
    read as before)."""
    if not left_out:
        return []

    def where(c: Curve) -> str:
        run = c.source.relative_to(root) if c.source.is_relative_to(root) else c.source
        return f"- `{run}`: {c.progress()}"

    return [
        f"**Left out: {len(left_out)} unfinished run(s)**, evaluated short of their config's `steps` "
        "(still running, or stopped early; `--include-unfinished` keeps them):",
        "",
        *(where(c) for c in sorted(left_out, key=lambda c: str(c.source))),
        "",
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
            f"{len(g.tasks)} | {len(g.seeds[0])} / {len(g.seeds[1])} | {fmt_samples(g.samples)} | "
            f"**{g.p:.2f}** [{g.lo:.2f}, {g.hi:.2f}] |"
        )
    if not gains:
        lines.append(f"| — | — | — | — | — | no reward shares a task with {REWARD_LABEL.get(baseline, baseline)} |")
    return lines


def _reach_cell(reach: list[int | None]) -> str:
    hits = sum(r is not None for r in reach)
    median = median_reach(reach)
    return f"{hits}/{len(reach)}, {fmt_samples(int(median)) if math.isfinite(median) else 'never'}"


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
            f"{fmt_samples(c.samples)} | {fx.mean():.2f} / {fy.mean():.2f} | {c.p:.2f} [{c.lo:.2f}, {c.hi:.2f}] | "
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
                n, at = len(s.seeds), fmt_samples(s.final_samples)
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
        f"None: their first measured point after 0 is at {fmt_samples(first)} environment samples, "
        f"our last evaluation at {fmt_samples(last)}."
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
            f"{fmt_samples(int(a.points[-1]))} | {a.iqm[-1]:.2f} [{a.lo[-1]:.2f}, {a.hi[-1]:.2f}] |"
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
            f"| {REWARD_LABEL.get(pr.reward, pr.reward)} | {pr.runs} | {fmt_samples(pr.samples)} | "
            f"{np.mean(f > 0):.2f} | {np.mean(f > 0.5):.2f} | {np.mean(f >= THRESHOLD):.2f} |"
        )
    return lines


def _run_lines(stats: list[GroupStats]) -> list[str]:
    lines = ["", "## Runs", "", "| task | reward | seeds | evaluations |", "|---|---|---|---|"]
    for s in stats:
        lines.append(f"| {s.task} | {s.reward} | {', '.join(map(str, s.seeds))} | {len(s.points)} |")
    return lines
