"""Collecting real Metaworld datasets: labels, provenance, determinism, resume, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clipmotion.agents import DDPGAgent, DDPGConfig
from clipmotion.data import collect as collect_mod
from clipmotion.data.collect import CollectConfig, collect, episode_seed, plan_shards
from clipmotion.data.dataset import MANIFEST, PairDataset, read_manifest, read_shard, sha256, spec_text
from clipmotion.data.policies import PolicyMix, load_policy, make_policy
from clipmotion.experiments.agent_policy import AgentPolicy
from clipmotion.experiments.run_dir import RunDir
from clipmotion.experiments.trainer import TrainConfig
from clipmotion.rewards import LABELLER_VERSION, MotionLabeller
from clipmotion.tasks import load_task

# torch.optim.Adam imports triton lazily (via torch._dynamo). Importing triton *after* an EGL
# (Mesa) context exists segfaults the process, before it is fine, so load it at collection
# time, before any test renders (the agent test below builds an Adam after rendering tests).
try:
    import triton  # noqa: F401
except ImportError:
    pass

# tiny: 32 px, 30-step episodes (the expert grasps by then), 2 episodes a shard -> 6 episodes, 3 shards
T = 30
SMALL = CollectConfig(task="pick-place-v3", samples=6 * T, image_size=32, episode_steps=T, episodes_per_shard=2, seed=7)


def shard_arrays(directory: Path) -> list[dict[str, np.ndarray]]:
    out = []
    for entry in read_manifest(directory).shards:
        data, frames = read_shard(directory / entry.name, frames=True)
        out.append(
            {
                "frames": frames,
                "observations": data.observations,
                "actions": data.actions,
                "labels": data.labels,
                "env_rewards": data.env_rewards,
                "success": data.success,
                "seed": data.episode_seed,
                "index": data.episode_index,
                "policy": np.array(data.policy),
            }
        )
    return out


def assert_same_dataset(a: Path, b: Path) -> None:
    sa, sb = shard_arrays(a), shard_arrays(b)
    assert len(sa) == len(sb)
    for x, y in zip(sa, sb, strict=True):
        assert x.keys() == y.keys()
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("small")
    result = collect(SMALL, out, progress=False)
    assert (result.transitions, result.episodes, result.shards) == (6 * T, 6, 3)
    return out


def test_manifest_records_spec_labeller_and_all_shards(small: Path) -> None:
    m = read_manifest(small)
    task = load_task("pick-place-v3")
    assert m.labeller_version == LABELLER_VERSION and m.spec_sha256 == sha256(spec_text(task))
    assert m.spec_toml == spec_text(task)
    assert m.config == SMALL.identity()
    assert (m.camera, m.image_size, m.requested_samples) == (SMALL.camera, 32, 6 * T)
    assert [e.name for e in m.shards] == ["shard-00000.h5", "shard-00001.h5", "shard-00002.h5"]
    assert all(e.status == "complete" and e.transitions == 2 * T for e in m.shards)
    on_disk = json.loads((small / MANIFEST).read_text())
    assert m.to_dict() == on_disk and list(m.to_dict()) == list(on_disk)  # the typed manifest writes what it read
    assert not list(small.glob(".*tmp"))
    data, _ = read_shard(small / "shard-00001.h5")
    assert data.attrs["labeller_version"] == LABELLER_VERSION and data.attrs["image_size"] == 32
    assert list(data.episode_index) == [2, 3] and list(data.episode_seed) == [episode_seed(7, 2), episode_seed(7, 3)]


def test_stored_labels_equal_labels_recomputed_from_stored_states(small: Path) -> None:
    labeller = MotionLabeller(load_task("pick-place-v3"))
    seen = set()
    for s in shard_arrays(small):
        data = s
        starts = np.concatenate([[0], np.cumsum([T + 1] * (len(data["index"]) - 1))])
        for e, f0 in enumerate(starts):
            obs = data["observations"][f0 : f0 + T + 1]
            expected = labeller.labels(obs[:-1], obs[1:])
            np.testing.assert_array_equal(data["labels"][e * T : (e + 1) * T], expected)
            seen.update(expected.tolist())
    assert len(seen) >= 3  # not a degenerate all-zero labelling


def test_episode_policies_follow_the_mix(small: Path) -> None:
    mix = PolicyMix()
    policies = np.concatenate([s["policy"] for s in shard_arrays(small)]).tolist()
    assert policies == [mix.policy_for(j) for j in range(6)]
    assert set(policies) == {"expert", "noisy", "random"}
    counts = {p: sum(mix.policy_for(j) == p for j in range(1000)) for p in ("expert", "noisy", "random")}
    assert abs(counts["expert"] - 400) <= 5 and abs(counts["noisy"] - 400) <= 5 and abs(counts["random"] - 200) <= 5


def test_frames_move_and_are_the_env_renders(small: Path) -> None:
    s = shard_arrays(small)[0]
    frames = s["frames"]
    assert frames.shape == (2 * (T + 1), 32, 32, 3) and frames.dtype == np.uint8
    assert frames.std() > 10  # a scene, not a blank image
    assert (np.abs(np.diff(frames[: T + 1].astype(int), axis=0)).sum(axis=(1, 2, 3)) > 0).mean() > 0.5


def test_same_seed_same_dataset_and_resume_after_interruption(
    small: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # interrupt the collection while it writes its second shard
    real = collect_mod.write_shard
    calls = {"n": 0}

    def dying_write(path, episodes, meta):  # noqa: ANN001
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(path, episodes, meta)

    monkeypatch.setattr(collect_mod, "write_shard", dying_write)
    with pytest.raises(KeyboardInterrupt):
        collect(SMALL, tmp_path, progress=False)
    monkeypatch.undo()
    m = read_manifest(tmp_path)
    assert [e.status for e in m.shards] == ["complete", "pending", "pending"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST, "shard-00000.h5"]
    (tmp_path / "shard-00001.h5").write_bytes(b"half written")  # say a crashed non-atomic writer left this
    with pytest.warns(UserWarning, match=r"shard-00001\.h5: the manifest says this shard is incomplete; skipping"):
        ds = PairDataset(tmp_path, split="all")
    assert len(ds) == 2 * T
    (tmp_path / "shard-00001.h5").unlink()
    # rerunning the same command resumes and reaches the requested count: the same dataset
    result = collect(SMALL, tmp_path, progress=False)
    assert (result.transitions, result.collected_shards) == (6 * T, 2)
    assert_same_dataset(small, tmp_path)
    # running it again is a no-op
    assert collect(SMALL, tmp_path, progress=False).collected_shards == 0


def test_resume_refuses_other_settings(small: Path) -> None:
    other = CollectConfig(**{**SMALL.__dict__, "image_size": 48})
    with pytest.raises(ValueError, match=r"image_size: 32 there, 48 now"):
        collect(other, small, progress=False)


def test_more_samples_extends_the_dataset(small: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copytree(small, tmp_path / "d")
    bigger = CollectConfig(**{**SMALL.__dict__, "samples": 7 * T + 1})  # 8 episodes: shard 3 is new
    result = collect(bigger, tmp_path / "d", progress=False)
    assert (result.transitions, result.collected_shards) == (8 * T, 1)
    assert [p.episodes for p in plan_shards(bigger)] == [2, 2, 2, 2]
    assert len(PairDataset(tmp_path / "d", split="all")) == 8 * T
    assert shard_arrays(tmp_path / "d")[:3][1]["seed"].tolist() == shard_arrays(small)[1]["seed"].tolist()


def test_policy_mix_parsing_and_errors() -> None:
    mix = PolicyMix.parse("expert=2, random=1")
    assert mix.shares == {"expert": 2 / 3, "random": 1 / 3} and str(mix) == "expert=2,random=1"
    assert PolicyMix.parse("agent:runs/x=1").weights == (("agent:runs/x", 1.0),)
    for bad, match in [
        ("expert", "NAME=WEIGHT"),
        ("expert=x", "bad weight"),
        ("magic=1", "unknown policy"),
        ("expert=-1", ">= 0"),
        ("expert=0", "sum to 0"),
        ("expert=1,expert=2", "twice"),
    ]:
        with pytest.raises(ValueError, match=match):
            PolicyMix.parse(bad)


def test_noisy_expert_is_configurable_and_seeded() -> None:
    task = load_task("pick-place-v3")
    obs = np.zeros(39)
    obs[:3], obs[4:7], obs[36:39] = [0, 0.6, 0.2], [0.05, 0.7, 0.02], [0.1, 0.8, 0.2]
    expert = make_policy("expert", task, np.random.default_rng(0)).act(obs)
    from clipmotion.data.policies import NoiseConfig

    quiet = make_policy("noisy", task, np.random.default_rng(0), NoiseConfig(sigma=0.0, random_prob=0.0))
    np.testing.assert_array_equal(quiet.act(obs), expert)
    wild = [make_policy("noisy", task, np.random.default_rng(5), NoiseConfig(sigma=0.5)).act(obs) for _ in range(2)]
    np.testing.assert_array_equal(wild[0], wild[1])
    assert not np.array_equal(wild[0], expert)


def test_agent_policy_needs_a_training_run(tmp_path: Path) -> None:
    task = load_task("pick-place-v3")
    with pytest.raises(ValueError, match="agent policies need a training run; no run folder"):
        make_policy(f"agent:{tmp_path / 'missing'}", task, np.random.default_rng(0))
    with pytest.raises(ValueError, match="agent policies need a training run; .*(no config|not a clipmotion run)"):
        AgentPolicy(tmp_path, task)  # an empty folder is no training run


def test_agent_policy_loads_a_run_checkpoint_and_acts_like_the_agent(tmp_path: Path) -> None:
    """Uses the experiments package's run folder and checkpoint format as they are."""
    task = load_task("pick-place-v3")
    cfg = TrainConfig(task="pick-place-v3", agent=DDPGConfig(hidden_dim=32, feature_dim=16))
    run = RunDir.create(tmp_path / "run", cfg.to_dict())
    agent = DDPGAgent(task.obs_dim, 4, cfg.agent, seed=1)
    run.save_checkpoint(1000, agent.state_dict(), {"samples": 1000}, lambda p: p.write_bytes(b""))
    policy = make_policy(f"agent:{tmp_path / 'run'}", task, np.random.default_rng(0))
    obs = np.random.default_rng(2).normal(size=(5, 39))
    for o in obs:
        np.testing.assert_array_equal(policy.act(o), agent.act(o, 0, True))
    assert policy.name == f"agent:{tmp_path / 'run'}"
    assert make_policy(f"agent:{tmp_path / 'run'}@1000", task, np.random.default_rng(0)).checkpoint.name.endswith(
        "1000"
    )
    with pytest.raises(ValueError, match="agent policies need a training run; .*no checkpoint '5'"):
        make_policy(f"agent:{tmp_path / 'run'}@5", task, np.random.default_rng(0))
    with pytest.raises(ValueError, match="trained on pick-place-v3, not on drawer-open-v3"):
        make_policy(f"agent:{tmp_path / 'run'}", load_task("drawer-open-v3"), np.random.default_rng(0))


