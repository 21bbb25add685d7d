"""Label whole episodes with the state labeller and summarise them.

Used by ``clipmotion label`` and the demo: run a policy, label every transition in one
batched call, and compare the goal label with Metaworld's ``info["success"]``;
:func:`label_report` and :func:`format_report` are the report both print.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from clipmotion.data.policies import POLICIES, make_policy, policy_env, policy_render
from clipmotion.data.rollout import Episode, rollout
from clipmotion.envs import PAPER_EPISODE_STEPS, make_env
from clipmotion.rewards import MotionLabeller, episode_rewards, make_reward
from clipmotion.tasks import TaskSpec


@dataclass(frozen=True)
class LabelledEpisode:
    episode: Episode
    labels: np.ndarray
    """``(T,)`` int: motion index per step."""
    rewards: np.ndarray
    """``(T,)`` float: the reward model's rewards (``motion-state``: ``labels / n``)."""


def timeline(labels: np.ndarray, task: TaskSpec) -> str:
    """Compressed label sequence, e.g. ``reach×23 → grasp×4 → move×30 → goal×12``."""
    runs = [(int(k), len(list(g))) for k, g in itertools.groupby(labels.tolist())]
    return " → ".join(f"{task.label_name(k)}×{n}" for k, n in runs)


VARIATIONS_SEED = 0
"""Env seed of labelling runs: it fixes Metaworld's 50 goal/object variations of the task
(its MT1 set for this seed). Each episode's own seed then picks one of them and seeds the
policy, so episode ``i`` of a run from ``seed`` is the episode of a run from ``seed + i``."""


def label_episodes(
    task: TaskSpec,
    policy: str,
    episodes: int,
    seed: int,
    episode_steps: int = PAPER_EPISODE_STEPS,
    reward: str = "motion-state",
) -> list[LabelledEpisode]:
    """Run ``episodes`` episodes of ``policy`` with seeds ``seed, seed + 1, ...`` and label them.

    ``reward`` names the state reward model whose per-step rewards are kept (``motion-state``,
    ``motion-progress``, ``default``); the labels are always the state labeller's.

    An episode depends on its seed alone (see :data:`VARIATIONS_SEED`): the env's reset
    and the policy's generator are both seeded with it.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    # a trained agent acts deterministically and is costly to load: built once
    shared = None if policy in POLICIES else make_policy(policy, task, np.random.default_rng(seed))
    env = make_env(task, episode_steps=episode_steps, render=policy_render(shared), seed=VARIATIONS_SEED)
    acting = env if shared is None else policy_env(shared, env)  # an image-stage agent scores its frames
    labeller = MotionLabeller(task)
    model = make_reward(reward, task)
    if model.needs_frames:
        raise ValueError(f"label takes state rewards; {reward!r} needs camera frames")
    out = []
    try:
        for i in range(episodes):
            actor = shared or make_policy(policy, task, np.random.default_rng(seed + i))
            ep = rollout(acting, actor, seed=seed + i)
            labels = labeller.labels(ep.obs, ep.next_obs)
            out.append(LabelledEpisode(ep, labels, episode_rewards(model, ep.observations, ep.env_rewards)))
    finally:
        env.close()
    return out


@dataclass(frozen=True)
class GoalAgreement:
    """The goal label against Metaworld's success, over all steps."""

    agreement: float
    precision: float
    recall: float
    goal_steps: int
    success_steps: int
    steps: int


def goal_agreement(task: TaskSpec, runs: list[LabelledEpisode]) -> GoalAgreement:
    goal = np.concatenate([r.labels == task.n for r in runs])
    success = np.concatenate([r.episode.success for r in runs])
    both = int((goal & success).sum())
    return GoalAgreement(
        agreement=float((goal == success).mean()),
        precision=both / goal.sum() if goal.any() else 1.0,
        recall=both / success.sum() if success.any() else 1.0,
        goal_steps=int(goal.sum()),
        success_steps=int(success.sum()),
        steps=int(goal.size),
    )


def label_fractions(task: TaskSpec, runs: list[LabelledEpisode]) -> dict[str, float]:
    """Fraction of all steps per label name, unwanted first."""
    labels = np.concatenate([r.labels for r in runs])
    counts = np.bincount(labels, minlength=task.n + 1)
    return {task.label_name(i): float(c / labels.size) for i, c in enumerate(counts)}


def label_report(
    task: TaskSpec,
    policy: str,
    episodes: int,
    seed: int,
    episode_steps: int = PAPER_EPISODE_STEPS,
    reward: str = "motion-state",
) -> dict:
    """A labelling run (:func:`label_episodes`) as the JSON document that ``clipmotion label --json`` prints."""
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


def format_report(doc: dict) -> str:
    """The text ``clipmotion label`` (and the demo) prints for a :func:`label_report` document."""
    t, s = doc["task"], doc["summary"]
    lines = [
        f"{t['name']} · policy {doc['policy']} · {len(doc['episodes'])} episode(s) from seed {doc['seed']}",
        "motions: " + " → ".join(t["motions"]),
    ]
    for ep in doc["episodes"]:
        mark = "success" if ep["succeeded"] else "no success"
        lines.append(f"  episode seed {ep['seed']}: return {ep['return']:.2f} ({mark})")
        lines.append(f"    {ep['timeline']}")
        if doc["reward"] != "motion-state":
            lines.append(f"    {doc['reward']} per step: " + " ".join(f"{r:.2f}" for r in ep["reward"]))
    fr = "  ".join(f"{k} {v:.0%}" for k, v in s["label_fractions"].items())
    name = "motion" if doc["reward"] == "motion-state" else doc["reward"]
    lines.append(f"steps per motion: {fr}")
    lines.append(
        f"mean {name} return {s['mean_return']:.2f} · success rate {s['success_rate']:.0%} · goal label vs "
        f"Metaworld success: agreement {s['goal_success_agreement']:.1%}, precision {s['goal_precision']:.1%}, "
        f"recall {s['goal_recall']:.1%} ({s['goal_steps']} goal / {s['success_steps']} success steps)"
    )
    return "\n".join(lines)
