"""Labelled image-pair datasets on disk (HDF5 shards + a JSON manifest) and their loader.

Training data for the CLIP-Motion image model: camera images before and after each
action, with the motion label the state labeller gives the transition.

>>> from torch.utils.data import DataLoader                                    # doctest: +SKIP
>>> from clipmotion.data.dataset import PairDataset
>>> train = PairDataset("datasets/pick-place-v3", split="train", val_fraction=0.1, seed=0)  # doctest: +SKIP
>>> val = PairDataset("datasets/pick-place-v3", split="val", val_fraction=0.1, seed=0)      # doctest: +SKIP
>>> s = train[0]                                                               # doctest: +SKIP
>>> s.obs_frame.shape, s.obs_frame.dtype, s.label, s.policy                    # doctest: +SKIP
(torch.Size([3, 64, 64]), torch.uint8, 1, 'expert')
>>> batch = next(iter(DataLoader(train, batch_size=32, shuffle=True, num_workers=2)))  # doctest: +SKIP
>>> batch.obs_frame.shape, batch.label.shape, len(batch.policy)               # doctest: +SKIP
(torch.Size([32, 3, 64, 64]), torch.Size([32]), 32)
>>> train.task.descriptions, train.label_names, train.label_counts()          # doctest: +SKIP

``PairDataset`` yields :class:`PairSample` (a NamedTuple, so the default collate keeps the
field names). Frames are ``(3, H, W)`` uint8 by default, ``dtype="float"`` gives float32 in
[0, 1]; the split is by *episode* (every transition of an episode is in the same split), a
fixed function of ``(val_fraction, seed)`` and the episodes present. It is safe with
``DataLoader(num_workers>0)``: HDF5 files are opened lazily in each worker process.

Layout of a dataset folder::

    DIR/manifest.json        format, collection config, task spec (text + sha256),
                             labeller version, and one entry per shard with its status
    DIR/shard-00000.h5       episodes [0, E), E = episodes_per_shard
    DIR/shard-00001.h5       episodes [E, 2E) ...

Each shard holds its episodes concatenated, a frame stored once (``T+1`` frames give
``T`` pairs)::

    frames        (F, H, W, 3) uint8   chunked (1, H, W, 3), gzip     F = sum(T_e + 1)
    observations  (F, 39)      float64 the states, each episode's reset state first
    actions       (N, 4)       float32                                N = sum(T_e)
    env_rewards   (N,)         float64 Metaworld's reward
    success       (N,)         bool    Metaworld's info["success"] after each step
    labels        (N,)         int16   state labeller; attrs: labeller_version, spec_sha256
    episodes/index, frame_start, length, seed, policy   one row per episode

A shard is written under a temporary name and renamed when complete (root attribute
``complete = True`` is its last write), so a file with a shard's name is whole. The
manifest (also written atomically) lists a shard as ``complete`` only after the rename;
a listed ``pending`` shard is skipped with a warning; a ``complete`` one that is truncated
or corrupt raises :class:`ShardError` naming the file.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, NamedTuple

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from clipmotion.files import atomic_path
from clipmotion.tasks import TaskSpec, parse_spec

FORMAT = "clipmotion-pairs/1"
"""Format tag in the manifest and every shard; bump when the layout changes."""
MANIFEST = "manifest.json"
SHARD_GLOB = "shard-*.h5"
COMPRESSION = "gzip"
COMPRESSION_LEVEL = 4


class ShardError(ValueError):
    """A shard or manifest is missing, truncated, corrupt or inconsistent. Names the file."""


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.h5"


def spec_text(task: TaskSpec) -> str:
    """The TOML text of a task's spec file (what the labels were computed with)."""
    path = Path(task.source)
    if not path.is_file():
        raise ValueError(f"task {task.name}: its spec source {task.source!r} is not a file; cannot record it")
    return path.read_text(encoding="utf-8")


def sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# ---------------------------------------------------------------------------------------
# writing


