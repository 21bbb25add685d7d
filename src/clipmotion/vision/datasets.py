"""Adapter: a dataset folder of ``clipmotion collect`` → in-memory :class:`PairSet` splits.

The split by episode is the data package's (``clipmotion.data.dataset.episode_split``, the
one ``PairDataset`` makes with the same ``val_fraction`` and ``seed``), so the image model is evaluated on exactly the
episodes every other consumer holds out. Frames are then read shard by shard (one
sequential read per shard instead of one per pair) and kept once per episode.
Labels are the stored state labels (the manifest records the labeller version);
``reversed_pairs=True`` adds every pair played backwards, labelled by the state labeller on
the stored states ``(s', s)``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from clipmotion.envs import RenderConfig
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import TaskSpec
from clipmotion.vision.pairs import PairSet


@dataclass(frozen=True)
class SplitEpisode:
    """One episode of a dataset split as :func:`split_episodes` reads it."""

    episode: int
    policy: str
    frames: np.ndarray
    """``(T + 1, H, W, 3)`` uint8, the frames of states 0 .. T."""
    observations: np.ndarray
    """``(T + 1, D)`` the states."""
    labels: np.ndarray
    """``(T,)`` the stored state labels of its transitions."""


def split_episodes(
    data_dir: str | Path, task: TaskSpec | None, split: str, val_fraction: float = 0.1, seed: int = 0
) -> tuple[TaskSpec, str, Iterator[SplitEpisode]]:
    """The task, the camera of the frames and the episodes (read shard by shard, one sequential read per shard)
    of the ``split`` (``train``, ``val`` or ``all``) of a dataset folder.

    The folder is checked before this returns (task, camera, a split with episodes), so that a
    bad folder fails here rather than part way through the iteration.
    """
    from clipmotion.data.dataset import episode_split, read_shard

    data_dir = Path(data_dir)
    ds = episode_split(data_dir, split=split, val_fraction=val_fraction, seed=seed)
    if task is not None and ds.task.name != task.name:
        raise ValueError(f"{data_dir}: a dataset of task {ds.task.name!r}, not {task.name!r}")
    camera = ds.manifest.render_camera
    if camera is None:
        raise ValueError(f"{data_dir}: the manifest does not say which camera rendered the frames")
    keep = set(int(e) for e in ds.episodes)
    if not keep:
        raise ValueError(f"{data_dir}: split {split!r} has no episodes")

    def episodes() -> Iterator[SplitEpisode]:
        for path in ds.shards:
            data, shard_frames = read_shard(path, frames=True)
            assert shard_frames is not None
            for i in range(len(data.length)):
                ep = int(data.episode_index[i])
                if ep in keep:
                    frows, rows = data.episode_slices(i)
                    obs, labels = data.observations[frows], data.labels[rows]
                    yield SplitEpisode(ep, str(data.policy[i]), shard_frames[frows], obs, labels)
            del shard_frames

    return ds.task, str(camera), episodes()


def read_split(
    data_dir: str | Path,
    task: TaskSpec | None,
    split: str,
    val_fraction: float = 0.1,
    seed: int = 0,
    reversed_pairs: bool = False,
) -> PairSet:
    """The ``split`` (``train``, ``val`` or ``all``) of a dataset folder as a PairSet; with
    ``reversed_pairs``, followed by each pair reversed (:meth:`PairSet.with_reversed`)."""
    spec, camera, episodes = split_episodes(data_dir, task, split, val_fraction, seed)
    parts: list[tuple[np.ndarray, np.ndarray, str, int]] = []
    back: list[np.ndarray] = []  # state labels of the reversed pairs, episode by episode
    labeller = MotionLabeller(spec) if reversed_pairs else None
    for e in episodes:
        parts.append((e.frames, e.labels, e.policy, e.episode))
        if labeller is not None:
            back.append(labeller.labels(e.observations[1:], e.observations[:-1]))
    render = RenderConfig(size=int(parts[0][0].shape[1]), camera=camera)
    pairs = PairSet.from_episodes(parts, render, spec.name)
    return pairs.with_reversed(np.concatenate(back)) if reversed_pairs else pairs
