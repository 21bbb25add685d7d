"""Deterministic evaluation episodes: success at Metaworld's horizon and within the first steps.

An episode succeeds if ``info["success"]`` is 1 at any step. Each evaluation resets the
env with the same seeds (``seed + i``), so successive evaluations see the same variations.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from clipmotion.agents import DDPGAgent
from clipmotion.envs import METAWORLD_HORIZON, make_env
from clipmotion.envs.contacts import use_fast_contacts
from clipmotion.envs.episode import run_episode
from clipmotion.envs.wrappers import observe_stage
from clipmotion.rewards import Transitions, make_reward, tracks_stage_from_frames
from clipmotion.tasks import TaskSpec


@dataclass(frozen=True)
class EvalResult:
    """Means over the evaluation episodes."""

    success_rate: float
    """Fraction of episodes with ``info["success"]`` at any step within the horizon."""
    success_rate_early: float
    """Fraction with a success within the first ``early_steps`` steps."""
    env_return: float
    """Mean return under Metaworld's reward over the horizon."""
    motion_return: float
    """Mean return under the state motion reward (``motion-state``) over the horizon."""
    eval_episodes: int

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


class Evaluator:
    """Runs ``episodes`` deterministic episodes of ``horizon`` steps with an agent."""

    def __init__(
        self,
        task: TaskSpec,
        episodes: int = 10,
        horizon: int = METAWORLD_HORIZON,
        early_steps: int = 100,
        seed: int = 0,
        stage_model: Any = None,
    ) -> None:
        """``stage_model``: the reward model whose stage the agent observes, as in training:
        ``motion-progress`` (its state tracker, with its options) or an image reward that tracks
        the stage itself (``motion-image-progress``: the evaluation env renders its frames)."""
        if episodes < 1:
            raise ValueError(f"evaluation needs at least 1 episode, got {episodes}")
        self.task, self.episodes, self.horizon, self.early_steps, self.seed = task, episodes, horizon, early_steps, seed
        render = stage_model.render_config if tracks_stage_from_frames(stage_model) else None
        env = use_fast_contacts(make_env(task, episode_steps=horizon, render=render, seed=seed))
        self.env = observe_stage(env, stage_model)
        self.motion_reward = make_reward("motion-state", task)

    def run(self, agent: DDPGAgent, step: int) -> EvalResult:
        succ, early, env_ret, motion_ret = [], [], [], []
        for i in range(self.episodes):
            steps = run_episode(self.env, lambda obs, _t: agent.act(obs, step, eval_mode=True), seed=self.seed + i)
            s = steps.observations.astype(np.float32)[:, : self.task.obs_dim]  # without a stage one-hot
            succ.append(steps.success.any())
            early.append(steps.success[: self.early_steps].any())
            env_ret.append(float(np.sum(steps.rewards)))
            motion_ret.append(float(self.motion_reward.rewards(Transitions(s[:-1], s[1:])).sum()))
        return EvalResult(
            success_rate=float(np.mean(succ)),
            success_rate_early=float(np.mean(early)),
            env_return=float(np.mean(env_ret)),
            motion_return=float(np.mean(motion_ret)),
            eval_episodes=self.episodes,
        )

    def close(self) -> None:
        self.env.close()