@dataclass(frozen=True)
class EpisodeRecord:
    """One collected episode, as stored."""

    index: int
    """Global episode number in the dataset (0-based); fixes its seed and its policy."""
    seed: int
    policy: str
    frames: np.ndarray
    """``(T+1, H, W, 3)`` uint8."""
    observations: np.ndarray
    """``(T+1, 39)`` float64."""
    actions: np.ndarray
    """``(T, 4)`` float32."""
    env_rewards: np.ndarray
    """``(T,)`` float64."""
    success: np.ndarray
    """``(T,)`` bool."""
    labels: np.ndarray
    """``(T,)`` int: the state labeller's motion index of each transition."""

    def __post_init__(self) -> None:
        t = len(self.actions)
        shapes = {
            "frames": (self.frames.shape[0], t + 1),
            "observations": (self.observations.shape[0], t + 1),
            "env_rewards": (len(self.env_rewards), t),
            "success": (len(self.success), t),
            "labels": (len(self.labels), t),
        }
        bad = {k: v for k, v in shapes.items() if v[0] != v[1]}
        if bad or t < 1:
            raise ValueError(f"episode {self.index}: inconsistent lengths (found, expected) {bad} for {t} actions")
        if self.frames.dtype != np.uint8 or self.frames.ndim != 4 or self.frames.shape[-1] != 3:
            raise ValueError(
                f"episode {self.index}: frames must be (T+1, H, W, 3) uint8, got {self.frames.shape} "
                f"{self.frames.dtype}"
            )


_SHARD_FIELDS = {"name": str, "first_episode": int, "episodes": int, "transitions": int, "bytes": int}
SHARD_STATUSES = ("complete", "pending")


def _expect(source: str, key: str, value: Any, kind: type | tuple[type, ...], expected: str) -> Any:
    if isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
        raise ShardError(f"{source}: field {key!r}: expected {expected}, found {value!r}")
    if not isinstance(value, kind):
        raise ShardError(f"{source}: field {key!r}: expected {expected}, found {value!r}")
    return value


@dataclass(frozen=True)
class ShardInfo:
    """A finished shard, as the manifest lists it."""

    name: str
    first_episode: int
    episodes: int
    transitions: int
    bytes: int
    status: Literal["complete", "pending"] = "complete"

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)

    @classmethod
    def from_json(cls, entry: Any, source: str) -> ShardInfo:
        """One entry of the manifest's ``shards`` list, checked; an entry without a status is ``pending``."""
        _expect(source, "shards[]", entry, dict, "a table per shard")
        values = {}
        for key, kind in _SHARD_FIELDS.items():
            if key not in entry:
                raise ShardError(f"{source}: a shard entry has no {key!r}: {entry!r}")
            values[key] = _expect(source, f"shards[].{key}", entry[key], kind, kind.__name__)
        status = entry.get("status", "pending")  # the reader has always treated a missing status as not complete
        if status not in SHARD_STATUSES:
            raise ShardError(f"{source}: shard {values['name']}: status {status!r}, expected one of {SHARD_STATUSES}")
        return cls(**values, status=status)


