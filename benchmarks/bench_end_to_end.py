"""End to end: samples/s of our trainer vs Stable-Baselines3 TD3 ``learn()`` at the same update-to-data ratio.

Both train on drawer-open-v3 with the motion-state reward for ``--samples`` samples, the
first ``--warmup`` of them uniform random actions, then ``--updates`` gradient updates
after every 100-step episode (SB3: ``train_freq=(1, "episode")``, ``gradient_steps``;
``learning_starts = warmup - 1`` because SB3 trains only once ``num_timesteps >
learning_starts``, our trainer once ``samples >= warmup``, so both do the same number of
updates). Hidden 256, batch 256, one torch thread, SB3 with ``policy_delay=1`` (an actor
step every update, as in our DDPG) and Gaussian action noise. SB3 steps the gymnasium env
``gymnasium.make("clipmotion/<task>", reward=...)``, which is the same Metaworld env and
reward model our sampler steps. The variants alternate, ``--repeats`` times; medians.

Our trainer also evaluates (at 0 and at the end: ``--eval-episodes`` episodes of 500 steps)
and checkpoints; ``train_samples_per_s`` leaves those out (SB3 does neither), and for a
compiled agent the one-off compile time; ``cpu_samples_per_s`` counts the process's CPU time
instead of wall time (on a shared machine a process gets less than a core). From the
measured pieces the script estimates the wall time of a ``--estimate-steps`` trial with
``--estimate-updates`` updates per episode (evaluation every ``--estimate-eval-every``
samples, 10 episodes of 500 steps), as measured and scaled to a whole core.

    .venv/bin/python benchmarks/bench_end_to_end.py --samples 3000 --warmup 1000 --repeats 3
    .venv/bin/python benchmarks/bench_end_to_end.py --variants ours,ours-bf16-compiled,sb3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_trial import Timers, instrument  # noqa: E402

VARIANTS = {
    "ours": {},
    "ours-bf16-compiled": {"precision": "bf16", "compile": True},
    "sb3": None,
}
"""name → our agent's overrides (``DDPGConfig``), or None for SB3 TD3."""


def run_ours(args: argparse.Namespace, agent: dict[str, Any], out: Path) -> dict[str, Any]:
    from clipmotion.experiments.trainer import TrainConfig, Trainer

    cfg = TrainConfig.from_dict({
        "task": args.task, "reward": args.reward, "steps": args.samples, "warmup_samples": args.warmup,
        "updates_per_episode": args.updates, "batch_size": args.batch, "eval_every": 10 * args.samples,
        "eval_episodes": args.eval_episodes, "seed": args.seed,
        "agent": {"hidden_dim": args.hidden, **agent},
    })  # fmt: skip
    trainer = Trainer.create(cfg, out)
    timers = Timers()
    instrument(trainer, timers)
    compile_s = [0.0]
    update = trainer.agent.update
    per_update: list[float] = []

    def timed_update(*a: Any, **k: Any) -> dict[str, float]:
        t = time.perf_counter()
        m = update(*a, **k)
        per_update.append(time.perf_counter() - t)
        compile_s[0] = m.get("compile_s", 0.0)
        return m

    trainer.agent.update = timed_update
    t0, c0 = time.perf_counter(), time.process_time()
    trainer.train()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    trainer.close()
    s = timers.seconds
    side = s.get("evaluate", 0.0) + s.get("checkpoint", 0.0) + s.get("metrics.csv", 0.0)
    n_rand = min(args.warmup, args.samples)
    collect_calls = timers.calls.get("collect", 1)
    random_rounds = -(-n_rand // cfg.episode_steps)
    # collection split: random-action rounds (no act) vs policy rounds, from the per-step act time
    act_s = s.get("collect/act", 0.0)
    policy_samples = args.samples - random_rounds * cfg.episode_steps
    env_per_sample = (s.get("collect", 0.0) - act_s) / args.samples
    eval_steps = 2 * args.eval_episodes * 500
    return {
        "wall_s": wall,
        "samples_per_s": args.samples / wall,
        "train_samples_per_s": args.samples / (wall - side - compile_s[0]),
        "cpu_s": cpu,
        "cpu_samples_per_s": args.samples / cpu,
        "updates": trainer.updates,
        "compile_s": compile_s[0],
        "update_ms": 1e3 * statistics.median(per_update[1:]) if len(per_update) > 1 else float("nan"),
        "sample_ms": 1e3 * s.get("replay.sample", 0.0) / max(timers.calls.get("replay.sample", 1), 1),
        "collect_env_ms_per_sample": 1e3 * env_per_sample,
        "collect_act_ms_per_sample": 1e3 * act_s / max(policy_samples, 1),
        "eval_ms_per_step": 1e3 * s.get("evaluate", 0.0) / eval_steps,
        "checkpoint_s": s.get("checkpoint", 0.0),
        "collect_rounds": collect_calls,
    }


def run_sb3(args: argparse.Namespace) -> dict[str, Any]:
    import gymnasium as gym
    from stable_baselines3 import TD3
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.noise import NormalActionNoise

    import clipmotion  # noqa: F401  (registers clipmotion/<task>)

    env = gym.make(f"clipmotion/{args.task}", reward=args.reward, seed=args.seed)
    model = TD3(
        "MlpPolicy", env, batch_size=args.batch, buffer_size=args.samples, learning_starts=args.warmup - 1,
        train_freq=(1, "episode"), gradient_steps=args.updates, policy_delay=1, tau=0.01,
        action_noise=NormalActionNoise(np.zeros(4), 0.1 * np.ones(4)),
        policy_kwargs={"net_arch": [args.hidden] * 2, "n_critics": 2}, device="cpu", seed=args.seed,
    )  # fmt: skip
    model.set_logger(configure(None, []))
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=args.samples)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return {"wall_s": wall, "samples_per_s": args.samples / wall, "train_samples_per_s": args.samples / wall,
            "cpu_s": cpu, "cpu_samples_per_s": args.samples / cpu, "updates": model._n_updates}  # fmt: skip