def test_agent_policies_come_from_the_registered_loader(tmp_path: Path) -> None:
    """data/ builds agent:RUN_DIR through the loader experiments/ registered, or says none is."""
    task = load_task("pick-place-v3")
    with pytest.raises(ValueError, match="no loader for agent:RUN_DIR policies is registered"):
        load_policy(f"agent:{tmp_path}", task, loaders={})
    seen = []
    policy = load_policy(f"agent:{tmp_path}@7", task, {"agent:": lambda spec, t: seen.append((spec, t)) or "built"})
    assert policy == "built" and seen == [(f"{tmp_path}@7", task)]


def test_cli_collect_and_dataset_info(small: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from clipmotion.cli import main

    args = [
        "collect",
        "--task",
        "pick-place-v3",
        "--samples",
        str(6 * T),
        "--out",
        str(small),
        "--image-size",
        "32",
        "--episode-steps",
        str(T),
        "--episodes-per-shard",
        "2",
        "--seed",
        "7",
        "--no-progress",
    ]
    assert main(args) == 0  # the same command again: a complete dataset, nothing to do
    assert f"{6 * T} transitions in 6 episodes, 3 shards (0 collected now" in capsys.readouterr().out
    png = tmp_path / "m.png"
    assert main(["dataset", "info", str(small), "--montage", str(png)]) == 0
    out = capsys.readouterr().out
    ds = PairDataset(small, split="all")
    counts = ds.label_counts()
    printed = {}
    for line in out.split("transitions per label:")[1].split("transitions per policy")[0].strip().splitlines():
        k, name, n, _share = line.split()
        printed[name] = int(n)
        assert ds.label_names[int(k)] == name
    assert printed == counts and sum(printed.values()) == 6 * T
    assert f"{6 * T} transitions · 6 episodes" in out and "expert" in out and "random" in out
    from PIL import Image

    assert Image.open(png).size[0] > 300
    assert (
        main(
            [
                "collect",
                "--task",
                "pick-place-v3",
                "--samples",
                "10",
                "--out",
                str(tmp_path / "x"),
                "--policy-mix",
                "wizard=1",
            ]
        )
        == 2
    )
    assert "unknown policy 'wizard'" in capsys.readouterr().err
    manifest = json.loads((small / MANIFEST).read_text())
    assert manifest["requested_samples"] == 6 * T