@dataclass(frozen=True, kw_only=True)
class Manifest:
    """A dataset folder's ``manifest.json``: what was collected, how it is labelled, and its shards.

    Fields in the order they are written; the ones with a default may be absent from old
    or hand-written manifests (and are left out again by :meth:`to_dict` when ``None``).
    """

    format: str
    """:data:`FORMAT`."""
    clipmotion_version: str | None = None
    config: dict[str, Any]
    """The collection's :meth:`CollectConfig.identity <clipmotion.data.collect.CollectConfig.identity>`
    (what a resumed collection must agree on)."""
    task: str
    env_name: str | None = None
    spec_toml: str
    """The task spec the labels were computed with, as TOML text."""
    spec_sha256: str
    labeller_version: str
    label_names: tuple[str, ...]
    """Label index -> name, ``unwanted`` first."""
    image_size: int | None = None
    camera: str | None = None
    """The camera that rendered the frames."""
    policy_shares: dict[str, float] | None = None
    requested_samples: int | None = None
    """The largest ``--samples`` any collection into this folder asked for."""
    shards: tuple[ShardInfo, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    """Keys this version does not know, kept so that rewriting the manifest keeps them."""

    @property
    def render_camera(self) -> str | None:
        """The camera of the frames: the manifest's, else its collection config's."""
        return self.camera if self.camera is not None else self.config.get("camera")

    def task_spec(self, directory: str | Path) -> TaskSpec:
        """The stored task spec, parsed (errors name ``DIR/manifest.json:spec``)."""
        return parse_spec(_toml(self.spec_toml), source=f"{Path(directory) / MANIFEST}:spec")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "extra" or (value is None and f.default is None):
                continue
            if f.name == "shards":
                value = [s.to_json() for s in value]
            elif f.name == "label_names":
                value = list(value)
            out[f.name] = value
        return {**out, **self.extra}

    @classmethod
    def from_dict(cls, doc: Any, source: str) -> Manifest:
        """A manifest document, checked: each known field's type, the format tag, every shard entry."""
        _expect(source, "(top level)", doc, dict, "a JSON object")
        if doc.get("format") != FORMAT:
            raise ShardError(f"{source}: manifest format is {doc.get('format')!r}, expected {FORMAT!r}")
        known = {f.name: f for f in fields(cls) if f.name != "extra"}
        values: dict[str, Any] = {}
        for name, f in known.items():
            if name not in doc:
                if f.default is MISSING and f.default_factory is MISSING:
                    raise ShardError(f"{source}: the manifest has no field {name!r}")
                continue
            kind, expected = _MANIFEST_TYPES[name]
            values[name] = _expect(source, name, doc[name], kind, expected)
            if values[name] is None and f.default is not None:
                raise ShardError(f"{source}: field {name!r}: expected {expected}, found None")
        names = values["label_names"]
        if not all(isinstance(n, str) for n in names):
            raise ShardError(f"{source}: field 'label_names': expected a list of strings, found {names!r}")
        values["label_names"] = tuple(names)
        values["shards"] = tuple(ShardInfo.from_json(e, source) for e in values.get("shards", ()))
        extra = {k: v for k, v in doc.items() if k not in known}
        return cls(**values, extra=extra)


_MANIFEST_TYPES: dict[str, tuple[type | tuple[type, ...], str]] = {
    "format": (str, "a string"),
    "clipmotion_version": ((str, type(None)), "a string"),
    "config": (dict, "a table"),
    "task": (str, "a task name"),
    "env_name": ((str, type(None)), "a string"),
    "spec_toml": (str, "TOML text"),
    "spec_sha256": (str, "a sha256 hex digest"),
    "labeller_version": (str, "a string"),
    "label_names": (list, "a list of strings"),
    "image_size": ((int, type(None)), "an integer"),
    "camera": ((str, type(None)), "a camera name"),
    "policy_shares": ((dict, type(None)), "a table of shares"),
    "requested_samples": ((int, type(None)), "an integer"),
    "shards": (list, "a list of shard entries"),
}


def write_shard(path: str | Path, episodes: Sequence[EpisodeRecord], meta: dict[str, Any]) -> ShardInfo:
    """Write ``episodes`` to ``path`` atomically: a temporary file, renamed when complete.

    ``meta`` (task, spec_sha256, labeller_version, image settings...) is stored as root
    attributes; ``labeller_version`` and ``spec_sha256`` also on the labels.
    """
    path = Path(path)
    if not episodes:
        raise ValueError(f"{path}: a shard needs at least one episode")
    sizes = {ep.frames.shape[1:] for ep in episodes}
    if len(sizes) != 1:
        raise ValueError(f"{path}: episodes have different frame shapes {sorted(sizes)}")
    ((h, w, _c),) = sizes
    lengths = np.array([len(ep.actions) for ep in episodes], dtype=np.int64)
    frame_start = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]]).astype(np.int64)
    with atomic_path(path) as tmp:  # ".NAME.XXXX.tmp": what a rerun of the collection removes
        with h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["format"] = FORMAT
            f.attrs["complete"] = False
            for key, value in meta.items():
                f.attrs[key] = value
            kw: dict[str, Any] = {"track_times": False}
            frames = np.concatenate([ep.frames for ep in episodes])
            f.create_dataset(
                "frames",
                data=frames,
                chunks=(1, h, w, 3),
                compression=COMPRESSION,
                compression_opts=COMPRESSION_LEVEL,
                **kw,
            )
            f.create_dataset("observations", data=np.concatenate([ep.observations for ep in episodes]), **kw)
            f.create_dataset("actions", data=np.concatenate([ep.actions for ep in episodes]).astype(np.float32), **kw)
            f.create_dataset("env_rewards", data=np.concatenate([ep.env_rewards for ep in episodes]), **kw)
            f.create_dataset("success", data=np.concatenate([ep.success for ep in episodes]).astype(bool), **kw)
            labels = f.create_dataset(
                "labels", data=np.concatenate([ep.labels for ep in episodes]).astype(np.int16), **kw
            )
            for key in ("labeller_version", "spec_sha256", "task"):
                if key in meta:
                    labels.attrs[key] = meta[key]
            g = f.create_group("episodes")
            g.create_dataset("index", data=np.array([ep.index for ep in episodes], dtype=np.int64), **kw)
            g.create_dataset("seed", data=np.array([ep.seed for ep in episodes], dtype=np.int64), **kw)
            g.create_dataset("frame_start", data=frame_start, **kw)
            g.create_dataset("length", data=lengths, **kw)
            g.create_dataset("policy", data=[ep.policy for ep in episodes], dtype=h5py.string_dtype(), **kw)
            f.attrs["complete"] = True
    return ShardInfo(path.name, int(episodes[0].index), len(episodes), int(lengths.sum()), path.stat().st_size)


