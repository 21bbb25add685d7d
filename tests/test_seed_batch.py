"""Several seeds in one process (experiments/seed_batch.py, ``grid --seeds-per-process``) give the
same runs as separate processes up to float rounding, over a few hundred updates, and resume."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from clipmotion.agents import DDPGConfig
from clipmotion.experiments.grid import GridConfig, run_folder, run_grid, seed_jobs
from clipmotion.experiments.run_dir import RunDir
from clipmotion.experiments.seed_batch import SeedBatchError, SeedBatchTrainer
from clipmotion.experiments.trainer import TrainConfig, Trainer

TASK = "button-press-v3"
SEEDS = (0, 1)


def config(seed: int, **overrides) -> TrainConfig:
    """~300 updates in a few seconds: tiny nets, 50-step episodes, 25 updates each after 100 samples."""
    values = dict(
        task=TASK, reward="motion-state", steps=600, seed=seed, episode_steps=50, updates_per_episode=25,
        warmup_samples=100, batch_size=32, buffer_size=1000, eval_every=200, eval_episodes=1, eval_horizon=60,
        eval_early_steps=30, agent=DDPGConfig(hidden_dim=32, feature_dim=16, std_decay_samples=600),
    )  # fmt: skip
    values.update(overrides)
    return TrainConfig(**values)


def close_rows(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        for k in ra:
            if k == "wall_s":
                continue
            if isinstance(ra[k], float):
                assert rb[k] == pytest.approx(ra[k], rel=1e-3, abs=1e-4), k
            else:
                assert rb[k] == ra[k], k


def separate(tmp_path: Path, **overrides) -> list[Trainer]:
    out = []
    for s in SEEDS:
        t = Trainer.create(config(s, **overrides), tmp_path / f"alone{s}")
        t.train()
        t.close()
        out.append(t)
    return out


def test_a_batch_of_seeds_equals_separate_runs_over_hundreds_of_updates(tmp_path: Path) -> None:
    alone = separate(tmp_path)
    batch = SeedBatchTrainer.create([config(s) for s in SEEDS], [tmp_path / f"batch{s}" for s in SEEDS])
    rows = batch.train()
    batch.close()
    assert alone[0].updates == 11 * 25  # after the episodes ending at 100, 150, …, 600 samples: 25 each
    for seed, t, got in zip(SEEDS, alone, rows, strict=True):
        close_rows(t.rows, got)
        mine = batch.trainers[seed]
        n = t.buffer.size
        assert mine.buffer.size == n
        np.testing.assert_allclose(mine.buffer.action[:n], t.buffer.action[:n], atol=1e-4)
        np.testing.assert_allclose(mine.buffer.obs[:n], t.buffer.obs[:n], atol=1e-4)
        for k, v in mine.agent.actor_state().items():  # the final split agent, checkpointed as a plain one
            np.testing.assert_allclose(v.numpy(), t.agent.actor_state()[k].numpy(), rtol=1e-3, atol=1e-4)
        run = RunDir.open(tmp_path / f"batch{seed}")
        assert TrainConfig.from_dict(run.read_config()) == config(seed)
        assert run.latest_checkpoint().name == "ckpt-000000600"
    assert not np.allclose(batch.trainers[0].buffer.action[:200], batch.trainers[1].buffer.action[:200])


def test_a_resumed_batch_continues_like_an_uninterrupted_one(tmp_path: Path) -> None:
    whole = SeedBatchTrainer.create([config(s) for s in SEEDS], [tmp_path / f"whole{s}" for s in SEEDS])
    expected = whole.train()
    whole.close()
    half = SeedBatchTrainer.create([config(s, steps=400) for s in SEEDS], [tmp_path / f"half{s}" for s in SEEDS])
    half.train()
    half.close()
    resumed = SeedBatchTrainer([Trainer.resume(tmp_path / f"half{s}", steps=600) for s in SEEDS])
    got = resumed.train()
    resumed.close()
    for e, g in zip(expected, got, strict=True):
        close_rows(e, g)


def test_seeds_that_cannot_share_a_batch_are_refused(tmp_path: Path) -> None:
    with pytest.raises(SeedBatchError, match="must share reward: .* has 'motion-state', .* has 'default'"):
        SeedBatchTrainer.create([config(0), config(1, reward="default")], [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(SeedBatchError, match=r"seeds of a batch must differ, got \[3, 3\]"):
        SeedBatchTrainer.create([config(3), config(3)], [tmp_path / "c", tmp_path / "d"])
    with pytest.raises(SeedBatchError, match="share the agent config"):
        SeedBatchTrainer.create(
            [config(0), config(1, agent=DDPGConfig(hidden_dim=16))], [tmp_path / "e", tmp_path / "f"]
        )


def test_grid_trains_seeds_per_process_and_groups_only_trials_that_start_alike(tmp_path: Path) -> None:
    own = ("task", "reward", "seed", "steps", "eval_every", "reward_options")
    train = {k: v for k, v in config(0, keep_replay=2).to_dict().items() if k not in own}
    grid = GridConfig(tasks=(TASK,), rewards=("motion-state",), seeds=(0, 1, 2), steps=400, eval_every=200,
                      seeds_per_process=2, train=train)  # fmt: skip
    out = tmp_path / "grid"
    assert [[t.seed for t in job] for job in seed_jobs(grid, out, grid.trials)] == [[0, 1], [2]]
    logs: list[str] = []
    result = run_grid(grid, out, log=logs.append, progress=False)
    assert len(result.ran) == 3
    assert f"grid: [1/2] {TASK}/motion-state/seed0+1 (new)" in logs
    assert f"grid: [2/2] {TASK}/motion-state/seed2 (new)" in logs
    for trial in grid.trials:
        rows = RunDir.open(run_folder(out, trial)).read_metrics()
        assert [int(r["samples"]) for r in rows] == [0, 200, 400]
    assert json.loads((out / "grid.json").read_text())["seeds_per_process"] == 2
    # a checkpoint at another sample count keeps seed 1 out of seed 0's batch
    grid2 = GridConfig(**{**grid.__dict__, "steps": 600})
    seed1 = RunDir.open(run_folder(out, grid.trials[1]))
    shutil.rmtree(seed1.checkpoints / "ckpt-000000400")
    (seed1.checkpoints / "latest").unlink()
    assert [[t.seed for t in job] for job in seed_jobs(grid2, out, grid2.trials)] == [[0, 2], [1]]
    logs.clear()
    run_grid(grid2, out, log=logs.append, progress=False)
    assert f"grid: [1/2] {TASK}/motion-state/seed0+2 (resume)" in logs
    for trial in grid.trials:
        rows = RunDir.open(run_folder(out, trial)).read_metrics()
        assert [int(r["samples"]) for r in rows] == [0, 200, 400, 600]
    with pytest.raises(ValueError, match="seeds_per_process must be an integer >= 1"):
        GridConfig(tasks=(TASK,), rewards=("default",), seeds=(0,), seeds_per_process=0)


@pytest.mark.slow  # starts a local Ray; `make test` runs it
def test_a_ray_trial_holds_a_batch_of_seeds(tmp_path: Path) -> None:
    own = ("task", "reward", "seed", "steps", "eval_every", "reward_options")
    train = {k: v for k, v in config(0, updates_per_episode=2).to_dict().items() if k not in own}
    grid = GridConfig(tasks=(TASK,), rewards=("motion-state",), seeds=(0, 1), steps=200, eval_every=100,
                      seeds_per_process=2, backend="ray", cpus_per_trial=2, ray_num_cpus=2, train=train)  # fmt: skip
    out = tmp_path / "grid"
    result = run_grid(grid, out, log=lambda _: None, progress=False)
    assert len(result.ran) == 2
    assert json.loads((out / "tune" / "trials.json").read_text()) == [t.name for t in grid.trials]
    tune_trials = [p for p in (out / "tune" / "grid").iterdir() if p.is_dir() and p.name.startswith("_tune_trainable")]
    assert len(tune_trials) == 1, [p.name for p in (out / "tune" / "grid").iterdir()]  # one Ray trial, two seeds
    for trial in grid.trials:
        rows = RunDir.open(run_folder(out, trial)).read_metrics()
        assert [int(r["samples"]) for r in rows] == [0, 100, 200]
    again = run_grid(grid, out, log=lambda _: None, progress=False)
    assert again.ran == [] and len(again.skipped_finished) == 2
