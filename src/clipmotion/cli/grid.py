"""``clipmotion grid``: train every (task, reward, seed) of an experiment grid."""

from __future__ import annotations

import argparse
import json

from clipmotion.experiments.grid import GridConfig, run_grid
from clipmotion.tasks import PAPER_TASKS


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
    p.add_argument("--steps", type=int, default=500_000)
    p.add_argument("--eval-every", type=int, default=50_000)
    p.add_argument("--out", required=True, help="grid folder (runs/, grid.json, tune/)")
    p.add_argument("--models", help="image models: DIR/<task>/motion-image.safetensors and DIR/<task>/zsrm.safetensors")
    p.add_argument("--backend", choices=("inprocess", "ray"), default="inprocess")
    p.add_argument("--cpus-per-trial", type=float, default=1.0)
    p.add_argument("--ray-num-cpus", type=int, default=2, help="CPUs of the local Ray the grid starts")
    p.add_argument("--ray-address", help="run on an existing Ray cluster (HOST:PORT or auto; default: $RAY_ADDRESS); "
                   "--out must then be on a filesystem every node mounts at the same path")  # fmt: skip
    p.add_argument("--train", default="{}", help='further TrainConfig fields as JSON, e.g. \'{"eval_episodes": 5}\'')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        train = json.loads(args.train)
    except json.JSONDecodeError as e:
        raise ValueError(f"--train must be a JSON object: {e}") from None
    if not isinstance(train, dict):
        raise ValueError("--train must be a JSON object of TrainConfig fields")
    config = GridConfig(
        tasks=args.tasks,
        rewards=args.rewards,
        seeds=args.seeds,
        steps=args.steps,
        eval_every=args.eval_every,
        models=args.models,
        backend=args.backend,
        cpus_per_trial=args.cpus_per_trial,
        ray_num_cpus=args.ray_num_cpus,
        ray_address=args.ray_address,
        train=train,
    )
    result = run_grid(config, args.out)
    print(f"grid: ran {len(result.ran)}, already finished {len(result.skipped_finished)}, "
          f"could not run {len(result.cannot_run)}; report with: clipmotion report {args.out}/runs")  # fmt: skip
    return 0