# ---------------------------------------------------------------------------------------
# reading


@dataclass(frozen=True)
class ShardData:
    """A shard's small arrays (everything but the frames), read eagerly."""

    path: Path
    observations: np.ndarray
    actions: np.ndarray
    env_rewards: np.ndarray
    success: np.ndarray
    labels: np.ndarray
    episode_index: np.ndarray
    episode_seed: np.ndarray
    frame_start: np.ndarray
    length: np.ndarray
    policy: tuple[str, ...]
    attrs: dict[str, Any]

    @property
    def transitions(self) -> int:
        return int(self.length.sum())

    def episode_slices(self, i: int) -> tuple[slice, slice]:
        """(frame rows, transition rows) of the shard's ``i``-th episode."""
        f0, t = int(self.frame_start[i]), int(self.length[i])
        n0 = int(self.length[:i].sum())
        return slice(f0, f0 + t + 1), slice(n0, n0 + t)


def read_shard(path: str | Path, frames: bool = False) -> tuple[ShardData, np.ndarray | None]:
    """Read and check one shard; ``frames=True`` also returns all its frames.

    Raises :class:`ShardError` naming the file when it is missing, not HDF5, truncated,
    not marked complete, or its arrays disagree in length.
    """
    path = Path(path)
    if not path.is_file():
        raise ShardError(f"{path}: shard file is missing")
    try:
        with h5py.File(path, "r") as f:
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
            if attrs.get("format") != FORMAT:
                raise ShardError(f"{path}: not a {FORMAT} shard (format attribute {attrs.get('format')!r})")
            if not attrs.get("complete", False):
                raise ShardError(f"{path}: shard is incomplete (its writer did not finish)")
            g = f["episodes"]
            data = ShardData(
                path=path,
                observations=f["observations"][()],
                actions=f["actions"][()],
                env_rewards=f["env_rewards"][()],
                success=f["success"][()],
                labels=f["labels"][()].astype(np.int64),
                episode_index=g["index"][()],
                episode_seed=g["seed"][()],
                frame_start=g["frame_start"][()],
                length=g["length"][()],
                policy=tuple(p.decode() if isinstance(p, bytes) else str(p) for p in g["policy"][()]),
                attrs=attrs,
            )
            n_frames = f["frames"].shape[0]
            all_frames = f["frames"][()] if frames else None
    except ShardError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as e:
        raise ShardError(f"{path}: cannot read shard (truncated or corrupt?): {e}") from e
    n, nf = data.transitions, int((data.length + 1).sum())
    sizes = {
        "frames": (n_frames, nf),
        "observations": (len(data.observations), nf),
        "actions": (len(data.actions), n),
        "env_rewards": (len(data.env_rewards), n),
        "success": (len(data.success), n),
        "labels": (len(data.labels), n),
    }
    bad = {k: v for k, v in sizes.items() if v[0] != v[1]}
    if bad:
        raise ShardError(f"{path}: array lengths disagree with the episode table (found, expected): {bad}")
    return data, all_frames


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return value.decode()
    return value


