"""The Metaworld environment factory.

``make_env("drawer-open-v3")`` gives a gymnasium env of one Metaworld task (each reset
samples one of its 50 goal/object variations) that

* truncates after ``episode_steps`` steps (default 100, as in the paper; Metaworld's own
  horizon is 500 and stepping past it raises),
* declares an observation space that its observations lie in, so gymnasium's
  ``check_env`` passes (raw Metaworld v3 declares the goal dims with low = high = 0,
  Metaworld issue #599),
* renders, when asked, with the fast settings and an upright, unmirrored camera image
  (:mod:`clipmotion.envs.rendering`).
"""

from __future__ import annotations

import difflib
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

from clipmotion.envs.rendering import FastRenderer, RenderConfig
from clipmotion.tasks import TaskSpec, load_task

METAWORLD_HORIZON = 500
"""Metaworld raises ValueError when an episode is stepped past this many steps."""
PAPER_EPISODE_STEPS = 100
"""The paper's episode length: every episode is truncated after this many steps."""
ACTION_DIM = 4
"""Metaworld actions: xyz displacement of the hand and grip effort, each in [-1, 1]."""


class MetaworldEnv(gym.Wrapper):
    """A Metaworld task with a truthful observation space and fast rendering."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}

    def __init__(self, env: gym.Env, task: TaskSpec, episode_steps: int, render: RenderConfig | None) -> None:
        super().__init__(env)
        self.task = task
        self.episode_steps = episode_steps
        raw = env.observation_space
        low, high = raw.low.copy(), raw.high.copy()
        # the goal (and its copy in the previous frame) is observable: unbounded there
        degenerate = low == high
        low[degenerate], high[degenerate] = -np.inf, np.inf
        self.observation_space = gym.spaces.Box(low, high, dtype=raw.dtype)
        self.render_config = render
        self._renderer: FastRenderer | None = None
        self._clipmotion_spec: gym.envs.registration.EnvSpec | None = None

    @property
    def render_mode(self) -> str | None:  # type: ignore[override]
        return "rgb_array" if self.render_config else None

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:  # type: ignore[override]
        """The ``clipmotion/<task>`` spec when ``gym.make`` made this env, else None
        (:func:`make_env` builds it directly; Metaworld's own MT1 spec would mislead)."""
        return self._clipmotion_spec

    @spec.setter
    def spec(self, value: gym.envs.registration.EnvSpec | None) -> None:
        self._clipmotion_spec = value

    @property
    def unwrapped(self) -> MetaworldEnv:  # type: ignore[override]
        """This env: the base of every wrapper stack built on it.

        Not Metaworld's env, whose ``compute_reward`` makes Stable-Baselines3's
        ``check_env`` take the env for a GoalEnv (and demand a Dict observation space);
        the Metaworld ``SawyerXYZEnv`` is :attr:`sim` (also :attr:`metaworld_env`).
        """
        return self

    @property
    def _np_random(self) -> np.random.Generator | None:  # type: ignore[override]
        """The simulator's generator (gymnasium's checker reads ``env.unwrapped._np_random``)."""
        return self.sim._np_random

    @_np_random.setter
    def _np_random(self, value: np.random.Generator | None) -> None:
        self.sim._np_random = value

    @property
    def sim(self) -> Any:
        """The Metaworld ``SawyerXYZEnv`` underneath (model, data, ``tcp_center``)."""
        return self.env.unwrapped

    @property
    def metaworld_env(self) -> Any:
        """The Metaworld ``SawyerXYZEnv`` underneath; the same as :attr:`sim`."""
        return self.env.unwrapped

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Reset to a variation of the task; ``seed`` makes the choice reproducible.

        Metaworld ignores ``reset(seed=...)``: its task-select wrapper draws the next
        variation from its own generator. We reseed that generator and the simulator's,
        so the same seed gives the same initial state.
        """
        if seed is not None:
            layer: gym.Env = self.env
            while isinstance(layer, gym.Wrapper):
                if hasattr(layer, "tasks") and hasattr(layer, "_set_random_task"):
                    layer.np_random, _ = seeding.np_random(seed)
                layer = layer.env
            self.sim.seed(seed)
        return self.env.reset(seed=seed, options=options)

    def render(self) -> np.ndarray:  # type: ignore[override]
        if self.render_config is None:
            raise RuntimeError("this env was made without rendering; pass render={'size': .., 'camera': ..}")
        if self._renderer is None:
            self._renderer = FastRenderer(self.sim.model, self.render_config)
        return self._renderer.render(self.sim.data)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


def make_env(
    task: str | TaskSpec,
    episode_steps: int = PAPER_EPISODE_STEPS,
    render: RenderConfig | dict | None = None,
    seed: int | None = None,
) -> MetaworldEnv:
    """Make the Metaworld env of a task (a shipped name, a spec path or a TaskSpec)."""
    spec = task if isinstance(task, TaskSpec) else load_task(task)
    is_int = isinstance(episode_steps, int) and not isinstance(episode_steps, bool)
    if not is_int or not 1 <= episode_steps <= METAWORLD_HORIZON:
        raise ValueError(f"episode_steps must be an integer in 1..{METAWORLD_HORIZON}, got {episode_steps!r}")
    render_config = RenderConfig.coerce(render)
    import metaworld  # noqa: F401  (registers the Meta-World/* envs)

    if spec.env_name not in metaworld.ALL_V3_ENVIRONMENTS:
        known = sorted(metaworld.ALL_V3_ENVIRONMENTS)
        close = difflib.get_close_matches(spec.env_name, known, n=1)
        hint = f' (did you mean env = "{close[0]}"?)' if close else ""
        raise ValueError(
            f"task {spec.name} ({spec.source}): env {spec.env_name!r} is not a Metaworld v3 environment{hint}; "
            f"known: {', '.join(known)}"
        )
    env = gym.make(
        "Meta-World/MT1",
        env_name=spec.env_name,
        seed=seed,
        max_episode_steps=episode_steps,
        disable_env_checker=True,
    )
    wrapped = MetaworldEnv(env, spec, episode_steps, render_config)
    if seed is not None:
        wrapped.action_space.seed(seed)
    return wrapped
