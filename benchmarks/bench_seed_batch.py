"""Whole trials of N seeds: one process with a batched agent (``grid --seeds-per-process N``) vs
the N seeds' runs one after another (what N processes on one core amount to).

Both train the same N runs of ``--task`` / ``--reward`` for ``--samples`` samples each
(collection in the sampler, reward labelling, replay sampling, updates, evaluation at the
start and the end, checkpoints, TensorBoard), with one torch thread, into temporary run
folders. "separate": ``Trainer`` per seed, one after the other; "batched": one
``SeedBatchTrainer``. The two alternate, ``--repeats`` times; medians of the wall times and
of the per-repeat ratios. Samples/s counts every seed's samples.

    .venv/bin/python benchmarks/bench_seed_batch.py --seeds 3 --samples 15000 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import torch

import common  # noqa: F401  (MUJOCO_GL)
from clipmotion.experiments.seed_batch import SeedBatchTrainer
from clipmotion.experiments.trainer import TrainConfig, Trainer


def configs(args: argparse.Namespace) -> list[TrainConfig]:
    train = json.loads(args.train)
    return [
        TrainConfig.from_dict(
            {
                **train,
                "task": args.task,
                "reward": args.reward,
                "seed": s,
                "steps": args.samples,
                "eval_every": args.samples,
            }
        )  # fmt: skip
        for s in range(args.seeds)
    ]


def run_separate(cfgs: list[TrainConfig], root: Path) -> None:
    for c in cfgs:
        t = Trainer.create(c, root / f"seed{c.seed}")
        t.train()
        t.close()


def run_batched(cfgs: list[TrainConfig], root: Path) -> None:
    b = SeedBatchTrainer.create(cfgs, [root / f"seed{c.seed}" for c in cfgs])
    b.train()
    b.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--samples", type=int, default=15_000, help="samples per seed")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--task", default="drawer-open-v3")
    p.add_argument("--reward", default="motion-state")
    p.add_argument(
        "--train",
        default='{"updates_per_episode": 50, "warmup_samples": 5000, "eval_episodes": 2, '
        '"agent": {"hidden_dim": 256, "n_step": 3}}',
        help="further TrainConfig fields as JSON (default: the 500K trial's agent, hidden 256, 50 updates/episode)",
    )
    args = p.parse_args()
    torch.set_num_threads(1)
    cfgs = configs(args)
    runs = {"separate": run_separate, "batched": run_batched}
    times: dict[str, list[float]] = {k: [] for k in runs}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for name, fn in runs.items():
                t0 = time.perf_counter()
                fn(cfgs, Path(tmp) / f"{name}{r}")
                times[name].append(time.perf_counter() - t0)
    ratios = [s / b for s, b in zip(times["separate"], times["batched"], strict=True)]
    total = args.seeds * args.samples
    out = {
        "config": vars(args),
        "torch": torch.__version__,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "median_wall_s": {k: round(statistics.median(v), 1) for k, v in times.items()},
        "median_samples_per_s": {k: round(total / statistics.median(v), 1) for k, v in times.items()},
        "all_wall_s": {k: [round(x, 1) for x in v] for k, v in times.items()},
        "median_speedup_batched_over_separate": round(statistics.median(ratios), 2),
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