def read_manifest(directory: str | Path) -> Manifest:
    """The manifest of a dataset folder, checked (:meth:`Manifest.from_dict`)."""
    directory = Path(directory)
    path = directory / MANIFEST
    if not path.is_file():
        if not directory.is_dir():
            raise FileNotFoundError(f"dataset folder not found: {directory}")
        raise ShardError(f"{path}: no manifest; is {directory} a dataset collected by `clipmotion collect`?")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ShardError(f"{path}: manifest is not valid JSON: {e}") from e
    return Manifest.from_dict(doc, str(path))


def complete_shards(directory: str | Path, manifest: Manifest | None = None) -> list[Path]:
    """The shards the manifest lists as complete, in order; warns about the others.

    A shard listed ``pending`` (its collection was interrupted) is skipped with a warning;
    one listed complete but missing, or whose size differs from the manifest's, raises
    :class:`ShardError`. Shard files the manifest does not list are ignored with a warning.
    """
    directory = Path(directory)
    manifest = manifest or read_manifest(directory)
    out, listed, pending = [], set(), 0
    for entry in sorted(manifest.shards, key=lambda e: e.first_episode):
        path = directory / entry.name
        listed.add(entry.name)
        if entry.status != "complete":
            pending += 1
            if path.exists():
                warnings.warn(f"{path}: the manifest says this shard is incomplete; skipping it", stacklevel=2)
            continue
        if not path.is_file():
            raise ShardError(f"{path}: the manifest lists this shard as complete but the file is missing")
        if path.stat().st_size != entry.bytes:
            raise ShardError(
                f"{path}: size {path.stat().st_size} bytes, the manifest says {entry.bytes}: truncated or replaced"
            )
        out.append(path)
    for path in sorted(directory.glob(SHARD_GLOB)):
        if path.name not in listed:
            warnings.warn(f"{path}: shard not in the manifest (interrupted collection?); ignoring it", stacklevel=2)
    if pending:
        warnings.warn(
            f"{directory}: {pending} of {pending + len(out)} shards are not complete (collection "
            "interrupted or still running); using the complete ones. Rerun the collect command to finish.",
            stacklevel=2,
        )
    return out


class PairSample(NamedTuple):
    """One transition of a :class:`PairDataset`."""

    obs_frame: Any
    """``(3, H, W)`` torch uint8 (or float32 in [0, 1]): camera image of ``s``."""
    next_frame: Any
    """``(3, H, W)``: camera image of ``s'``, after the action."""
    label: int
    """Motion index of the transition: 0 = unwanted, 1..n-1 the motions, n the goal."""
    policy: str
    """The policy that acted: ``expert``, ``noisy``, ``random`` or ``agent:RUN``."""
    obs: Any
    """``(39,)`` float32: state ``s``."""
    next_obs: Any
    """``(39,)`` float32: state ``s'``."""
    episode: int
    """Global episode number in the dataset."""
    step: int
    """Step of the transition in its episode (0-based)."""


