"""``clipmotion train``: train the DDPG agent on a task with a reward model; ``--resume`` a run."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from typing import Any

from clipmotion.agents import DDPGConfig
from clipmotion.cli.config_flags import add_config_flags, config_values
from clipmotion.experiments.sampling import BACKENDS, WARMUP_POLICIES
from clipmotion.experiments.trainer import TrainConfig, Trainer
from clipmotion.rewards import option_value

_AGENT_FLAGS = {f.name: f.type for f in fields(DDPGConfig)}
_NOT_FLAGS = ("reward_options", "agent")
"""TrainConfig fields with flags of their own (``--reward-option``, ``--agent``); every other field
is a flag named after it (``--warmup`` for ``warmup_samples``), its help the field's docstring."""


def _option(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"reward option must be KEY=VALUE, got {text!r}")
    return key, value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the DDPG agent (writes a run folder; --resume continues one)")
    add_config_flags(
        p,
        TrainConfig,
        skip=_NOT_FLAGS,
        flags={"warmup_samples": ["--warmup"]},
        choices={"backend": BACKENDS, "warmup_policy": WARMUP_POLICIES},
    )
    p.add_argument(
        "--reward-option",
        action="append",
        type=_option,
        default=[],
        metavar="KEY=VALUE",
        help="option of the reward model, e.g. model=CKPT (repeatable)",
    )
    p.add_argument("--out", help="run folder to create")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its latest checkpoint")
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
        if key in values:  # a script's option and its fixed flag: neither may silently win
            raise ValueError(f"agent field {key} given twice (--agent {key}=…): give it once")
        if _AGENT_FLAGS[key] in ("str", str):  # precision=bf16: a bare word, not JSON
            values[key] = text
            continue
        try:
            values[key] = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"agent field {key}: {text!r} is not a number") from e
    return DDPGConfig(**values)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    if not args.task:
        raise ValueError("--task is required for a new run (or give --resume RUN_DIR)")
    return TrainConfig(
        **config_values(args, TrainConfig, _NOT_FLAGS),
        reward_options={key: option_value(text) for key, text in args.reward_option},
        agent=_agent_config(args.agent),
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
