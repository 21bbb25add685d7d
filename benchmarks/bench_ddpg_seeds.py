"""Updates/s of N DDPG seeds in one process: one :class:`BatchedDDPG` vs N separate agents.

Both do the same work: every seed's update (critic, actor, Polyak) on its own batch of
``--batch`` sampled from its own filled replay buffer, hidden 256, depth 2, one torch
thread (``--precision``, ``--compile``: the same for both). "separate" updates N
``DDPGAgent`` s one after the other in the same process (as N processes sharing one core
would, minus the context switches); "batched" runs the N seeds as one batched network.
Timings alternate, ``--repeats`` times; medians and the median of the per-repeat ratios.
Rates are seed-updates/s (N per batched update).

    .venv/bin/python benchmarks/bench_ddpg_seeds.py --seeds 3 --repeats 7 --updates 50
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from clipmotion.agents import DDPGAgent, DDPGConfig
from clipmotion.agents.batched import BatchedDDPG, stack_batches
from common import ACTION_DIM, OBS_DIM, add_update_flags, filled_buffer


def runners(args: argparse.Namespace) -> dict[str, Callable[[int], None]]:
    cfg = DDPGConfig(
        hidden_dim=args.hidden,
        actor_depth=args.depth,
        critic_depth=args.depth,
        precision=args.precision,
        compile=args.compile,
    )
    seeds = list(range(args.seeds))
    buffers = [filled_buffer(args.buffer, s) for s in seeds]
    rngs = [np.random.default_rng(s) for s in seeds]
    separate = [DDPGAgent(OBS_DIM, ACTION_DIM, cfg, seed=s) for s in seeds]
    batched = BatchedDDPG(OBS_DIM, ACTION_DIM, cfg, seeds=seeds)

    def run_separate(k: int) -> None:
        for _ in range(k):
            for agent, buf, rng in zip(separate, buffers, rngs, strict=True):
                agent.update(buf.sample(args.batch, rng), 0)

    def run_batched(k: int) -> None:
        for _ in range(k):
            per_seed = [buf.sample(args.batch, rng) for buf, rng in zip(buffers, rngs, strict=True)]
            batched.update(stack_batches(per_seed), 0)  # (N, B, …)

    return {"separate": run_separate, "batched": run_batched}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    add_update_flags(p, repeats=7, updates=50)
    p.add_argument("--precision", default="fp32", help="DDPGConfig.precision of both: fp32 or bf16")
    p.add_argument("--compile", action="store_true", help="DDPGConfig.compile=True for both (compiled in the warm-up)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    runs = runners(args)
    for run in runs.values():
        run(5)  # warm-up
    rates: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.repeats):
        for name, run in runs.items():
            t = time.perf_counter()
            run(args.updates)
            rates[name].append(args.seeds * args.updates / (time.perf_counter() - t))
    ratios = [b / s for b, s in zip(rates["batched"], rates["separate"], strict=True)]
    out = {
        "config": vars(args),
        "torch": torch.__version__,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "median_seed_updates_per_s": {k: round(statistics.median(v), 1) for k, v in rates.items()},
        "all_seed_updates_per_s": {k: [round(x, 1) for x in v] for k, v in rates.items()},
        "median_ratio_batched_to_separate": round(statistics.median(ratios), 2),
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
