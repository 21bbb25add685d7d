"""Where the wall time of a whole training trial goes: collection, labelling, replay, updates, evaluation, I/O.

Runs one in-process :class:`Trainer` (the grid's agent config by default) with wall-clock
timers wrapped around the pieces of the loop, and prints each piece's share of the run's
wall time. Timers nest: ``collect`` includes the policy's ``act`` and the env step, the env
step includes Metaworld's physics and ``evaluate_state``; ``evaluate`` includes its own
``act`` and env steps. ``other`` is the loop's own code (the part of ``train`` no timer covers).

    .venv/bin/python benchmarks/bench_trial.py --task drawer-open-v3 --reward motion-progress --steps 20000
    .venv/bin/python benchmarks/bench_trial.py --steps 20000 --cprofile 30   # and the top 30 functions
    .venv/bin/python benchmarks/bench_trial.py --env-steps   # the Metaworld step of the six paper tasks, fast contacts

``--train`` takes the same JSON overrides as ``clipmotion grid --train``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

GRID_TRAIN = {"updates_per_episode": 25, "warmup_samples": 5000, "eval_every": 10000, "eval_episodes": 10,
              "agent": {"hidden_dim": 128, "n_step": 3}}  # fmt: skip
"""The grid's config of results/progress-100k (``--train``'s default)."""


class Timers:
    """Inclusive wall time and calls per nested path (``collect/env.step/physics``)."""

    def __init__(self) -> None:
        self.stack: list[str] = []
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            self.stack.append(name)
            key = "/".join(self.stack)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[key] += time.perf_counter() - t0
                self.calls[key] += 1
                self.stack.pop()

        return timed

    def patch(self, obj: Any, attr: str, name: str | None = None) -> None:
        setattr(obj, attr, self.wrap(name or attr, getattr(obj, attr)))


def instrument(trainer: Any, timers: Timers) -> None:
    """Wrap timers around the trainer's pieces (instance attributes only: nothing global changes)."""
    p = timers.patch
    p(trainer.sampler, "collect")
    p(trainer.agent, "actor_state")
    p(trainer.buffer, "add", "replay.add")
    p(trainer.buffer, "sample", "replay.sample")
    p(trainer.buffer, "save", "replay.npz")
    p(trainer.reward_model, "rewards", "label")
    p(trainer.agent, "update")
    p(trainer.evaluator, "run", "evaluate")
    p(trainer.evaluator.motion_reward, "rewards", "label")
    p(trainer, "save_checkpoint", "checkpoint")
    p(trainer.run, "write_metrics", "metrics.csv")
    p(trainer.writer, "add_scalar", "tensorboard")
    p(trainer.writer, "flush", "tensorboard")
    envs = [w.env for w in getattr(trainer.sampler, "workers", [])] + [trainer.evaluator.env]
    for w in getattr(trainer.sampler, "workers", []):
        p(w.policy, "act")
    for env in envs:
        if env is not env.unwrapped:  # StageObservation (the stage tracker) around the Metaworld env
            p(env, "step", "stage.step")
            p(env.tracker, "step", "stage.track")
        mw = env.unwrapped
        p(mw, "step", "env.step")
        p(mw, "reset", "env.reset")
        sim = mw.sim
        p(sim, "do_simulation", "physics")
        p(sim, "evaluate_state")
        p(sim, "_get_obs", "get_obs")
    # evaluation acts through the trainer's agent; the samplers' policies are wrapped above
    trainer.agent.act = timers.wrap("act", trainer.agent.act)


def breakdown(timers: Timers, total: float) -> list[dict[str, Any]]:
    """Rows ``part, seconds, share, calls, ms_per_call, self_s`` in the order of the paths."""
    rows = []
    for key in sorted(timers.seconds):
        s = timers.seconds[key]
        depth = key.count("/") + 1
        children = sum(v for k, v in timers.seconds.items() if k.startswith(key + "/") and k.count("/") == depth)
        n = timers.calls[key]
        rows.append({"part": key, "seconds": round(s, 2), "share": round(s / total, 4), "calls": n,
                     "ms_per_call": round(1e3 * s / n, 3), "self_s": round(s - children, 2)})  # fmt: skip
    rest = total - sum(v for k, v in timers.seconds.items() if "/" not in k)
    rows.append({"part": "other", "seconds": round(rest, 2), "share": round(rest / total, 4), "calls": 1,
                 "ms_per_call": round(1e3 * rest, 1), "self_s": round(rest, 2)})  # fmt: skip
    return rows


