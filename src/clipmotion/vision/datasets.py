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

from pathlib import Path

import numpy as np

from clipmotion.envs import RenderConfig
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import TaskSpec
from clipmotion.vision.pairs import PairSet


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
    from clipmotion.data.dataset import episode_split, read_shard

    data_dir = Path(data_dir)
    ds = episode_split(data_dir, split=split, val_fraction=val_fraction, seed=seed)
    if task is not None and ds.task.name != task.name:
        raise ValueError(f"{data_dir}: a dataset of task {ds.task.name!r}, not {task.name!r}")
    keep = set(int(e) for e in ds.episodes)
    camera = ds.manifest.render_camera
    if camera is None:
        raise ValueError(f"{data_dir}: the manifest does not say which camera rendered the frames")
    parts: list[tuple[np.ndarray, np.ndarray, str, int]] = []
    back: list[np.ndarray] = []  # state labels of the reversed pairs, episode by episode
    labeller = MotionLabeller(ds.task) if reversed_pairs else None
    for path in ds.shards:
        data, shard_frames = read_shard(path, frames=True)
        assert shard_frames is not None
        for i in range(len(data.length)):
            ep = int(data.episode_index[i])
            if ep in keep:
                frows, rows = data.episode_slices(i)
                parts.append((shard_frames[frows], data.labels[rows], str(data.policy[i]), ep))
                if labeller is not None:
                    obs = data.observations[frows]
                    back.append(labeller.labels(obs[1:], obs[:-1]))
        del shard_frames
    if not parts:
        raise ValueError(f"{data_dir}: split {split!r} has no episodes")
    render = RenderConfig(size=int(parts[0][0].shape[1]), camera=str(camera))
    pairs = PairSet.from_episodes(parts, render, ds.task.name)
    return pairs.with_reversed(np.concatenate(back)) if reversed_pairs else pairs
