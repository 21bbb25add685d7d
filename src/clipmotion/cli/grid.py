"""``clipmotion grid``: train every (task, reward, seed) of an experiment grid."""

from __future__ import annotations

import argparse
import json

from clipmotion.cli.config_flags import add_config_flags, config_values
from clipmotion.experiments.grid import GridConfig, run_grid
from clipmotion.tasks import PAPER_TASKS

_OWN_FLAGS = ("tasks", "rewards", "seeds", "train")
"""GridConfig fields whose flags are written here; the others are generated from the dataclass."""


def _csv(text: str) -> tuple[str, ...]:
    return tuple(x.strip() for x in text.split(",") if x.strip())


def _seeds(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in _csv(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must be integers separated by commas, got {text!r}") from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("grid", help="run the (task x reward x seed) experiment grid; rerun to resume")
    p.add_argument("--tasks", type=_csv, default=PAPER_TASKS, help="comma-separated tasks (default: the paper's six)")
    p.add_argument("--rewards", type=_csv, default=("default", "zsrm", "motion-state", "motion-image"))
    p.add_argument("--seeds", type=_seeds, default=(0, 1, 2))
    p.add_argument("--out", required=True, help="grid folder (runs/, grid.json, tune/)")
    add_config_flags(p, GridConfig, skip=_OWN_FLAGS, choices={"backend": ("inprocess", "ray")})
    p.add_argument("--train", default="{}", help="further TrainConfig fields as JSON, e.g. '{\"eval_episodes\": 5}'")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        train = json.loads(args.train)
    except json.JSONDecodeError as e:
        raise ValueError(f"--train must be a JSON object: {e}") from None
    if not isinstance(train, dict):
        raise ValueError("--train must be a JSON object of TrainConfig fields")
    values = config_values(args, GridConfig, _OWN_FLAGS)
    config = GridConfig(tasks=args.tasks, rewards=args.rewards, seeds=args.seeds, train=train, **values)
    result = run_grid(config, args.out)
    print(f"grid: ran {len(result.ran)}, already finished {len(result.skipped_finished)}, "
          f"could not run {len(result.cannot_run)}; report with: clipmotion report {args.out}/runs")  # fmt: skip
    return 0