def run_trial(args: argparse.Namespace, out: Path) -> dict[str, Any]:
    import torch

    from clipmotion.experiments.trainer import TrainConfig, Trainer

    train = json.loads(args.train)
    cfg = TrainConfig.from_dict({"task": args.task, "reward": args.reward, "steps": args.steps, "seed": args.seed,
                                 **train})  # fmt: skip
    torch.set_num_threads(cfg.torch_threads)
    trainer = Trainer.create(cfg, out)
    timers = Timers()
    instrument(trainer, timers)
    prof = cProfile.Profile() if args.cprofile else None
    t0 = time.perf_counter()
    if prof is not None:
        prof.enable()
    rows = trainer.train()
    if prof is not None:
        prof.disable()
    total = time.perf_counter() - t0
    trainer.close()
    result: dict[str, Any] = {
        "config": cfg.to_dict(),
        "wall_s": round(total, 1),
        "samples_per_s": round(cfg.steps / total, 1),
        "updates": trainer.updates,
        "final_success_rate": rows[-1]["success_rate"],
        "parts": breakdown(timers, total),
    }
    if prof is not None:
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(args.cprofile)
        result["cprofile_tottime"] = s.getvalue()
    return result


def print_table(result: dict[str, Any]) -> None:
    print(f"wall {result['wall_s']} s · {result['samples_per_s']} samples/s · {result['updates']} updates · "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    print("| part | s | share of wall | calls | ms/call | self s |")
    print("|---|---|---|---|---|---|")
    for r in result["parts"]:
        depth = r["part"].count("/")
        name = "&nbsp;&nbsp;" * depth + r["part"].rsplit("/", 1)[-1]
        print(f"| {name} | {r['seconds']:.2f} | {100 * r['share']:.1f}% | {r['calls']} | {r['ms_per_call']:.3f} | "
              f"{r['self_s']:.2f} |")  # fmt: skip


PAPER_TASKS = ("button-press-v3", "drawer-open-v3", "plate-slide-side-v3", "pick-place-v3", "push-back-v3",
               "window-close-v3")  # fmt: skip


def env_steps(tasks: list[str], episodes: int, repeats: int) -> None:
    """ms per Metaworld step of each task and its parts, unmodified vs with the vectorised contact check
    (:mod:`clipmotion.envs.contacts`); uniform random actions, 100-step episodes, the two alternating."""
    import statistics

    import numpy as np

    from clipmotion.envs import make_env
    from clipmotion.envs.contacts import use_fast_contacts

    def one(task: str, fast: bool) -> dict[str, float]:
        env = make_env(task, seed=0)
        if fast:
            use_fast_contacts(env)
        timers = Timers()
        mw = env.unwrapped
        timers.patch(mw, "step")
        timers.patch(mw.sim, "do_simulation", "physics")
        timers.patch(mw.sim, "evaluate_state")
        timers.patch(mw.sim, "_get_obs", "get_obs")
        rng = np.random.default_rng(0)
        for ep in range(episodes):
            env.reset(seed=ep)
            for _ in range(100):
                env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        env.close()
        n = timers.calls["step"]
        return {k.split("/")[-1]: 1e3 * v / n for k, v in timers.seconds.items() if k.startswith("step")}

    print("| task | Metaworld step ms | physics | `_get_obs` | `evaluate_state` | the rest | step with fast contacts |"
          " ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for task in tasks:
        runs: dict[bool, list[dict[str, float]]] = {False: [], True: []}
        for _ in range(repeats):
            for fast in (False, True):
                runs[fast].append(one(task, fast))
        ms = {k: statistics.median(r[k] for r in runs[False]) for k in runs[False][0]}
        fast_ms = statistics.median(r["step"] for r in runs[True])
        ratio = statistics.median(a["step"] / b["step"] for a, b in zip(runs[False], runs[True], strict=True))
        rest = ms["step"] - ms["physics"] - ms["get_obs"] - ms["evaluate_state"]
        print(f"| {task} | {ms['step']:.3f} | {ms['physics']:.3f} | {ms['get_obs']:.3f} | {ms['evaluate_state']:.3f} | "
              f"{rest:.3f} | {fast_ms:.3f} | {ratio:.2f}× |")  # fmt: skip
    print(f"load average {os.getloadavg()[0]:.2f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="drawer-open-v3")
    p.add_argument("--reward", default="motion-progress")
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--train", default=json.dumps(GRID_TRAIN), help="TrainConfig overrides (JSON)")
    p.add_argument("--cprofile", type=int, default=0, help="also profile with cProfile, print this many functions")
    p.add_argument("--json", default="", help="also write the result to this file")
    p.add_argument("--env-steps", action="store_true", help="instead: time the Metaworld step of the six paper tasks")
    p.add_argument("--env-episodes", type=int, default=10)
    p.add_argument("--env-repeats", type=int, default=3)
    args = p.parse_args()
    if args.env_steps:
        env_steps(list(PAPER_TASKS), args.env_episodes, args.env_repeats)
        return
    with tempfile.TemporaryDirectory() as tmp:
        result = run_trial(args, Path(tmp) / "run")
    print_table(result)
    if args.cprofile:
        print(result["cprofile_tottime"])
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
