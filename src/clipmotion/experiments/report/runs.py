"""Reading a runs folder: every run's success curve, grouped by (task, reward) over seeds."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clipmotion.experiments.run_dir import MetricsError, read_metrics

SUCCESS_METRICS = ("success_rate", "success_rate_early")
"""``metrics.csv`` columns a report can plot: success at the 500-step horizon, or within 100."""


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
    planned: int | None = None
    """The samples the run was started (or last resumed) to reach: its config's ``steps``."""

    @property
    def unfinished(self) -> bool:
        """Evaluated short of its planned samples: still running, or stopped before the end."""
        return self.planned is not None and (len(self.samples) == 0 or int(self.samples[-1]) < self.planned)

    def progress(self) -> str:
        """The last evaluation against the plan, e.g. "10,000 of 100,000 samples"."""
        done = f"{int(self.samples[-1]):,}" if len(self.samples) else "no evaluation yet"
        return f"{done} of {self.planned:,} samples" if self.planned is not None else done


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


ABSENT_MEANS: dict[str, Any] = {"agent.preact_l2": 0.0, "warmup_policy": "random"}
"""Config fields added after runs were written, with the value that every run written without the
field had in effect (a run from before ``DDPGConfig.preact_l2`` had no pre-tanh penalty, one from
before ``TrainConfig.warmup_policy`` a uniform random warm-up), so that
old and new runs can be split by them. Not every field qualifies: ``agent.n_step``'s default
changed from 1 to 3, so an old run without it is an error to split by, not a guess."""


def config_value(config: dict[str, Any], field: str, source: Path) -> Any:
    """The value at a dotted path of a run's config (``agent.precision``); a :class:`ReportError`
    that lists the keys there if it is missing (unless :data:`ABSENT_MEANS` knows its value)."""
    keys = field.split(".")
    value: Any = config
    for i, key in enumerate(keys):
        if not isinstance(value, dict) or key not in value:
            if field in ABSENT_MEANS and isinstance(value, dict) and i == len(keys) - 1:
                return ABSENT_MEANS[field]  # only the last key may be absent: its section exists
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
    steps = config.get("steps")
    planned = int(steps) if isinstance(steps, int) and not isinstance(steps, bool) else None
    return Curve(str(config["task"]), reward, int(config["seed"]), np.array(samples), s, run, planned)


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


def load_groups(
    root: Path,
    metric: str = "success_rate",
    split: Sequence[str] = (),
    include_unfinished: bool = False,
    left_out: list[Curve] | None = None,
) -> dict[tuple[str, str], Group]:
    """The runs below ``root`` grouped by (task, reward[, split values]).

    A run evaluated short of its config's ``steps`` (still running, or stopped) is left out unless
    ``include_unfinished``: one run at 10K of 100K would otherwise cut its whole group's common
    budget to 10K. Left-out runs are appended to ``left_out`` when given."""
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
        if c.unfinished and not include_unfinished:
            if left_out is not None:
                left_out.append(c)
            continue
        if len(c.samples) == 0:
            continue  # started, not yet evaluated
        g = groups.setdefault((c.task, c.reward), Group(c.task, c.reward))
        if c.seed in g.seeds:
            raise ReportError(f"{run}: a second run of {c.task} / {c.reward} / seed {c.seed}")
        g.curves.append(c)
    return groups