def _check_dataset_args(split: str, val_fraction: float, dtype: str) -> None:
    if split not in ("train", "val", "all"):
        raise ValueError(f"split must be 'train', 'val' or 'all', got {split!r}")
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    if dtype not in ("uint8", "float"):
        raise ValueError(f"dtype must be 'uint8' or 'float', got {dtype!r}")


def held_out_episodes(episodes: np.ndarray, val_fraction: float, seed: int) -> set[int]:
    """The validation episodes: the first ``round(val_fraction * N)`` of a seeded permutation
    (at least one when ``val_fraction > 0`` and there are at least two episodes)."""
    perm = np.random.default_rng(seed).permutation(episodes)
    n_val = 0 if val_fraction == 0 or len(episodes) < 2 else max(1, round(val_fraction * len(episodes)))
    return set(perm[:n_val].tolist())


class EpisodeSplit(NamedTuple):
    """The episodes of one split of a dataset folder, as :class:`PairDataset` splits them."""

    manifest: Manifest
    task: TaskSpec
    shards: list[Path]
    """The complete shards, in order."""
    episodes: np.ndarray
    """``(E,)`` sorted episode indices of the split."""


def episode_split(
    directory: str | Path, split: Literal["train", "val", "all"] = "train", val_fraction: float = 0.1, seed: int = 0
) -> EpisodeSplit:
    """Which episodes ``split`` holds, reading only the shards' small arrays (no frames, no index)."""
    _check_dataset_args(split, val_fraction, "uint8")
    directory = Path(directory)
    manifest = read_manifest(directory)
    task = manifest.task_spec(directory)
    shards = complete_shards(directory, manifest)
    if not shards:
        raise ShardError(f"{directory}: the dataset has no complete shard")
    episodes = np.unique(np.concatenate([read_shard(p)[0].episode_index for p in shards]).astype(np.int64))
    in_val = np.isin(episodes, list(held_out_episodes(episodes, val_fraction, seed)))
    keep = {"train": ~in_val, "val": in_val, "all": np.ones_like(in_val)}[split]
    return EpisodeSplit(manifest, task, shards, episodes[keep])


class _ShardIndex(NamedTuple):
    """Every transition of the complete shards, in shard order."""

    columns: dict[str, np.ndarray]
    """``shard``, ``frame`` (row of ``o``), ``row`` (in the shard's arrays), ``episode``, ``step``."""
    labels: np.ndarray
    obs: np.ndarray
    next_obs: np.ndarray
    policy_ids: np.ndarray
    """Index into ``policies`` of each transition's policy."""
    policies: list[str]


def _index_shards(shards: Sequence[Path]) -> _ShardIndex:
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("shard", "frame", "row", "episode", "step")}
    policies: list[str] = []
    labels, obs, next_obs, policy_ids = [], [], [], []
    for s, path in enumerate(shards):
        data, _ = read_shard(path)
        for i in range(len(data.length)):
            frows, rows = data.episode_slices(i)
            t = int(data.length[i])
            cols["shard"].append(np.full(t, s))
            cols["frame"].append(np.arange(frows.start, frows.stop - 1))
            cols["row"].append(np.arange(rows.start, rows.stop))
            cols["episode"].append(np.full(t, int(data.episode_index[i])))
            cols["step"].append(np.arange(t))
            if data.policy[i] not in policies:
                policies.append(data.policy[i])
            policy_ids.append(np.full(t, policies.index(data.policy[i])))
            obs.append(data.observations[frows][:-1])
            next_obs.append(data.observations[frows][1:])
        labels.append(data.labels)
    return _ShardIndex({k: np.concatenate(v) for k, v in cols.items()}, np.concatenate(labels), np.concatenate(obs),
                       np.concatenate(next_obs), np.concatenate(policy_ids), policies)  # fmt: skip


