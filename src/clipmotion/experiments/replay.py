"""A preallocated numpy replay buffer of raw transitions, with a relabellable reward column.

The buffer stores what the environment gave: ``s, a, s'``, the ``terminated`` and
``truncated`` flags and Metaworld's reward, all float32/bool. The ``reward`` column is
computed *from* those through the reward interface (:class:`clipmotion.rewards.RewardModel`)
when transitions are added, and :meth:`ReplayBuffer.relabel` recomputes it for the whole
buffer with another state reward model. Image reward models (``needs_frames``) are
evaluated at collection time from rendered frames; only their reward lands here, never
the frames. ``reward_name`` records which model produced the column.

Memory: ``(2·obs_dim + action_dim + 2) · 4 + 2`` bytes a transition, ~169 MB for 500K
Metaworld transitions (obs_dim 39, action_dim 4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from clipmotion.agents import Batch
from clipmotion.rewards import RewardModel, Transitions

COLUMNS = ("obs", "action", "next_obs", "env_reward", "reward", "terminated", "truncated")


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions, preallocated."""

    def __init__(self, capacity: int, obs_dim: int, action_dim: int, reward_name: str = "") -> None:
        if not isinstance(capacity, int) or isinstance(capacity, bool) or capacity < 1:
            raise ValueError(f"replay capacity must be an integer >= 1, got {capacity!r}")
        self.capacity = capacity
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.reward_name = reward_name
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.env_reward = np.zeros(capacity, np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.terminated = np.zeros(capacity, bool)
        self.truncated = np.zeros(capacity, bool)
        self.size = 0
        self.pos = 0

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, c).nbytes for c in COLUMNS)

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        next_obs: np.ndarray,
        env_reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        reward: np.ndarray | None = None,
        reward_model: RewardModel | None = None,
    ) -> np.ndarray:
        """Append ``T`` transitions; returns the ``(T,)`` rewards stored for them.

        Give ``reward`` (computed at collection time, e.g. from frames) or a state
        ``reward_model``, which is evaluated here on the float32 values the buffer keeps,
        so that :meth:`relabel` later reproduces the column exactly.
        """
        n = len(action)
        if n > self.capacity:
            raise ValueError(f"cannot add {n} transitions to a buffer of capacity {self.capacity}")
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx] = obs
        self.action[idx] = action
        self.next_obs[idx] = next_obs
        self.env_reward[idx] = env_reward
        self.terminated[idx] = terminated
        self.truncated[idx] = truncated
        if reward is None:
            if reward_model is None:
                raise ValueError("add() needs either reward= or reward_model=")
            if reward_model.needs_frames:
                raise ValueError(f"reward {reward_model.name!r} needs frames: compute it at collection time")
            reward = reward_model.rewards(self._transitions(idx))
        self.reward[idx] = reward
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)
        return self.reward[idx]

    def _transitions(self, idx: np.ndarray | slice) -> Transitions:
        return Transitions(obs=self.obs[idx], next_obs=self.next_obs[idx], env_reward=self.env_reward[idx])

    def relabel(self, reward_model: RewardModel, chunk: int = 65_536) -> None:
        """Recompute the reward column of every stored transition with a state reward model."""
        if reward_model.needs_frames:
            raise ValueError(f"reward {reward_model.name!r} needs frames, which the replay buffer does not keep")
        for start in range(0, self.size, chunk):
            sl = slice(start, min(start + chunk, self.size))
            self.reward[sl] = reward_model.rewards(self._transitions(sl))
        self.reward_name = reward_model.name

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        device: str | torch.device = "cpu",
        n_step: int = 1,
        discount: float = 0.99,
    ) -> Batch:
        """A uniform batch (with replacement) as float32 tensors.

        ``n_step > 1`` gives n-step transitions: ``reward = Σ_{i<k} γⁱ r_{t+i}``,
        ``next_obs = s_{t+k}`` and ``discount = γᵏ``, where ``k = n`` unless the episode
        ends first (a truncation or terminal at step ``t+k-1``, or the newest stored
        transition): rewards are never summed across an episode boundary. A truncated
        end bootstraps from its last state (``not_done = 1``), a terminal one does not.
        ``n_step = 1`` gives exactly the one-step batch (``discount = None``: the agent's γ).
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if not isinstance(n_step, int) or isinstance(n_step, bool) or n_step < 1:
            raise ValueError(f"n_step must be an integer >= 1, got {n_step!r}")
        idx = rng.integers(0, self.size, batch_size)
        reward, last, steps = self.reward[idx], idx, np.ones(batch_size, np.int64)
        if n_step > 1:
            reward = reward.astype(np.float64)
            newest = (self.pos - 1) % self.capacity
            alive = np.ones(batch_size, bool)
            for k in range(1, n_step):
                # the step before k closed no episode (flags gathered per batch, not ORed over the buffer)
                alive &= ~(self.terminated[last] | self.truncated[last]) & (last != newest)
                nxt = (last + 1) % self.capacity
                reward = reward + np.where(alive, discount**k * self.reward[nxt], 0.0)
                last = np.where(alive, nxt, last)
                steps += alive
            reward = reward.astype(np.float32)
        return Batch(
            obs=torch.from_numpy(self.obs[idx]).to(device),
            action=torch.from_numpy(self.action[idx]).to(device),
            reward=torch.from_numpy(np.ascontiguousarray(reward)).to(device),
            next_obs=torch.from_numpy(self.next_obs[last]).to(device),
            not_done=torch.from_numpy(1.0 - self.terminated[last].astype(np.float32)).to(device),
            discount=None if n_step == 1 else torch.from_numpy((discount**steps).astype(np.float32)).to(device),
        )

    def resized(self, capacity: int) -> ReplayBuffer:
        """The same transitions in a buffer of a larger ``capacity``, oldest first (a wrapped
        ring is unrolled), so that nothing is overwritten until the new capacity is full."""
        if capacity < self.size:
            raise ValueError(f"cannot shrink a replay buffer holding {self.size} transitions to {capacity}")
        out = ReplayBuffer(capacity, self.obs_dim, self.action_dim, self.reward_name)
        order = (self.pos - self.size + np.arange(self.size)) % self.capacity  # oldest first
        for c in COLUMNS:
            getattr(out, c)[: self.size] = getattr(self, c)[order]
        out.size = self.size
        out.pos = self.size % capacity
        return out

    # ------------------------------------------------------------- persistence
    def save(self, path: str | Path) -> None:
        """Write the filled part as an uncompressed ``.npz`` (no pickled objects)."""
        n = self.size
        with open(path, "wb") as f:
            np.savez(
                f,
                **{c: getattr(self, c)[:n] for c in COLUMNS},
                meta=np.array([self.capacity, self.obs_dim, self.action_dim, self.size, self.pos], np.int64),
                reward_name=np.array(self.reward_name),
            )

    @classmethod
    def load(cls, path: str | Path) -> ReplayBuffer:
        with np.load(path, allow_pickle=False) as data:
            capacity, obs_dim, action_dim, size, pos = (int(x) for x in data["meta"])
            buf = cls(capacity, obs_dim, action_dim, str(data["reward_name"]))
            for c in COLUMNS:
                getattr(buf, c)[:size] = data[c]
        buf.size, buf.pos = size, pos
        return buf
