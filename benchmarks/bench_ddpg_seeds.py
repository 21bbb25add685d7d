"""Updates/s of N DDPG seeds in one process: one :class:`BatchedDDPG` vs N separate agents.

Both do the same work: every seed's update (critic, actor, Polyak) on its own batch of
``--batch`` sampled from its own filled replay buffer, hidden 256, depth 2, one torch
thread (``--precision``, ``--compile``: the same for both). "separate" updates N
``DDPGAgent`` s one after the other in the same process (as N processes sharing one core
would, minus the context switches); "batched" runs the N seeds as one batched network.
``--processes``: also "processes", N forked processes with one agent each, all on the one
core the whole benchmark is pinned to (the issue's bar: N separate runs on the same core),
timed from the first process's start to the last one's end. Timings alternate, ``--repeats``
times; medians and the median of the per-repeat ratios. Rates are seed-updates/s (N per
batched update).

    .venv/bin/python benchmarks/bench_ddpg_seeds.py --seeds 3 --repeats 7 --updates 50
    .venv/bin/python benchmarks/bench_ddpg_seeds.py --seeds 3 --repeats 5 --updates 30 --processes --cpu 1
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from clipmotion.agents import DDPGAgent, DDPGConfig
from clipmotion.agents.batched import BatchedDDPG, stack_batches
from common import ACTION_DIM, OBS_DIM, add_update_flags, filled_buffer


def agent_config(args: argparse.Namespace) -> DDPGConfig:
    return DDPGConfig(
        hidden_dim=args.hidden,
        actor_depth=args.depth,
        critic_depth=args.depth,
        precision=args.precision,
        compile=args.compile,
    )


def process_worker(args: argparse.Namespace, seed: int, conn) -> None:  # noqa: ANN001 - a Pipe end
    """One seed's agent in its own process: for every number of updates received, run them and
    send back the (start, end) of that stretch on the system-wide monotonic clock."""
    torch.set_num_threads(args.threads)
    agent = DDPGAgent(OBS_DIM, ACTION_DIM, agent_config(args), seed=seed)
    buf, rng = filled_buffer(args.buffer, seed), np.random.default_rng(seed)
    for _ in range(5):  # warm-up, as in-process
        agent.update(buf.sample(args.batch, rng), 0)
    conn.send("ready")
    while (k := conn.recv()) is not None:
        start = time.perf_counter()
        for _ in range(k):
            agent.update(buf.sample(args.batch, rng), 0)
        conn.send((start, time.perf_counter()))


def process_runner(args: argparse.Namespace) -> tuple[Callable[[int], float], Callable[[], None]]:
    """N forked single-agent processes; returns the run (all N at once, giving the wall time from
    the first one's start to the last one's end) and a stop."""
    ctx = mp.get_context("fork")
    pipes, procs = [], []
    for seed in range(args.seeds):
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=process_worker, args=(args, seed, child), daemon=True)
        proc.start()
        pipes.append(parent)
        procs.append(proc)
    for conn in pipes:
        if conn.recv() != "ready":
            raise RuntimeError("a seed process did not start")

    def run(k: int) -> float:
        for conn in pipes:
            conn.send(k)
        spans = [conn.recv() for conn in pipes]
        return max(end for _, end in spans) - min(start for start, _ in spans)

    def stop() -> None:
        for conn in pipes:
            conn.send(None)
        for proc in procs:
            proc.join(timeout=30)

    return run, stop


def runners(args: argparse.Namespace) -> dict[str, Callable[[int], float | None]]:
    cfg = agent_config(args)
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
    p.add_argument("--processes", action="store_true", help="also time N separate processes on one core")
    p.add_argument(
        "--cpu", type=int, help="pin the benchmark (and its processes) to this CPU (with --processes: 0 by default)"
    )
    args = p.parse_args()
    if args.cpu is None and args.processes:
        args.cpu = 0
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})  # before forking: the seed processes inherit it
    torch.set_num_threads(args.threads)
    stop = None
    if args.processes:
        run_processes, stop = process_runner(args)
    runs = runners(args)
    for run in runs.values():
        run(5)  # warm-up
    if args.processes:
        runs["processes"] = run_processes
    rates: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.repeats):
        for name, run in runs.items():
            t = time.perf_counter()
            spans = run(args.updates)  # the processes time themselves
            wall = spans if spans is not None else time.perf_counter() - t
            rates[name].append(args.seeds * args.updates / wall)
    if stop is not None:
        stop()
    ratios = [b / s for b, s in zip(rates["batched"], rates["separate"], strict=True)]
    out = {
        "config": vars(args),
        "torch": torch.__version__,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "median_seed_updates_per_s": {k: round(statistics.median(v), 1) for k, v in rates.items()},
        "all_seed_updates_per_s": {k: [round(x, 1) for x in v] for k, v in rates.items()},
        "median_ratio_batched_to_separate": round(statistics.median(ratios), 2),
    }
    if args.processes:
        per_repeat = [b / s for b, s in zip(rates["batched"], rates["processes"], strict=True)]
        out["median_ratio_batched_to_processes"] = round(statistics.median(per_repeat), 2)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
