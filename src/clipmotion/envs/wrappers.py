"""Gymnasium wrappers: reward each step by the motion it follows; observe the task's stage.

>>> env = MotionReward(make_env("pick-place-v3", seed=0))             # doctest: +SKIP
>>> obs, info = env.reset(seed=0)                                      # doctest: +SKIP
>>> obs, r, term, trunc, info = env.step(env.action_space.sample())   # doctest: +SKIP
>>> info["motion"], info["motion_name"], info["env_reward"], info["success"]   # doctest: +SKIP

``RewardWrapper.reward()`` only sees the scalar reward, so this wrapper overrides
``step``: it keeps the previous observation and labels ``(s, s')``. A reset replaces the
previous observation, so inside a gymnasium vector env (any autoreset mode) the jump from
a finished episode to the next one's first observation is never labelled as a motion.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from clipmotion.motions import Scene
from clipmotion.rewards import (
    MotionLabeller,
    RewardModel,
    StageTracker,
    StateMotionReward,
    Transitions,
    stage_dim,
    stage_tracker,
    tracks_stage_from_frames,
)
from clipmotion.tasks import TaskSpec


def with_stage_space(space: gym.spaces.Box, k: int) -> gym.spaces.Box:
    """``space`` with ``k`` more dimensions in [0, 1] (a stage's one-hot)."""
    low, high = np.concatenate([space.low, np.zeros(k)]), np.concatenate([space.high, np.ones(k)])
    return gym.spaces.Box(low, high, dtype=space.dtype)


class StageObservation(gym.Wrapper):
    """Append the one-hot of the task's stage (:class:`~clipmotion.rewards.StageTracker`).

    The stage is the highest motion label reached so far in the episode (0 after a reset),
    which makes a progress reward such as ``motion-progress`` Markov for the agent.
    ``info["stage"]`` holds it as an int.

    >>> env = StageObservation(make_env("drawer-open-v3", seed=0))     # doctest: +SKIP
    >>> obs, info = env.reset(seed=0)          # (39 + n + 1,), stage 0   # doctest: +SKIP
    """

    def __init__(self, env: gym.Env, task: TaskSpec | None = None, tracker: StageTracker | None = None) -> None:
        """``tracker``: the reward model's (its options may change how the stage moves,
        ``motion-progress``'s ``regrasp``); the plain running maximum of the labels by default."""
        super().__init__(env)
        task = task or getattr(env, "task", None) or getattr(tracker, "task", None)
        if task is None:
            raise ValueError("StageObservation needs a task: wrap an env from make_env or pass task=")
        if tracker is not None and tracker.task.name != task.name:
            raise ValueError(f"StageObservation: the stage tracker is {tracker.task.name}'s, the env is {task.name}")
        self.task: TaskSpec = task
        self.tracker = tracker or StageTracker(task)
        self.observation_space = with_stage_space(env.observation_space, self.tracker.dim)
        self._obs: np.ndarray | None = None

    @property
    def stage(self) -> int:
        if self._obs is None:
            raise RuntimeError("call reset() before reading the stage")
        return int(self.tracker.split(self._obs)[1])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = self.tracker.reset(obs).astype(self.observation_space.dtype)
        return self._obs.copy(), {**info, "stage": 0}

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._obs = self.tracker.step(self._obs, obs).astype(self.observation_space.dtype)
        return self._obs.copy(), reward, terminated, truncated, {**info, "stage": self.stage}


def observe_stage(env: gym.Env, model: Any) -> gym.Env:
    """``env`` as the agent of reward ``model`` observes it: with the stage an image reward tracks
    itself (``motion-image-progress``: its ``observe``), else with the stage of the model's state
    tracker (``motion-progress``: :class:`StageObservation`), else as it is (``model`` None too)."""
    if tracks_stage_from_frames(model):
        return model.observe(env)  # type: ignore[no-any-return]
    tracker = stage_tracker(model)
    return StageObservation(env, tracker=tracker) if tracker is not None else env


class MotionReward(gym.Wrapper):
    """Replace the env's reward by a reward model's (default: the state motion reward).

    ``info`` gains ``env_reward`` (Metaworld's reward), ``motion`` (the state labeller's
    index, 0 = unwanted), ``motion_name`` and ``success`` (Metaworld's, as a bool).

    A reward model that tracks the task's stage (``motion-progress``: ``stage_dim > 0``)
    gets, and the agent sees, observations with the stage's one-hot appended, exactly as
    :class:`StageObservation` makes them; ``info["stage"]`` holds the stage. An image reward
    that tracks the stage from frames itself (``motion-image-progress``, which has
    ``observe(env)``) wraps the env in its own stage observation first, and this wrapper
    labels the raw state under the one-hot.
    """

    def __init__(self, env: gym.Env, reward: RewardModel | None = None, task: TaskSpec | None = None) -> None:
        self._image_stage = tracks_stage_from_frames(reward)
        super().__init__(reward.observe(env) if self._image_stage else env)  # type: ignore[union-attr]
        task = task or getattr(env, "task", None) or getattr(reward, "task", None)
        if task is None:
            raise ValueError("MotionReward needs a task: wrap an env from make_env or pass task=")
        self.task: TaskSpec = task
        self.labeller = MotionLabeller(task)
        self.reward_model: RewardModel = reward or StateMotionReward(task)
        self._state_reward = isinstance(self.reward_model, StateMotionReward)
        self._needs_frames = bool(self.reward_model.needs_frames)
        self._tracker: StageTracker | None = None
        if stage_dim(self.reward_model) and not self._image_stage:
            self._tracker = stage_tracker(self.reward_model)
            self.observation_space = with_stage_space(env.observation_space, self._tracker.dim)
        self._stage = 0
        self._last_obs: np.ndarray | None = None
        self._last_scene: Scene | None = None
        self._last_frame: np.ndarray | None = None

    def _raw(self, obs: Any) -> np.ndarray:
        """The state without a stage one-hot (an image-stage env appends one below this wrapper)."""
        return np.asarray(obs, dtype=np.float64)[..., : self.task.obs_dim]

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._last_obs = np.array(obs, dtype=np.float64)
        self._last_scene = self.labeller.step_scene(self._raw(obs))
        self._last_frame = self.env.render() if self._needs_frames else None
        if self._tracker is not None:
            self._stage = 0
            self._last_obs = self._tracker.augment(self._last_obs, 0)
            return self._last_obs.astype(self.observation_space.dtype), {**info, "stage": 0}
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._last_obs is None or self._last_scene is None:
            raise RuntimeError("call reset() before step()")
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        prev = self._last_obs
        scene = self.labeller.step_scene(self._raw(obs))  # kept: it is the next step's s
        label = self.labeller.label_scenes(self._last_scene, scene)
        self._last_scene = scene
        if self._tracker is not None:
            self._stage = self._tracker.advance(self._stage, label, self._raw(obs))
            obs = self._tracker.augment(obs, self._stage)
        if self._state_reward:
            reward = label / self.task.n
        else:
            frame = self.env.render() if self._needs_frames else None
            batch = Transitions(
                obs=prev[None],
                next_obs=np.asarray(obs, dtype=np.float64)[None],
                env_reward=np.array([env_reward], dtype=np.float64),
                frames=None if frame is None else self._last_frame[None],
                next_frames=None if frame is None else frame[None],
            )
            reward = float(self.reward_model.rewards(batch)[0])
            self._last_frame = frame
        self._last_obs = np.array(obs, dtype=np.float64)
        info = dict(info)
        info["env_reward"] = float(env_reward)
        info["motion"] = label
        info["motion_name"] = self.task.label_name(label)
        info["success"] = bool(info.get("success", False))
        if self._tracker is not None:
            info["stage"] = self._stage
            obs = obs.astype(self.observation_space.dtype)
        elif self._image_stage:
            obs = np.asarray(obs, dtype=self.observation_space.dtype)
        return obs, float(reward), terminated, truncated, info
