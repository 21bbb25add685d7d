"""The one episode loop: reset, act until the episode terminates or truncates, keep every step.

>>> steps = run_episode(env, lambda obs, t: policy.act(obs), seed=3)          # doctest: +SKIP
>>> steps.observations.shape, steps.success.any()                             # doctest: +SKIP

Data collection (``data.rollout``), the trainer's sampler workers, the evaluation and the
episode videos all run their episodes through :func:`run_episode`; what differs between
them is only how they act, what they render and what they keep.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np


class EpisodeSteps(NamedTuple):
    """One episode as the env gave it."""

    observations: np.ndarray
    """``(T+1, D)`` the observations, the reset one first (the env's dtype)."""
    actions: np.ndarray
    """``(T, A)`` the actions as ``act`` returned them."""
    rewards: np.ndarray
    """``(T,)`` float64: the env's reward."""
    terminated: np.ndarray
    """``(T,)`` bool."""
    truncated: np.ndarray
    """``(T,)`` bool."""
    success: np.ndarray
    """``(T,)`` bool: ``info["success"]`` after each step (False where the env gives none)."""
    frames: list[Any] | None
    """``T+1`` results of ``render_fn`` (after the reset, then after each step); None without one."""

    def __len__(self) -> int:  # type: ignore[override]  # the number of steps, not of fields
        return len(self.actions)


def run_episode(
    env: gym.Env,
    act: Callable[[np.ndarray, int], np.ndarray],
    *,
    seed: int | None,
    render_fn: Callable[[], Any] | None = None,
    on_reset: Callable[[], None] | None = None,
) -> EpisodeSteps:
    """Run one episode of ``env`` from ``env.reset(seed=seed)``.

    ``act(obs, t)`` gives the action for the observation at step ``t`` (0 first);
    ``on_reset()`` runs right after the reset, before the first render and action (a policy's
    ``start_episode``); ``render_fn()`` is called after the reset and after every step.
    """
    obs, _ = env.reset(seed=seed)
    if on_reset is not None:
        on_reset()
    observations, actions, rewards, terminated, truncated, success = [obs], [], [], [], [], []
    frames = None if render_fn is None else [render_fn()]
    done = False
    while not done:
        action = act(obs, len(actions))
        obs, reward, term, trunc, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        terminated.append(term)
        truncated.append(trunc)
        success.append(bool(info.get("success", 0)))
        if frames is not None:
            frames.append(render_fn())  # type: ignore[misc]
        done = term or trunc
    return EpisodeSteps(
        observations=np.asarray(observations),
        actions=np.asarray(actions),
        rewards=np.asarray(rewards, dtype=np.float64),
        terminated=np.asarray(terminated, dtype=bool),
        truncated=np.asarray(truncated, dtype=bool),
        success=np.asarray(success, dtype=bool),
        frames=frames,
    )