class PairDataset(Dataset):
    """A torch ``Dataset`` of labelled image pairs ``(o, o', label)``, split by episode.

    Args:
        directory: a dataset folder written by ``clipmotion collect``.
        split: ``"train"``, ``"val"`` or ``"all"``.
        val_fraction: share of the *episodes* held out for validation (at least one
            episode when > 0 and there are at least two).
        seed: seed of the episode permutation that decides the split.
        dtype: ``"uint8"`` frames as stored, or ``"float"`` float32 in [0, 1].
        transform: optional callable applied to each :class:`PairSample`.
    """

    def __init__(
        self,
        directory: str | Path,
        split: Literal["train", "val", "all"] = "train",
        val_fraction: float = 0.1,
        seed: int = 0,
        dtype: Literal["uint8", "float"] = "uint8",
        transform: Callable[[PairSample], Any] | None = None,
    ) -> None:
        _check_dataset_args(split, val_fraction, dtype)
        self.directory = Path(directory)
        self.manifest = read_manifest(self.directory)
        self.split, self.val_fraction, self.seed = split, val_fraction, seed
        self.dtype, self.transform = dtype, transform
        self.task: TaskSpec = self.manifest.task_spec(self.directory)
        self.label_names: tuple[str, ...] = tuple(self.task.label_name(i) for i in range(self.task.n + 1))
        self.shards = complete_shards(self.directory, self.manifest)
        if not self.shards:
            raise ShardError(f"{self.directory}: the dataset has no complete shard")
        index = _index_shards(self.shards)
        self._policies = index.policies
        val_eps = held_out_episodes(np.unique(index.columns["episode"]), val_fraction, seed)
        in_val = np.isin(index.columns["episode"], list(val_eps))
        keep = {"train": ~in_val, "val": in_val, "all": np.ones_like(in_val)}[split]
        self.episodes = np.unique(index.columns["episode"][keep])
        self._shard, self._frame = index.columns["shard"][keep], index.columns["frame"][keep]
        self._episode, self._step = index.columns["episode"][keep], index.columns["step"][keep]
        self.labels = index.labels[keep]
        self._policy = index.policy_ids[keep]
        self._obs = index.obs[keep].astype(np.float32)
        self._next_obs = index.next_obs[keep].astype(np.float32)
        self._files: dict[int, h5py.File] = {}
        self._pid = os.getpid()

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def policies(self) -> np.ndarray:
        """``(N,)`` the policy name of each transition."""
        return np.asarray(self._policies, dtype=object)[self._policy]

    def label_counts(self) -> dict[str, int]:
        counts = np.bincount(self.labels, minlength=self.task.n + 1)
        return {name: int(c) for name, c in zip(self.label_names, counts, strict=True)}

    def _file(self, shard: int) -> h5py.File:
        if os.getpid() != self._pid:  # a DataLoader worker: never share a parent's handles
            self._files, self._pid = {}, os.getpid()
        f = self._files.get(shard)
        if f is None:
            path = self.shards[shard]
            try:
                f = h5py.File(path, "r")
            except OSError as e:
                raise ShardError(f"{path}: cannot open shard: {e}") from e
            self._files[shard] = f
        return f

    def frames(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """``(H, W, 3)`` uint8 frames ``o, o'`` of transition ``i``."""
        shard, row = int(self._shard[i]), int(self._frame[i])
        try:
            pair = self._file(shard)["frames"][row : row + 2]
        except (OSError, KeyError) as e:
            raise ShardError(f"{self.shards[shard]}: cannot read frames {row}..{row + 1}: {e}") from e
        return pair[0], pair[1]

    def __getitem__(self, i: int) -> Any:
        if not -len(self) <= i < len(self):
            raise IndexError(f"index {i} out of range for a dataset of {len(self)} pairs")
        i = int(i) % len(self)
        o, o2 = self.frames(i)
        a = torch.from_numpy(np.ascontiguousarray(o.transpose(2, 0, 1)))  # (3, H, W)
        b = torch.from_numpy(np.ascontiguousarray(o2.transpose(2, 0, 1)))
        if self.dtype == "float":
            a, b = a.float().div_(255), b.float().div_(255)
        sample = PairSample(
            obs_frame=a,
            next_frame=b,
            label=int(self.labels[i]),
            policy=self._policies[int(self._policy[i])],
            obs=torch.from_numpy(self._obs[i]),
            next_obs=torch.from_numpy(self._next_obs[i]),
            episode=int(self._episode[i]),
            step=int(self._step[i]),
        )
        return self.transform(sample) if self.transform else sample

    def close(self) -> None:
        for f in self._files.values():
            f.close()
        self._files = {}

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_files"] = {}
        return state

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001  (interpreter shutdown)
            pass


def _toml(text: str) -> dict[str, Any]:
    import tomllib

    return tomllib.loads(text)


# ---------------------------------------------------------------------------------------
# summary


@dataclass(frozen=True)
class DatasetSummary:
    """Counts of a dataset folder (all complete shards), for ``clipmotion dataset info``."""

    directory: Path
    manifest: Manifest
    label_names: tuple[str, ...]
    shards: int
    skipped_shards: int
    episodes: int
    transitions: int
    frames: int
    bytes: int
    raw_bytes: int
    """What the frames, states, actions, rewards and labels take uncompressed."""
    label_counts: dict[str, int]
    policy_counts: dict[str, int]
    """Transitions per policy."""
    policy_episodes: dict[str, int]
    policy_success: dict[str, float]
    """Share of each policy's episodes with Metaworld success at any step."""
    crosstab: dict[str, dict[str, int]]
    """policy -> label name -> transitions."""

    @property
    def bytes_per_transition(self) -> float:
        return self.bytes / max(self.transitions, 1)

    @property
    def compression_ratio(self) -> float:
        return self.raw_bytes / max(self.bytes, 1)


def summarize(directory: str | Path) -> DatasetSummary:
    directory = Path(directory)
    manifest = read_manifest(directory)
    names = manifest.label_names
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        shards = complete_shards(directory, manifest)
    for w in caught:
        warnings.warn(w.message, stacklevel=2)
    skipped = sum(1 for e in manifest.shards if e.status != "complete")
    label_counts = dict.fromkeys(names, 0)
    policy_counts: dict[str, int] = {}
    policy_eps: dict[str, int] = {}
    policy_succ: dict[str, int] = {}
    cross: dict[str, dict[str, int]] = {}
    episodes = transitions = frames = nbytes = raw = 0
    for path in shards:
        data, _ = read_shard(path)
        nbytes += path.stat().st_size
        with h5py.File(path, "r") as f:
            fr = f["frames"]
            frames += fr.shape[0]
            raw += sum(
                f[k].size * f[k].dtype.itemsize
                for k in ("frames", "observations", "actions", "env_rewards", "success", "labels")
            )
        for i, pol in enumerate(data.policy):
            _, rows = data.episode_slices(i)
            lab = np.bincount(data.labels[rows], minlength=len(names))
            row = cross.setdefault(pol, dict.fromkeys(names, 0))
            for k, c in enumerate(lab):
                row[names[k]] += int(c)
                label_counts[names[k]] += int(c)
            t = int(data.length[i])
            policy_counts[pol] = policy_counts.get(pol, 0) + t
            policy_eps[pol] = policy_eps.get(pol, 0) + 1
            policy_succ[pol] = policy_succ.get(pol, 0) + int(data.success[rows].any())
            episodes += 1
            transitions += t
    return DatasetSummary(
        directory=directory,
        manifest=manifest,
        label_names=names,
        shards=len(shards),
        skipped_shards=skipped,
        episodes=episodes,
        transitions=transitions,
        frames=frames,
        bytes=nbytes,
        raw_bytes=raw,
        label_counts=label_counts,
        policy_counts=policy_counts,
        policy_episodes=policy_eps,
        policy_success={p: policy_succ[p] / policy_eps[p] for p in policy_eps},
        crosstab=cross,
    )
