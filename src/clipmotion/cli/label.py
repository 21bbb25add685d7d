"""``clipmotion label``: run episodes, print each one's motion timeline and a summary."""

from __future__ import annotations

import argparse
import json

from clipmotion.data import POLICIES, resolve_policy_name
from clipmotion.data.labelling import goal_agreement, label_episodes, label_fractions, timeline
from clipmotion.tasks import TaskSpec, load_task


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
    p.add_argument("--episode-steps", type=int, default=100, help="steps per episode (Metaworld allows up to 500)")
    p.add_argument(
        "--reward",
        default="motion-state",
        help="state reward whose returns are shown (motion-state, motion-progress, default); "
        "other than motion-state, each step's reward is printed too",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    p.set_defaults(func=run)


def report(
    task: TaskSpec, policy: str, episodes: int, seed: int, episode_steps: int = 100, reward: str = "motion-state"
) -> dict:
    """The labelling run as the JSON document that ``--json`` prints."""
    runs = label_episodes(task, policy, episodes, seed, episode_steps, reward)
    goal = goal_agreement(task, runs)
    return {
        "task": {
            "name": task.name,
            "motions": list(task.motion_names),
            "descriptions": list(task.descriptions),
            "n": task.n,
        },
        "policy": policy,
        "reward": reward,
        "seed": seed,
        "episodes": [
            {
                "seed": seed + i,
                "timeline": timeline(r.labels, task),
                "labels": r.labels.tolist(),
                "success": r.episode.success.astype(int).tolist(),
                "reward": [round(float(x), 6) for x in r.rewards],
                "return": float(r.rewards.sum()),
                "env_return": float(r.episode.env_rewards.sum()),
                "succeeded": bool(r.episode.success.any()),
            }
            for i, r in enumerate(runs)
        ],
        "summary": {
            "steps": goal.steps,
            "label_fractions": label_fractions(task, runs),
            "mean_return": float(sum(r.rewards.sum() for r in runs) / len(runs)),
            "success_rate": float(sum(r.episode.success.any() for r in runs) / len(runs)),
            "goal_success_agreement": goal.agreement,
            "goal_precision": goal.precision,
            "goal_recall": goal.recall,
            "goal_steps": goal.goal_steps,
            "success_steps": goal.success_steps,
        },
    }


def print_report(doc: dict) -> None:
    t, s = doc["task"], doc["summary"]
    print(f"{t['name']} · policy {doc['policy']} · {len(doc['episodes'])} episode(s) from seed {doc['seed']}")
    print("motions: " + " → ".join(t["motions"]))
    for ep in doc["episodes"]:
        mark = "success" if ep["succeeded"] else "no success"
        print(f"  episode seed {ep['seed']}: return {ep['return']:.2f} ({mark})")
        print(f"    {ep['timeline']}")
        if doc["reward"] != "motion-state":
            print(f"    {doc['reward']} per step: " + " ".join(f"{r:.2f}" for r in ep["reward"]))
    fr = "  ".join(f"{k} {v:.0%}" for k, v in s["label_fractions"].items())
    name = "motion" if doc["reward"] == "motion-state" else doc["reward"]
    print(f"steps per motion: {fr}")
    print(
        f"mean {name} return {s['mean_return']:.2f} · success rate {s['success_rate']:.0%} · goal label vs "
        f"Metaworld success: agreement {s['goal_success_agreement']:.1%}, precision {s['goal_precision']:.1%}, "
        f"recall {s['goal_recall']:.1%} ({s['goal_steps']} goal / {s['success_steps']} success steps)"
    )


def run(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    doc = report(task, resolve_policy_name(args.policy), args.episodes, args.seed, args.episode_steps, args.reward)
    if args.json:
        print(json.dumps(doc))
    else:
        print_report(doc)
    return 0
