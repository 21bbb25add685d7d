"""The HDF5 pair format: exact round trip, episode split, and clear errors for bad shards."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from clipmotion.data.dataset import (
    MANIFEST,
    EpisodeRecord,
    Manifest,
    PairDataset,
    PairSample,
    ShardError,
    complete_shards,
    episode_split,
    read_manifest,
    read_shard,
    spec_text,
    write_shard,
)
from clipmotion.tasks import load_task

TASK = load_task("pick-place-v3")


def fake_episode(index: int, t: int, rng: np.random.Generator, size: int = 16) -> EpisodeRecord:
    return EpisodeRecord(
        index=index,
        seed=1000 + index,
        policy=("expert", "noisy", "random")[index % 3],
        frames=rng.integers(0, 256, (t + 1, size, size, 3), dtype=np.uint8),
        observations=rng.normal(size=(t + 1, 39)),
        actions=rng.uniform(-1, 1, (t, 4)).astype(np.float32),
        env_rewards=rng.normal(size=t),
        success=rng.random(t) < 0.3,
        labels=rng.integers(0, TASK.n + 1, t),
    )


def write_fake_dataset(directory: Path, shards: list[list[EpisodeRecord]]) -> list[dict]:
    """A dataset folder by hand: shards plus a manifest that lists them complete."""
    entries = []
    for k, eps in enumerate(shards):
        info = write_shard(directory / f"shard-{k:05d}.h5", eps, {"task": TASK.name, "labeller_version": "test/1"})
        entries.append(info.to_json())
    text = spec_text(TASK)
    manifest = {
        "format": "clipmotion-pairs/1",
        "task": TASK.name,
        "spec_toml": text,
        "spec_sha256": "x",
        "labeller_version": "test/1",
        "label_names": [TASK.label_name(i) for i in range(TASK.n + 1)],
        "config": {},
        "shards": entries,
    }
    (directory / MANIFEST).write_text(json.dumps(manifest))
    return entries


@pytest.fixture
def fake(tmp_path: Path) -> tuple[Path, list[EpisodeRecord]]:
    rng = np.random.default_rng(0)
    eps = [fake_episode(i, t, rng) for i, t in enumerate([5, 7, 3, 6, 4, 8])]
    write_fake_dataset(tmp_path, [eps[:2], eps[2:5], eps[5:]])
    return tmp_path, eps


def test_shard_round_trip_is_exact(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, eps = fake
    data, frames = read_shard(directory / "shard-00001.h5", frames=True)
    assert frames is not None
    assert data.attrs["complete"] is True and data.attrs["labeller_version"] == "test/1"
    for i, ep in enumerate(eps[2:5]):
        frows, rows = data.episode_slices(i)
        assert data.episode_index[i] == ep.index and data.episode_seed[i] == ep.seed and data.policy[i] == ep.policy
        np.testing.assert_array_equal(frames[frows], ep.frames)
        np.testing.assert_array_equal(data.observations[frows], ep.observations)  # float64, bit-exact
        np.testing.assert_array_equal(data.actions[rows], ep.actions)
        np.testing.assert_array_equal(data.env_rewards[rows], ep.env_rewards)
        np.testing.assert_array_equal(data.success[rows], ep.success)
        np.testing.assert_array_equal(data.labels[rows], ep.labels)
    # a frame is stored once: T+1 frames per episode, not 2 per pair
    assert len(frames) == sum(len(ep.actions) + 1 for ep in eps[2:5])


def test_pair_dataset_yields_the_stored_pairs(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, eps = fake
    ds = PairDataset(directory, split="all")
    assert len(ds) == sum(len(ep.actions) for ep in eps)
    by_episode = {ep.index: ep for ep in eps}
    for i in range(len(ds)):
        s = ds[i]
        assert isinstance(s, PairSample)
        ep = by_episode[s.episode]
        assert s.obs_frame.dtype == torch.uint8 and s.obs_frame.shape == (3, 16, 16)
        np.testing.assert_array_equal(s.obs_frame.permute(1, 2, 0).numpy(), ep.frames[s.step])
        np.testing.assert_array_equal(s.next_frame.permute(1, 2, 0).numpy(), ep.frames[s.step + 1])
        assert s.label == ep.labels[s.step] and s.policy == ep.policy
        np.testing.assert_allclose(s.next_obs.numpy(), ep.observations[s.step + 1].astype(np.float32))
    f = PairDataset(directory, split="all", dtype="float")[3]
    assert f.obs_frame.dtype == torch.float32 and 0.0 <= f.obs_frame.min() and f.obs_frame.max() <= 1.0
    np.testing.assert_allclose(f.obs_frame * 255, ds[3].obs_frame.float(), atol=1e-4)


def test_split_is_by_episode_and_fixed_by_seed(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, eps = fake
    train = PairDataset(directory, split="train", val_fraction=0.34, seed=3)
    val = PairDataset(directory, split="val", val_fraction=0.34, seed=3)
    assert set(train.episodes) & set(val.episodes) == set()
    assert sorted([*train.episodes, *val.episodes]) == [ep.index for ep in eps]
    assert len(val.episodes) == 2  # round(0.34 * 6)
    assert len(train) + len(val) == sum(len(ep.actions) for ep in eps)
    assert {train[i].episode for i in range(len(train))} == set(train.episodes)
    again = PairDataset(directory, split="val", val_fraction=0.34, seed=3)
    assert list(again.episodes) == list(val.episodes)
    others = {tuple(PairDataset(directory, split="val", val_fraction=0.34, seed=s).episodes) for s in range(8)}
    assert len(others) > 1  # the seed does choose the split


def test_dataloader_collates_named_fields_in_worker_processes(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, eps = fake
    ds = PairDataset(directory, split="all")
    ds[0]  # opens a file in the parent; the worker must not reuse its handle
    batches = list(DataLoader(ds, batch_size=8, shuffle=False, num_workers=1))
    b = batches[0]
    assert isinstance(b, PairSample) and b.obs_frame.shape == (8, 3, 16, 16) and b.label.shape == (8,)
    assert len(b.policy) == 8 and b.policy[0] == ds[0].policy
    torch.testing.assert_close(torch.cat([x.obs_frame for x in batches]), torch.stack([s.obs_frame for s in ds]))


def test_truncated_shard_is_an_error_naming_the_file(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, _ = fake
    path = directory / "shard-00001.h5"
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ShardError, match=r"shard-00001\.h5.*truncated"):
        PairDataset(directory)
    with pytest.raises(ShardError, match=r"shard-00001\.h5: cannot read shard"):
        read_shard(path)


def test_corrupt_shard_is_an_error_naming_the_file(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, _ = fake
    path = directory / "shard-00002.h5"
    blob = bytearray(path.read_bytes())
    blob[:64] = b"\0" * 64  # same size, superblock destroyed
    path.write_bytes(bytes(blob))
    with pytest.raises(ShardError, match=r"shard-00002\.h5"):
        PairDataset(directory)


def test_unfinished_shard_is_not_valid(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    import h5py

    directory, _ = fake
    path = directory / "shard-00000.h5"
    with h5py.File(path, "r+") as f:
        f.attrs["complete"] = False
    with pytest.raises(ShardError, match=r"shard-00000\.h5: shard is incomplete"):
        read_shard(path)


def test_shard_the_manifest_calls_incomplete_is_skipped_with_a_warning(fake: tuple[Path, list[EpisodeRecord]]) -> None:
    directory, eps = fake
    manifest = json.loads((directory / MANIFEST).read_text())
    manifest["shards"][1]["status"] = "pending"
    (directory / MANIFEST).write_text(json.dumps(manifest))
    with pytest.warns(UserWarning) as record:
        ds = PairDataset(directory, split="all")
    messages = [str(w.message) for w in record]
    assert any(re.search(r"shard-00001\.h5: the manifest says this shard is incomplete; skipping", m) for m in messages)
    assert any("1 of 3 shards are not complete" in m for m in messages)
    assert sorted(set(ds._episode.tolist())) == [0, 1, 5]
    assert len(ds) == sum(len(eps[i].actions) for i in (0, 1, 5))


def test_a_hand_written_manifest_without_the_optional_fields_loads_and_writes_back_unchanged(
    fake: tuple[Path, list[EpisodeRecord]],
) -> None:
    directory, _ = fake
    doc = json.loads((directory / MANIFEST).read_text())
    m = read_manifest(directory)
    assert (m.camera, m.image_size, m.env_name, m.requested_samples, m.render_camera) == (None,) * 5
    assert [s.name for s in m.shards] == ["shard-00000.h5", "shard-00001.h5", "shard-00002.h5"]
    assert m.task_spec(directory).name == TASK.name
    assert m.to_dict() == doc  # (in the dataclass's key order, which is the order collect writes)
    doc["camera_note"] = "a key of another version"
    assert Manifest.from_dict(doc, "m.json").to_dict() == doc  # unknown keys are kept


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.pop("spec_toml"), "m.json: the manifest has no field 'spec_toml'"),
        (lambda d: d.update(label_names="reach"), "m.json: field 'label_names': expected a list of strings"),
        (lambda d: d.update(camera=3), "m.json: field 'camera': expected a camera name, found 3"),
        (lambda d: d["shards"][0].pop("bytes"), "m.json: a shard entry has no 'bytes'"),
        (lambda d: d["shards"][0].update(status="done"), "status 'done', expected one of"),
        (lambda d: d.update(format="clipmotion-pairs/0"), "manifest format is 'clipmotion-pairs/0'"),
    ],
)
def test_a_bad_manifest_field_is_named(fake: tuple[Path, list[EpisodeRecord]], change, message: str) -> None:
    directory, _ = fake
    doc = json.loads((directory / MANIFEST).read_text())
    change(doc)
    with pytest.raises(ShardError, match=re.escape(message)):
        Manifest.from_dict(doc, "m.json")


@pytest.mark.parametrize("split", ["train", "val", "all"])
def test_episode_split_is_the_split_pair_dataset_makes(fake: tuple[Path, list[EpisodeRecord]], split: str) -> None:
    directory, _ = fake
    for seed in range(4):
        got = episode_split(directory, split, val_fraction=0.34, seed=seed)
        want = PairDataset(directory, split=split, val_fraction=0.34, seed=seed)
        np.testing.assert_array_equal(got.episodes, want.episodes)
        assert got.task == want.task and got.shards == want.shards


def test_missing_shard_and_missing_manifest(fake: tuple[Path, list[EpisodeRecord]], tmp_path: Path) -> None:
    directory, _ = fake
    (directory / "shard-00002.h5").unlink()
    with pytest.raises(ShardError, match=r"shard-00002\.h5: the manifest lists this shard as complete but"):
        complete_shards(directory)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ShardError, match="no manifest"):
        PairDataset(empty)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        PairDataset(tmp_path / "nowhere")


def test_a_failed_write_leaves_no_file(tmp_path: Path) -> None:
    eps = [fake_episode(0, 4, np.random.default_rng(1))]
    with pytest.raises(TypeError):
        write_shard(tmp_path / "shard-00000.h5", eps, {"task": TASK.name, "unstorable": object()})
    assert list(tmp_path.iterdir()) == []  # neither the shard nor its temporary file
    write_shard(tmp_path / "shard-00000.h5", eps, {"task": TASK.name})
    assert [p.name for p in tmp_path.iterdir()] == ["shard-00000.h5"]
