"""Every committed state trial of one task under the 500K grid's protocol, seed by seed, one row per
variant (reward, reward options, agent change), next to the default reward on the same seeds.

Why: issue 12's pick-place question has been asked of a dozen variants, each in its own folder with
its own seeds; the seeds differ so much (plain motion-progress: 1.0 on seed 0, 0.0 on seed 4) that a
variant's mean means little unless it is set beside the default's on the *same* seeds. This table
reads every committed ``config.json`` + ``metrics.csv`` under ``results/`` (baseline copies left out,
they are copies), keeps the trials run with the 500K grid's agent and protocol (``results/option-trial.sh``)
to at least ``--min-samples``, and where two folders hold the same trial (an extended one), the one with
more samples.

Usage: python results/seed-table.py TASK OUT [--min-samples N]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from committed import committed_runs  # results/committed.py

from clipmotion.files import atomic_write
from clipmotion.tasks import load_task

PROTOCOL = {"episode_steps": 100, "updates_per_episode": 25, "warmup_samples": 5000, "buffer_size": 100000,
            "eval_every": 10000, "eval_episodes": 10, "eval_horizon": 500, "counterfactual_stages": False}  # fmt: skip
"""The 500K grid's trial settings (results/option-trial.sh); a trial with any other is left out."""
AGENT = {"n_step": 3, "std_decay_samples": 100000}
"""The grid's agent; a trial with another is left out."""
AGENT_VARIANTS = {"preact_l2": 0.0, "hidden_dim": 128}
"""Agent options measured as variants of their own: a trial that sets one is a row ``… agent.KEY=VALUE``."""
GOAL = 0.8


def committed_trials(root: Path, task: str) -> list[Path]:
    """``task``'s committed run folders under ``root/results``, baseline copies left out (they are copies)."""
    return [r for r in committed_runs(root, ("results",), task) if "/baseline/" not in f"/{r}/"]


def variant(config: dict) -> str | None:
    """The trial's row label, or None when it does not follow the grid's protocol.

    A trial with counterfactual stages (results/crm-500k) follows it when its buffer holds the grid's
    newest 100K samples once per stage (``buffer_size`` = 100000 × (n + 1)); its row says
    ``counterfactual_stages=true``. A scripted warm-up (``warmup_policy`` other than ``random``,
    results/warmup-500k) is a variant of its own, ``… warmup_policy=noisy``."""
    config = dict(config)
    crm = config.get("counterfactual_stages") is True
    if crm:
        lanes = load_task(config["task"]).n + 1
        if config.get("buffer_size") != PROTOCOL["buffer_size"] * lanes:
            return None
        config.update(counterfactual_stages=False, buffer_size=PROTOCOL["buffer_size"])
    if any(config.get(k) != v for k, v in PROTOCOL.items()) or config.get("backend") not in (None, "inprocess"):
        return None
    agent = config.get("agent", {})
    if any(agent.get(k, v) != v for k, v in AGENT.items()):
        return None
    changes = [f"agent.{k}={agent[k]:g}" for k, v in AGENT_VARIANTS.items() if agent.get(k, v) != v]
    options = config.get("reward_options") or {}
    if "model" in options:  # an image reward: not a state trial
        return None
    label = config["reward"] + "".join(f" {k}={_value(v)}" for k, v in sorted(options.items()))
    warmup = config.get("warmup_policy", "random")  # trials from before the field: uniform
    if warmup != "random":
        changes.append(f"warmup_policy={warmup}")
    return " ".join([label, *changes, *(["counterfactual_stages=true"] if crm else [])])


def _value(v: object) -> str:
    """An option's value as the CLI takes it: ``true``/``false`` however it was stored (bool or string)."""
    if isinstance(v, bool) or str(v).lower() in ("true", "false"):
        return str(v).lower()
    return f"{v:g}" if isinstance(v, float) else str(v)


def read(run: Path) -> tuple[int, float, bool]:
    """(last samples, last success rate, ever at the goal success) of one run's metrics.csv."""
    with (run / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{run}/metrics.csv has no rows")
    success = [float(r["success_rate"]) for r in rows]
    return int(float(rows[-1]["samples"])), success[-1], max(success) >= GOAL


def collect(root: Path, task: str, min_samples: int) -> dict[str, dict[int, tuple[int, float, bool, str]]]:
    """``variant -> seed -> (samples, final success, reached 80%, folder)``, the longest trial of each."""
    table: dict[str, dict[int, tuple[int, float, bool, str]]] = {}
    for run in committed_trials(root, task):
        config = json.loads((root / run / "config.json").read_text())
        label = variant(config)
        if label is None:
            continue
        samples, final, reached = read(root / run)
        if samples < min_samples:
            continue
        folder = str(run).split("/runs/")[0].removeprefix("results/")
        seeds = table.setdefault(label, {})
        old = seeds.get(config["seed"])
        if old is None or samples > old[0]:
            seeds[config["seed"]] = (samples, final, reached, folder)
    return table


def table(root: Path, task: str, min_samples: int = 250000) -> str:
    rows = collect(root, task, min_samples)
    default = rows.get("default", {})
    seeds = sorted({s for v in rows.values() for s in v})
    head = ["variant", *[f"seed {s}" for s in seeds], "mean", "default, same seeds", "seeds at 80%", "folders"]
    lines = [
        f"# {task}: every committed state trial of the 500K grid's protocol, seed by seed",
        "",
        f"Generated by `python results/seed-table.py {task} OUT --min-samples {min_samples}` from the committed "
        "`config.json` + `metrics.csv` files (baseline copies left out). Each cell: the success rate at the "
        "trial's last evaluation (its samples in brackets where that is not 500K); *mean* over the seeds the "
        "variant ran; *default, same seeds*: the default reward's mean over those seeds; *seeds at 80%*: "
        "how many of its trials reached 80% success at some evaluation.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    order = sorted(rows, key=lambda v: (v != "default", not v.startswith("motion-state"), v))
    for label in order:
        trials = rows[label]
        cells = []
        for s in seeds:
            if s not in trials:
                cells.append("")
                continue
            samples, final, _, _ = trials[s]
            cells.append(f"{final:.1f}" + ("" if samples == 500000 else f" ({samples // 1000}K)"))
        mean = sum(t[1] for t in trials.values()) / len(trials)
        same = [default[s][1] for s in trials if s in default]
        full = len(same) == len(trials) and label != "default"
        versus = f"{sum(same) / len(same):.2f} (n={len(same)})" if full else "—"
        reached = sum(t[2] for t in trials.values())
        folders = ", ".join(sorted({t[3] for t in trials.values()}))
        lines.append(
            f"| {label} | " + " | ".join(cells) + f" | {mean:.2f} | {versus} | {reached}/{len(trials)} | {folders} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("task")
    parser.add_argument("out", type=Path)
    parser.add_argument("--min-samples", type=int, default=250000)
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    atomic_write(args.out, table(root, args.task, args.min_samples))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
