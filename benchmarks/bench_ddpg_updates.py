"""Gradient updates/s: our DDPG agent vs Stable-Baselines3's TD3 doing the same work per update.

Both: two critics, actor updated every step (TD3 ``policy_delay=1``), target-policy
smoothing, Polyak targets, batch 256, hidden width 256, depth 2, sampling the batch from a
filled replay buffer as part of each update. Our agent runs in each of ``--variants``
(``fp32`` eager, ``bf16`` autocast, ``compiled``, ``bf16+compiled``; ``fused`` and ``bf16+fused``
add the hand-written LayerNorm+SiLU kernel to an eager update; ``DDPGConfig.precision``,
``.compile`` and ``.fused``). Timings alternate between all of them, repeat ``--repeats``
times, and report medians and each variant's median ratio to SB3 (ratios per repeat).
Compile time is paid in the warm-up and reported apart.

    .venv/bin/python benchmarks/bench_ddpg_updates.py --threads 1 --repeats 7 --updates 100

``--profile`` instead runs each implementation once under ``torch.profiler`` and prints
where an update's CPU time goes, grouped (matmuls, activations, LayerNorm, optimiser,
the rest), in milliseconds per update.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from clipmotion.agents import DDPGAgent, DDPGConfig
from common import ACTION_DIM, OBS_DIM, add_update_flags, filled_buffer

VARIANTS = {
    "fp32": {},
    "bf16": {"precision": "bf16"},
    "compiled": {"compile": True},
    "bf16+compiled": {"precision": "bf16", "compile": True},
    "fused": {"fused": True},
    "bf16+fused": {"precision": "bf16", "fused": True},
}


def ours(args: argparse.Namespace, variant: str = "fp32") -> Callable[[int], None]:
    cfg = DDPGConfig(hidden_dim=args.hidden, actor_depth=args.depth, critic_depth=args.depth, **VARIANTS[variant])
    agent = DDPGAgent(OBS_DIM, ACTION_DIM, cfg, seed=0)
    buf = filled_buffer(args.buffer, seed=0)
    rng = np.random.default_rng(1)

    def run(k: int) -> None:
        for _ in range(k):
            metrics = agent.update(buf.sample(args.batch, rng), 0)
        run.compile_s = metrics.get("compile_s")  # type: ignore[attr-defined]

    return run


def sb3(args: argparse.Namespace) -> Callable[[int], None]:
    from stable_baselines3 import TD3
    from stable_baselines3.common.logger import configure

    env = gym.make("Pendulum-v1")  # only for the spaces; swapped to 39/4 dims below
    env.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    env.action_space = gym.spaces.Box(-1, 1, (ACTION_DIM,), np.float32)
    model = TD3(
        "MlpPolicy",
        env,
        batch_size=args.batch,
        buffer_size=args.buffer,
        learning_starts=0,
        policy_delay=1,
        tau=0.01,
        policy_kwargs={"net_arch": [args.hidden] * args.depth, "n_critics": 2},
        device="cpu",
        seed=0,
    )
    rng = np.random.default_rng(0)
    rb = model.replay_buffer
    n = args.buffer
    rb.observations[:n, 0] = rng.normal(size=(n, OBS_DIM))
    rb.next_observations[:n, 0] = rng.normal(size=(n, OBS_DIM))
    rb.actions[:n, 0] = rng.uniform(-1, 1, (n, ACTION_DIM))
    rb.rewards[:n, 0] = rng.random(n)
    rb.full = True  # buffer_size == n: every slot is filled
    model.set_logger(configure(None, []))

    def run(k: int) -> None:
        model.train(gradient_steps=k, batch_size=args.batch)

    return run


OP_GROUPS = {
    "matmul": ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm"),
    "activation": ("aten::silu", "aten::silu_backward", "aten::relu", "aten::clamp_min", "aten::threshold_backward"),
    "layernorm": ("aten::native_layer_norm", "aten::native_layer_norm_backward", "aten::addcmul"),
    "optimizer": ("aten::_fused_adam_", "aten::_foreach_lerp_", "aten::lerp_"),
}


def profile(runs: dict[str, Callable[[int], None]], updates: int) -> dict[str, dict[str, float]]:
    """Milliseconds of self CPU time per update, by op group (``OP_GROUPS``; the rest is "other")."""
    out = {}
    for name, run in runs.items():
        with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
            run(updates)
        groups = dict.fromkeys([*OP_GROUPS, "other"], 0.0)
        for event in prof.key_averages():
            if not event.key.startswith("aten::"):
                continue  # wrapper ranges (Optimizer.step#..., autograd nodes) would count twice
            group = next((g for g, ops in OP_GROUPS.items() if event.key in ops), "other")
            groups[group] += event.self_cpu_time_total / 1e3 / updates
        groups["total"] = sum(groups.values())
        out[name] = {k: round(v, 2) for k, v in groups.items()}
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_update_flags(p, repeats=5, updates=200)
    p.add_argument(
        "--variants",
        default="fp32,fused,bf16,compiled,bf16+compiled",
        help=f"ours, comma-separated: {', '.join(VARIANTS)}",
    )
    p.add_argument("--no-sb3", action="store_true", help="ours only (no ratios)")
    p.add_argument("--profile", action="store_true", help="print ms per update by op group instead")
    p.add_argument("--json", help="also write the results here")
    return p


def main() -> None:
    p = _parser()
    args = p.parse_args()
    variants = [v for v in args.variants.split(",") if v]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        p.error(f"unknown variant(s) {unknown}; known: {', '.join(VARIANTS)}")
    torch.set_num_threads(args.threads)
    runs = {f"clipmotion_{v}": ours(args, v) for v in variants}
    if not args.no_sb3:
        runs["sb3_td3"] = sb3(args)
    compile_s = {}
    for name, run in runs.items():
        run(20)  # warm-up (and compile)
        if getattr(run, "compile_s", None) is not None:
            compile_s[name] = round(run.compile_s, 1)
    if args.profile:
        print(json.dumps({"config": vars(args), "ms_per_update": profile(runs, args.updates)}, indent=1))
        return
    rates: dict[str, list[float]] = {k: [] for k in runs}
    cpu_rates: dict[str, list[float]] = {k: [] for k in runs}  # per second of this thread's CPU time
    for _ in range(args.repeats):
        for name, run in runs.items():
            t, c = time.perf_counter(), time.thread_time()
            run(args.updates)
            rates[name].append(args.updates / (time.perf_counter() - t))
            cpu_rates[name].append(args.updates / (time.thread_time() - c))
    out = {
        "config": vars(args),
        "torch": torch.__version__,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "compile_s": compile_s,
        "median_updates_per_s": {k: round(statistics.median(v), 1) for k, v in rates.items()},
        "all_updates_per_s": {k: [round(x, 1) for x in v] for k, v in rates.items()},
        # CPU time of the (single) compute thread: what a core of its own would give, whatever
        # else shares the machine (time slices lost to other processes do not count)
        "median_updates_per_cpu_s": {k: round(statistics.median(v), 1) for k, v in cpu_rates.items()},
    }
    out.update(_ratios(rates))
    out.update({f"{k}_cpu": v for k, v in _ratios(cpu_rates).items()})
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


def _ratios(rates: dict[str, list[float]]) -> dict[str, dict[str, float]]:
    """Per-repeat ratios (side by side), then their medians: to SB3 and over our fp32 eager."""
    out: dict[str, dict[str, float]] = {}
    base = rates.get("sb3_td3")
    if base:
        out["median_ratio_to_sb3"] = {
            k: round(statistics.median(r / b for r, b in zip(v, base, strict=True)), 2)
            for k, v in rates.items()
            if k != "sb3_td3"
        }
    if "clipmotion_fp32" in rates:
        out["median_speedup_over_fp32"] = {
            k: round(statistics.median(r / b for r, b in zip(v, rates["clipmotion_fp32"], strict=True)), 2)
            for k, v in rates.items()
            if k.startswith("clipmotion_")
        }
    return out


if __name__ == "__main__":
    main()
