"""Gymnasium ids ``clipmotion/<task>``: any script that takes an env id trains on a motion reward.

``import clipmotion`` registers one id per shipped task spec, cheaply: the entry point is
the string ``"clipmotion.experiments.gym_ids:make_motion_env"``, so gymnasium imports
this module (and the reward models) only when an env is made.

>>> import clipmotion, gymnasium as gym                                          # doctest: +SKIP
>>> env = gym.make("clipmotion/button-press-v3", reward="motion-state")          # doctest: +SKIP
>>> envs = gym.make_vec("clipmotion/button-press-v3", num_envs=4, reward="default")   # doctest: +SKIP
>>> env = gym.make("clipmotion/pick-place-v3", reward="motion-image",
...                reward_options={"model": "pp.safetensors"})                   # doctest: +SKIP

Stable-Baselines3: ``make_vec_env("clipmotion/button-press-v3", n_envs=2,
env_kwargs={"reward": "motion-state"})``. A worker process that did not import
clipmotion (``AsyncVectorEnv`` with the *spawn* start method) can name the module in
the id: ``gym.make("clipmotion:clipmotion/button-press-v3")``.

Episodes last ``episode_steps`` steps (default 100, the paper's; at most Metaworld's
500); pass that, not gymnasium's ``max_episode_steps``, which only adds an outer time
limit. ``seed`` fixes the env's 50 goal/object variations (Metaworld's MT1 seed); without
it they come from numpy's global generator, as in Metaworld. ``reset(seed=...)`` then
makes each episode reproducible.
"""

from __future__ import annotations

from typing import Any

from clipmotion.envs import MotionReward, RenderConfig, make_env
from clipmotion.envs.factory import METAWORLD_HORIZON
from clipmotion.experiments.rewards import build_reward
from clipmotion.tasks import load_task

ENTRY_POINT = "clipmotion.experiments.gym_ids:make_motion_env"
"""What ``import clipmotion`` registers each ``clipmotion/<task>`` id with."""


def make_motion_env(
    task: str,
    reward: str = "motion-state",
    reward_options: dict[str, Any] | None = None,
    episode_steps: int = 100,
    seed: int | None = None,
    render_mode: str | None = None,
) -> MotionReward:
    """``MotionReward(make_env(task, ...), reward=build_reward(reward, task, reward_options))``.

    An image reward model (``needs_frames``) makes the env render with the config it was
    trained on; ``render_mode="rgb_array"`` alone renders with :class:`RenderConfig`'s
    defaults.
    """
    if not 1 <= episode_steps <= METAWORLD_HORIZON:  # make_env says so too; this names the kwarg
        raise ValueError(f"episode_steps must be in 1..{METAWORLD_HORIZON}, got {episode_steps!r}")
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    spec = load_task(task)
    model = build_reward(reward, spec, reward_options)
    render: RenderConfig | None = None
    if getattr(model, "needs_frames", False):
        render = getattr(model, "render_config", None) or RenderConfig()
    elif render_mode == "rgb_array":
        render = RenderConfig()
    return MotionReward(make_env(spec, episode_steps=episode_steps, render=render, seed=seed), reward=model)
