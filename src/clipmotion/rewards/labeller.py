"""The state labeller: which motion of the task does a transition ``(s, s')`` follow?

Matching rule, for a task with motions ``1..n-1`` and the goal state ``n``:

1. if the goal predicate holds on ``s'`` the label is ``n``;
2. otherwise it is the highest index ``i`` whose motion's preconditions hold on ``s``
   and whose effect holds on ``(s, s')``;
3. otherwise it is 0, an *unwanted motion*.

So a step that follows two motions gets the later one (a gripper that closes while still
approaching the object, within ``near`` of it, is *grasp*, not *reach*). Reach's
precondition ("not yet near") and grasp's ("near") exclude each other, so outside
``near`` that step is *reach*: a spec whose expert closes early widens grasp's ``near``.

The reward is ``r = I / n``. :meth:`MotionLabeller.labels` is batched (one numpy
expression per motion over the whole batch); :meth:`MotionLabeller.label_step` labels a
single transition with the same motion tests on plain floats (numpy's per-call overhead
on 3-element arrays would cost more than a simulator step) and gives identical results.
"""

from __future__ import annotations

import numpy as np

from clipmotion.motions import Scene
from clipmotion.rewards.base import Transitions, register_reward
from clipmotion.tasks import TaskSpec

LABELLER_VERSION = "state-labeller/2"
"""Recorded next to stored labels; bump when the matching rule or a predicate changes."""


class MotionLabeller:
    """Labels transitions of one task from its spec."""

    version = LABELLER_VERSION

    def __init__(self, task: TaskSpec) -> None:
        self.task = task
        self.n = task.n

    def _check(self, obs: np.ndarray, next_obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        obs = np.asarray(obs, dtype=np.float64)
        next_obs = np.asarray(next_obs, dtype=np.float64)
        d = self.task.obs_dim
        if obs.shape != next_obs.shape or obs.ndim != 2 or obs.shape[1] != d:
            raise ValueError(
                f"task {self.task.name}: obs and next_obs must both have shape (B, {d}), "
                f"got {obs.shape} and {next_obs.shape}"
            )
        # a sum is finite iff every term is (for values far below the float range):
        # one pass over the data instead of a boolean array per element
        if not (np.isfinite(obs.sum()) and np.isfinite(next_obs.sum())):
            bad = np.flatnonzero(~(np.isfinite(obs).all(1) & np.isfinite(next_obs).all(1)))
            raise ValueError(
                f"task {self.task.name}: non-finite values (NaN or inf) in the observations of "
                f"transition(s) {bad[:10].tolist()}; a NaN state has no motion label"
            )
        return obs, next_obs

    def holds(self, obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """``(B, n)`` bool: column ``i-1`` says whether label ``i`` matches (goal last)."""
        obs, next_obs = self._check(obs, next_obs)
        s, s2 = self.task.scene(obs), self.task.scene(next_obs)
        cols = [m.holds(s, s2) for m in self.task.motions]
        cols.append(self.task.goal.holds(s2))
        return np.stack(cols, axis=1)

    def labels(self, obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 motion index per transition (0 = unwanted, n = goal)."""
        obs, next_obs = self._check(obs, next_obs)
        s, s2 = self.task.scene(obs), self.task.scene(next_obs)
        label = np.zeros(len(obs), dtype=np.int64)
        for i, motion in enumerate(self.task.motions, start=1):
            label[motion.holds(s, s2)] = i  # ascending: the highest index wins
        label[self.task.goal.holds(s2)] = self.n
        return label

    def label_step(self, obs: np.ndarray, next_obs: np.ndarray) -> int:
        """Label one transition ``(D,), (D,) -> int``; identical to :meth:`labels`."""
        return self.label_scenes(self.step_scene(obs), self.step_scene(next_obs))

    def step_scene(self, obs: np.ndarray) -> Scene:
        """Validate one observation ``(D,)`` and bind it for :meth:`label_scenes`.

        A caller stepping an env can keep the scene of ``s'`` as the next step's ``s``.
        """
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape != (self.task.obs_dim,):
            raise ValueError(
                f"task {self.task.name}: per-step labelling takes observations of shape "
                f"({self.task.obs_dim},), got {obs.shape}"
            )
        if not np.isfinite(obs.sum()):
            raise ValueError(
                f"task {self.task.name}: non-finite values (NaN or inf) in the observation; "
                "a NaN state has no motion label"
            )
        return self.task.scene_one(obs.tolist())

    def label_scenes(self, s: Scene, s_next: Scene) -> int:
        """Label one transition from two scenes made by :meth:`step_scene`."""
        if self.task.goal.holds_one(s_next):
            return self.n
        motions = self.task.motions
        for i in range(len(motions), 0, -1):  # highest index first
            if motions[i - 1].holds_one(s, s_next):
                return i
        return 0

    def rewards_from_labels(self, labels: np.ndarray) -> np.ndarray:
        """``r = I / n`` as float32."""
        return (np.asarray(labels) / self.n).astype(np.float32)


class StateMotionReward:
    """CLIP-Motion's state reward: the labeller's index over ``n``."""

    name = "motion-state"
    needs_frames = False

    def __init__(self, task: TaskSpec) -> None:
        self.task = task
        self.labeller = MotionLabeller(task)

    def labels(self, batch: Transitions) -> np.ndarray:
        return self.labeller.labels(batch.obs, batch.next_obs)

    def rewards(self, batch: Transitions) -> np.ndarray:
        return self.labeller.rewards_from_labels(self.labels(batch))


register_reward(StateMotionReward.name, StateMotionReward)
