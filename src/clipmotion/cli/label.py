"""``clipmotion label``: run episodes, print each one's motion timeline and a summary."""

from __future__ import annotations

import argparse
import json

from clipmotion.data import POLICIES, resolve_policy_name
from clipmotion.data.labelling import format_report, label_report
from clipmotion.envs import PAPER_EPISODE_STEPS
from clipmotion.tasks import load_task


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("label", help="label the transitions of policy episodes with the task's motions")
    p.add_argument("--task", required=True, help="a shipped task name or the path of a .toml spec")
    p.add_argument(
        "--policy",
        default="expert",
        help=f"{', '.join(POLICIES)}, or a training run folder RUN_DIR[@CHECKPOINT] (its trained agent)",
    )
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="episode i has seed SEED+i, printed with it; --seed SEED+i --episodes 1 repeats that episode",
    )
    p.add_argument(
        "--episode-steps",
        type=int,
        default=PAPER_EPISODE_STEPS,
        help="steps per episode (default: %(default)s; Metaworld allows up to 500)",
    )
    p.add_argument(
        "--reward",
        default="motion-state",
        help="state reward whose returns are shown (motion-state, motion-progress, default); "
        "other than motion-state, each step's reward is printed too",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    policy = resolve_policy_name(args.policy)
    doc = label_report(task, policy, args.episodes, args.seed, args.episode_steps, args.reward)
    print(json.dumps(doc) if args.json else format_report(doc))
    return 0