def estimate(r: dict[str, Any], args: argparse.Namespace) -> dict[str, float]:
    """Wall time of an ``--estimate-steps`` trial from the measured pieces of one of our runs."""
    n, w, upd = args.estimate_steps, 5000, args.estimate_updates
    updates = (n - w) // 100 * upd + upd
    evals = n // args.estimate_eval_every + 1
    parts = {
        "collect_s": n * r["collect_env_ms_per_sample"] / 1e3 + (n - w) * r["collect_act_ms_per_sample"] / 1e3,
        "updates_s": updates * (r["update_ms"] + r["sample_ms"]) / 1e3,
        "eval_s": evals * 10 * 500 * r["eval_ms_per_step"] / 1e3,
        "compile_s": r["compile_s"],
    }
    parts["total_min"] = sum(parts.values()) / 60
    # the pieces are wall times; on a shared machine a process gets less than a core: scale by its CPU share
    parts["total_min_at_one_full_core"] = parts["total_min"] * r["cpu_s"] / r["wall_s"]
    parts["updates"] = updates
    return {k: round(v, 1) for k, v in parts.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="drawer-open-v3")
    p.add_argument("--reward", default="motion-state")
    p.add_argument("--samples", type=int, default=3000)
    p.add_argument("--warmup", type=int, default=1000)
    p.add_argument("--updates", type=int, default=25, help="updates per 100-step episode")
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--eval-episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--variants", default="ours,sb3", help=f"comma-separated: {', '.join(VARIANTS)}")
    p.add_argument("--estimate-steps", type=int, default=500_000)
    p.add_argument("--estimate-updates", type=int, default=50)
    p.add_argument("--estimate-eval-every", type=int, default=50_000)
    args = p.parse_args()
    torch.set_num_threads(1)
    names = [v for v in args.variants.split(",") if v]
    res: dict[str, list[dict[str, Any]]] = {k: [] for k in names}
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for name in names:
                agent = VARIANTS[name]
                r = run_sb3(args) if agent is None else run_ours(args, agent, Path(tmp) / f"{name}-{i}")
                res[name].append(r)
                print(json.dumps({"variant": name, "repeat": i, **{k: round(v, 3) for k, v in r.items()}}), flush=True)
    load.append(os.getloadavg()[0])
    med = {k: {m: round(statistics.median(r[m] for r in v), 3) for m in v[0]} for k, v in res.items()}
    out: dict[str, Any] = {"config": vars(args), "load_average": load, "median": med}
    if "sb3" in res:
        for metric in ("samples_per_s", "train_samples_per_s", "cpu_samples_per_s"):
            out[f"median_ratio_to_sb3_{metric}"] = {
                k: round(statistics.median(a[metric] / b[metric] for a, b in zip(v, res["sb3"], strict=True)), 3)
                for k, v in res.items() if k != "sb3"
            }  # fmt: skip
    # medians of the pieces, but the compile time of the first run (later agents reuse its graphs)
    pieces = {k: {m: statistics.median(r[m] for r in v) for m in v[0]} for k, v in res.items() if k != "sb3"}
    first_compile = {k: max(r["compile_s"] for r in res[k]) for k in pieces}
    out["estimate"] = {k: estimate({**m, "compile_s": first_compile[k]}, args) for k, m in pieces.items()}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
