"""Labelled image pairs ``(o, o', label)`` in memory, split by episode.

:class:`PairSet` keeps each episode's ``T+1`` frames once (concatenated) and indexes the
pair ``t`` as frames ``t, t+1``, so a pair costs one frame of memory, not two. Labels are
the state labeller's motion indices (``MotionLabeller``), computed from the states.

A pair can also be *reversed*, ``(o', o)``: the same two frames played backwards, labelled by
the state labeller on ``(s', s)`` (:func:`clipmotion.vision.datasets.read_split` with
``reversed_pairs=True``). Labels depend only on the two states, so these labels are exact:
a reach played backwards is a retreat (*unwanted*), and the model has to learn which way
the arm moved, the very cue an agent's retreats and hovering test it on.

A dataset folder written by ``clipmotion collect`` becomes a PairSet through
:func:`clipmotion.vision.datasets.read_split`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from clipmotion.envs import RenderConfig


@dataclass(frozen=True)
class PairSet:
    """``N`` labelled transitions of one task with their two frames each."""

    frames: np.ndarray
    """``(F, H, W, 3)`` uint8: every episode's frames, back to back."""
    first: np.ndarray
    """``(N,)`` int64: row of ``o`` in ``frames``; ``o'`` is the next row."""
    labels: np.ndarray
    """``(N,)`` int64: the state labeller's motion index (0 = unwanted, n = goal)."""
    policies: np.ndarray
    """``(N,)`` str: the collecting policy of each pair."""
    episodes: np.ndarray
    """``(N,)`` int64: episode id of each pair (for the split by episode)."""
    render: RenderConfig
    task: str
    reverse: np.ndarray | None = None
    """``(N,)`` bool: the pair is ``(o', o)`` (frames ``t+1, t``); None = no pair is reversed."""

    def __post_init__(self) -> None:
        n = len(self.first)
        if self.reverse is None:
            object.__setattr__(self, "reverse", np.zeros(n, dtype=bool))
        if self.reverse.shape != (n,) or self.reverse.dtype != bool:
            raise ValueError(f"PairSet: reverse must be ({n},) bool, got {self.reverse.shape} {self.reverse.dtype}")
        if not (len(self.labels) == len(self.policies) == len(self.episodes) == n):
            raise ValueError("PairSet: first, labels, policies and episodes must have the same length")
        if self.frames.dtype != np.uint8 or self.frames.ndim != 4 or self.frames.shape[-1] != 3:
            raise ValueError(f"PairSet: frames must be (F, H, W, 3) uint8, got {self.frames.shape} {self.frames.dtype}")
        s = self.render.size
        if self.frames.shape[1:3] != (s, s):
            raise ValueError(f"PairSet: frames are {self.frames.shape[1:3]}, render config says {s}x{s}")
        if n and (self.first.min() < 0 or self.first.max() + 1 >= len(self.frames)):
            raise ValueError("PairSet: pair index outside the frames")

    def __len__(self) -> int:
        return len(self.first)

    @classmethod
    def from_episodes(
        cls,
        episodes: Iterable[tuple[np.ndarray, np.ndarray, str, int]],
        render: RenderConfig,
        task: str,
        empty: str = "no episodes",
    ) -> PairSet:
        """Join episodes given as ``(frames (T+1, H, W, 3), labels (T,), policy, episode id)``."""
        frames, first, labels, policies, ep_ids = [], [], [], [], []
        offset = 0
        for fr, lab, policy, ep in episodes:
            t = len(fr) - 1
            frames.append(np.asarray(fr, dtype=np.uint8))
            first.append(offset + np.arange(t))
            labels.append(lab)
            policies.append(np.full(t, policy, dtype=object))
            ep_ids.append(np.full(t, ep, dtype=np.int64))
            offset += t + 1
        if not frames:
            raise ValueError(empty)
        return cls(
            np.concatenate(frames),
            np.concatenate(first).astype(np.int64),
            np.concatenate(labels).astype(np.int64),
            np.concatenate(policies).astype(str),
            np.concatenate(ep_ids),
            render,
            task,
        )

    def pairs(self, idx: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray]:
        """``(o, o')`` uint8 ``(B, H, W, 3)`` each for the pairs ``idx`` (a reversed pair: frames t+1, t)."""
        rows, back = self.first[idx], self.reverse[idx]
        return self.frames[rows + back], self.frames[rows + ~back]

    def subset(self, mask: np.ndarray) -> PairSet:
        """The pairs where ``mask`` holds (frames shared, not copied)."""
        return PairSet(
            self.frames,
            self.first[mask],
            self.labels[mask],
            self.policies[mask],
            self.episodes[mask],
            self.render,
            self.task,
            self.reverse[mask],
        )

    def with_reversed(self, labels: np.ndarray) -> PairSet:
        """These pairs followed by each of them reversed, ``(o', o)``, with ``labels`` (the state
        labeller's on ``(s', s)``); the reversed pairs keep their episode, so a split stays by episode."""
        labels = np.asarray(labels, dtype=np.int64)
        if labels.shape != self.labels.shape:
            raise ValueError(f"PairSet.with_reversed: {labels.shape} labels for {len(self)} pairs")
        if self.reverse.any():
            raise ValueError("PairSet.with_reversed: some pairs are reversed already")
        return PairSet(
            self.frames,
            np.concatenate([self.first, self.first]),
            np.concatenate([self.labels, labels]),
            np.concatenate([self.policies, self.policies]),
            np.concatenate([self.episodes, self.episodes]),
            self.render,
            self.task,
            np.concatenate([np.zeros(len(self), dtype=bool), np.ones(len(self), dtype=bool)]),
        )

    def split(self, val_fraction: float, seed: int = 0) -> tuple[PairSet, PairSet]:
        """``(train, val)`` with whole episodes held out (no frame is in both)."""
        if not 0.0 < val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in (0, 1), got {val_fraction}")
        ids = np.unique(self.episodes)
        if len(ids) < 2:
            raise ValueError(f"need at least 2 episodes to hold some out, got {len(ids)}")
        rng = np.random.default_rng(seed)
        n_val = min(len(ids) - 1, max(1, round(val_fraction * len(ids))))
        val_ids = rng.permutation(ids)[:n_val]
        val = np.isin(self.episodes, val_ids)
        return self.subset(~val), self.subset(val)

    def class_counts(self, classes: int, targets: np.ndarray | None = None) -> np.ndarray:
        y = self.labels if targets is None else targets
        return np.bincount(y, minlength=classes)
