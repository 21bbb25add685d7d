"""Label whole episodes with the state labeller and summarise them.

Used by ``clipmotion label`` and the demo: run a policy, label every transition in one
batched call, and compare the goal label with Metaworld's ``info["success"]``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from clipmotion.data.policies import POLICIES, make_policy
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
    env = make_env(task, episode_steps=episode_steps, seed=VARIATIONS_SEED)
    # a trained agent acts deterministically and is costly to load: built once
    shared = None if policy in POLICIES else make_policy(policy, task, np.random.default_rng(seed))
    labeller = MotionLabeller(task)
    model = make_reward(reward, task)
    if model.needs_frames:
        raise ValueError(f"label takes state rewards; {reward!r} needs camera frames")
    out = []
    try:
        for i in range(episodes):
            actor = shared or make_policy(policy, task, np.random.default_rng(seed + i))
            ep = rollout(env, actor, seed=seed + i)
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
