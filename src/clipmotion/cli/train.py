"""``clipmotion train``: train the DDPG agent on a task with a reward model; ``--resume`` a run."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from typing import Any

from clipmotion.agents import DDPGConfig
from clipmotion.experiments.trainer import TrainConfig, Trainer

_AGENT_FLAGS = {f.name: f.type for f in fields(DDPGConfig)}


def _option(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"reward option must be KEY=VALUE, got {text!r}")
    return key, value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the DDPG agent (writes a run folder; --resume continues one)")
    p.add_argument("--task", help="a shipped task name or the path of a .toml spec")
    p.add_argument("--reward", default=None, help="reward model: default, motion-state, motion-image, zsrm, …")
    p.add_argument(
        "--reward-option",
        action="append",
        type=_option,
        default=[],
        metavar="KEY=VALUE",
        help="option of the reward model, e.g. model=CKPT (repeatable)",
    )
    p.add_argument("--steps", type=int, help="environment samples (default 500000)")
    p.add_argument("--seed", type=int)
    p.add_argument("--out", help="run folder to create")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its latest checkpoint")
    p.add_argument("--eval-every", type=int, help="evaluate and checkpoint every N samples (default 50000)")
    p.add_argument("--eval-episodes", type=int, help="deterministic episodes per evaluation (default 10)")
    p.add_argument("--eval-horizon", type=int, help="steps per evaluation episode (default 500)")
    p.add_argument("--episode-steps", type=int, help="steps per training episode (default 100)")
    p.add_argument("--updates-per-episode", type=int, help="updates after each collected episode (default 25)")
    p.add_argument("--warmup", type=int, dest="warmup_samples", help="random-action samples first (default 5000)")
    p.add_argument("--batch-size", type=int)
    p.add_argument("--buffer-size", type=int, help="replay capacity (default: --steps)")
    p.add_argument("--backend", choices=("inprocess", "ray"), help="sampling backend (default inprocess)")
    p.add_argument("--workers", type=int, help="sampler workers (default 1)")
    p.add_argument("--ray-num-cpus", type=int, help="num_cpus for ray.init (default: --workers)")
    p.add_argument("--torch-threads", type=int)
    p.add_argument("--render-size", type=int, help="frame size for image reward models (default: the model's)")
    p.add_argument("--camera", help="camera for image reward models (default: the model's)")
    p.add_argument(
        "--agent",
        action="append",
        type=_option,
        default=[],
        metavar="FIELD=VALUE",
        help=f"DDPG hyper-parameter (repeatable): {', '.join(_AGENT_FLAGS)}",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _agent_config(pairs: list[tuple[str, str]]) -> DDPGConfig:
    values: dict[str, Any] = {}
    for key, text in pairs:
        if key not in _AGENT_FLAGS:
            raise ValueError(f"unknown agent field {key!r}; known: {', '.join(_AGENT_FLAGS)}")
        if _AGENT_FLAGS[key] in ("str", str):  # precision=bf16: a bare word, not JSON
            values[key] = text
            continue
        try:
            values[key] = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"agent field {key}: {text!r} is not a number") from e
    return DDPGConfig(**values)


_TRAIN_FLAGS = (
    "steps", "seed", "eval_every", "eval_episodes", "eval_horizon", "episode_steps", "updates_per_episode",
    "warmup_samples", "batch_size", "buffer_size", "backend", "workers", "ray_num_cpus", "torch_threads",
    "render_size", "camera", "reward",
)  # fmt: skip


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    if not args.task:
        raise ValueError("--task is required for a new run (or give --resume RUN_DIR)")
    values = {k: getattr(args, k) for k in _TRAIN_FLAGS if getattr(args, k) is not None}
    return TrainConfig(
        task=args.task,
        reward_options=dict(args.reward_option),
        agent=_agent_config(args.agent),
        **values,
    )


def run(args: argparse.Namespace) -> int:
    if args.resume:
        if args.out or args.task:
            raise ValueError("--resume continues a run from its own config.json; do not combine it with --task/--out")
        trainer = Trainer.resume(args.resume, steps=args.steps)
    else:
        if not args.out:
            raise ValueError("--out DIR is required for a new run")
        trainer = Trainer.create(config_from_args(args), args.out)
    try:
        rows = trainer.train(progress=not args.no_progress)
    finally:
        trainer.close()
    last = rows[-1]
    print(
        f"{trainer.run.path}: {last['samples']} samples, {last['updates']} updates · success "
        f"{last['success_rate']:.0%} (within {trainer.config.eval_early_steps} steps "
        f"{last['success_rate_early']:.0%}) · metrics in {trainer.run.metrics_path}"
    )
    return 0
