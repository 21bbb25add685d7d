"""Adapter: a dataset folder of ``clipmotion collect`` → in-memory :class:`PairSet` splits.

The split by episode is the data package's (``clipmotion.data.dataset.PairDataset`` with
the same ``val_fraction`` and ``seed``), so the image model is evaluated on exactly the
episodes every other consumer holds out. Frames are then read shard by shard (one
sequential read per shard instead of one per pair) and kept once per episode.
Labels are the stored state labels (the manifest records the labeller version).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from clipmotion.envs import RenderConfig
from clipmotion.tasks import TaskSpec
from clipmotion.vision.pairs import PairSet


def _find(doc: Any, key: str) -> Any:
    """First value of ``key`` anywhere in a nested JSON document, or None."""
    if isinstance(doc, dict):
        if key in doc:
            return doc[key]
        for v in doc.values():
            found = _find(v, key)
            if found is not None:
                return found
    elif isinstance(doc, list):
        for v in doc:
            found = _find(v, key)
            if found is not None:
                return found
    return None


def read_split(
    data_dir: str | Path, task: TaskSpec | None, split: str, val_fraction: float = 0.1, seed: int = 0
) -> PairSet:
    """The ``split`` (``train``, ``val`` or ``all``) of a dataset folder as a PairSet."""
    from clipmotion.data.dataset import PairDataset, complete_shards, read_shard

    data_dir = Path(data_dir)
    ds = PairDataset(data_dir, split=split, val_fraction=val_fraction, seed=seed)
    if task is not None and ds.task.name != task.name:
        raise ValueError(f"{data_dir}: a dataset of task {ds.task.name!r}, not {task.name!r}")
    keep = set(int(e) for e in ds.episodes)
    camera = _find(ds.manifest, "camera")
    if camera is None:
        raise ValueError(f"{data_dir}: the manifest does not say which camera rendered the frames")
    parts: list[tuple[np.ndarray, np.ndarray, str, int]] = []
    for path in complete_shards(data_dir, ds.manifest):
        data, shard_frames = read_shard(path, frames=True)
        assert shard_frames is not None
        for i in range(len(data.length)):
            ep = int(data.episode_index[i])
            if ep in keep:
                frows, rows = data.episode_slices(i)
                parts.append((shard_frames[frows], data.labels[rows], str(data.policy[i]), ep))
        del shard_frames
    if not parts:
        raise ValueError(f"{data_dir}: split {split!r} has no episodes")
    render = RenderConfig(size=int(parts[0][0].shape[1]), camera=str(camera))
    return PairSet.from_episodes(parts, render, ds.task.name)

