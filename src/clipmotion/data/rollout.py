"""Run a policy for one episode and keep the raw transitions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clipmotion.data.policies import Policy, start_episode
from clipmotion.envs import MetaworldEnv
from clipmotion.envs.episode import run_episode


@dataclass(frozen=True)
class Episode:
    """One episode's raw data; labels and rewards are computed from it, not stored in it."""

    observations: np.ndarray
    """``(T+1, 39)`` float64: the states, the reset state first."""
    actions: np.ndarray
    """``(T, 4)`` float32."""
    env_rewards: np.ndarray
    """``(T,)`` float64: Metaworld's reward."""
    success: np.ndarray
    """``(T,)`` bool: Metaworld's ``info["success"]`` after each step."""
    policy: str
    frames: np.ndarray | None = None
    """``(T+1, H, W, 3)`` uint8 when rendered."""

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def obs(self) -> np.ndarray:
        """``(T, 39)`` states before each action."""
        return self.observations[:-1]

    @property
    def next_obs(self) -> np.ndarray:
        """``(T, 39)`` states after each action."""
        return self.observations[1:]


def rollout(env: MetaworldEnv, policy: Policy, seed: int | None = None, render: bool = False) -> Episode:
    """Run ``policy`` from ``env.reset(seed=seed)`` until the episode truncates or ends."""
    steps = run_episode(
        env,
        lambda obs, _t: policy.act(obs),
        seed=seed,
        render_fn=env.render if render else None,
        on_reset=lambda: start_episode(policy),
    )
    return Episode(
        observations=steps.observations.astype(np.float64),
        actions=steps.actions.astype(np.float32),
        env_rewards=steps.rewards,
        success=steps.success,
        policy=policy.name,
        frames=None if steps.frames is None else np.stack(steps.frames),
    )
