"""The training loop: replay buffer, determinism, frame rewards, evaluation, run folder, errors."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from clipmotion.agents import DDPGConfig
from clipmotion.cli import main as cli_main
from clipmotion.experiments.replay import ReplayBuffer
from clipmotion.experiments.rewards import build_reward
from clipmotion.experiments.run_dir import NotARunError, RunDir
from clipmotion.experiments.trainer import METRIC_FIELDS, TrainConfig, Trainer, evaluate_checkpoint
from clipmotion.rewards import NO_LABEL, Transitions, make_reward, register_reward
from clipmotion.tasks import load_task

TASK = "button-press-v3"


def tiny_config(**overrides) -> TrainConfig:
    """A few seconds of training: tiny nets, short episodes, short evaluations."""
    values = dict(
        task=TASK, reward="motion-state", steps=300, seed=0, episode_steps=50, updates_per_episode=4,
        warmup_samples=100, batch_size=32, eval_every=100, eval_episodes=1, eval_horizon=60, eval_early_steps=30,
        agent=DDPGConfig(hidden_dim=32, feature_dim=16, std_decay_samples=300),
    )  # fmt: skip
    values.update(overrides)
    return TrainConfig(**values)


def rows_without_time(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


# ------------------------------------------------------------------ replay buffer
def fill(buf: ReplayBuffer, n: int, reward_model, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    obs = rng.normal(0.5, 0.2, (n, buf.obs_dim))
    return buf.add(
        obs=obs, action=rng.uniform(-1, 1, (n, 4)), next_obs=obs + rng.normal(0, 0.01, obs.shape),
        env_reward=rng.random(n), terminated=np.zeros(n, bool), truncated=np.arange(n) % 10 == 9,
        reward_model=reward_model,
    )  # fmt: skip


def test_stored_text_options_are_read_as_the_command_line_reads_them():
    # runs written before reward options were stored typed hold the command line's text; the
    # committed grip_gated trials are such runs, and must still resume, evaluate and label
    root = Path(__file__).resolve().parents[1]
    stored = RunDir.open(root / "results/grip-gated-100k/runs/pick-place-v3/motion-progress/seed0").read_config()
    assert stored["reward_options"] == {"grip_gated": "true"}  # as it is on disk
    config = TrainConfig.from_dict(stored)
    assert config.reward_options == {"grip_gated": True}
    assert build_reward(config.reward, load_task(config.task), config.reward_options).grip_gated is True
    mixed = tiny_config(reward_options={"scale": "0.1", "model": "pp.safetensors", "goal_reward": 2.0}).to_dict()
    assert TrainConfig.from_dict(mixed).reward_options == {"scale": 0.1, "model": "pp.safetensors", "goal_reward": 2.0}


def test_replay_buffer_rewards_come_from_the_reward_interface_and_relabel(tmp_path: Path) -> None:
    task = load_task(TASK)
    default, state = make_reward("default", task), make_reward("motion-state", task)
    buf = ReplayBuffer(1000, task.obs_dim, 4, reward_name="default")
    fill(buf, 600, default)
    np.testing.assert_array_equal(buf.reward[:600], buf.env_reward[:600])
    buf.relabel(state)
    expected = state.rewards(Transitions(buf.obs[:600], buf.next_obs[:600]))
    np.testing.assert_array_equal(buf.reward[:600], expected)
    assert buf.reward_name == "motion-state"

    buf.save(tmp_path / "replay.npz")
    loaded = ReplayBuffer.load(tmp_path / "replay.npz")
    assert (loaded.size, loaded.pos, loaded.capacity, loaded.reward_name) == (600, 600, 1000, "motion-state")
    for c in ("obs", "action", "next_obs", "env_reward", "reward", "terminated", "truncated"):
        np.testing.assert_array_equal(getattr(loaded, c), getattr(buf, c))


def test_replay_buffer_wraps_around_and_samples_stored_transitions() -> None:
    task = load_task(TASK)
    buf = ReplayBuffer(100, task.obs_dim, 4)
    fill(buf, 80, make_reward("default", task), seed=0)
    fill(buf, 50, make_reward("default", task), seed=1)
    assert (len(buf), buf.pos) == (100, 30)
    batch = buf.sample(64, np.random.default_rng(0))
    assert batch.obs.shape == (64, task.obs_dim) and batch.not_done.shape == (64,)
    stored = {tuple(row) for row in buf.obs}
    assert all(tuple(row) in stored for row in batch.obs.numpy())
    with pytest.raises(ValueError, match="needs frames"):
        buf.relabel(type("FrameModel", (), {"name": "img", "needs_frames": True})())


def test_replay_buffer_memory_for_500k_transitions() -> None:
    buf = ReplayBuffer(500_000, 39, 4)
    assert buf.nbytes == 500_000 * ((2 * 39 + 4 + 2) * 4 + 2)  # ≈ 169 MB


# ------------------------------------------------------------------ the loop
def test_same_seed_in_process_gives_identical_actions_and_metrics(tmp_path: Path) -> None:
    runs = []
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        trainer = Trainer.create(tiny_config(seed=seed), tmp_path / name)
        rows = trainer.train()
        runs.append((rows_without_time(rows), trainer.buffer, trainer.agent.actor_state()))
        trainer.close()
    (rows_a, buf_a, actor_a), (rows_b, buf_b, actor_b), (rows_c, buf_c, _) = runs
    assert rows_a == rows_b
    assert [r["samples"] for r in rows_a] == [0, 100, 200, 300]
    assert rows_a[-1]["updates"] == 5 * 4  # after the episodes ending at 100, 150, …, 300 samples: 4 each
    np.testing.assert_array_equal(buf_a.action[: buf_a.size], buf_b.action[: buf_b.size])
    np.testing.assert_array_equal(buf_a.obs[: buf_a.size], buf_b.obs[: buf_b.size])
    for k in actor_a:
        assert np.array_equal(actor_a[k].numpy(), actor_b[k].numpy()), k
    assert not np.array_equal(buf_a.action, buf_c.action)  # the seed matters

    run = RunDir.open(tmp_path / "a")
    csv_rows = run.read_metrics()
    assert [int(r["samples"]) for r in csv_rows] == [0, 100, 200, 300] and list(csv_rows[0]) == list(METRIC_FIELDS)
    assert TrainConfig.from_dict(run.read_config()) == tiny_config()
    assert [p.name for p in run.list_checkpoints()][-1] == "ckpt-000000300"
    assert (run.latest_checkpoint() / "replay.npz").is_file()
    assert not (run.list_checkpoints()[0] / "replay.npz").exists()  # old buffers pruned
    tags = _tensorboard_tags(run.tb_path)
    assert {"charts/success_rate", "charts/episode_return", "losses/critic_loss", "losses/actor_loss"} <= tags

    # `evaluate` re-runs the evaluation of the last checkpoint and reproduces its row
    doc = evaluate_checkpoint(tmp_path / "a")
    last = rows_a[-1]
    assert doc["samples"] == 300
    for k in ("success_rate", "success_rate_early", "env_return", "motion_return"):
        assert doc[k] == pytest.approx(last[k]), k


def _tensorboard_tags(path: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(path))
    acc.Reload()
    return set(acc.Tags()["scalars"])


def test_training_rewards_follow_the_chosen_reward_model(tmp_path: Path) -> None:
    t = Trainer.create(tiny_config(reward="default", steps=100, eval_every=1000), tmp_path / "d")
    t.train()
    n = t.buffer.size
    np.testing.assert_array_equal(t.buffer.reward[:n], t.buffer.env_reward[:n])
    state = make_reward("motion-state", t.task)
    t.buffer.relabel(state)
    assert not np.array_equal(t.buffer.reward[:n], t.buffer.env_reward[:n])
    t.close()


class FrameReward:
    """A fake image reward: mean brightness change between the two frames (exactly known)."""

    name = "test-frame-reward"
    needs_frames = True
    calls: list[tuple[int, ...]] = []

    def __init__(self, task, scale: str = "1") -> None:
        self.task, self.scale = task, float(scale)

    def labels(self, batch: Transitions) -> np.ndarray:
        return np.full(batch.size, NO_LABEL)

    def rewards(self, batch: Transitions) -> np.ndarray:
        assert batch.frames is not None and batch.next_frames is not None
        FrameReward.calls.append(batch.frames.shape)
        return self.scale * np.asarray(frame_score(batch.frames, batch.next_frames), np.float32)


def frame_score(frames: np.ndarray, next_frames: np.ndarray) -> np.ndarray:
    return next_frames.mean(axis=(1, 2, 3)) - frames.mean(axis=(1, 2, 3)) + 1.0


def test_frame_reward_models_are_evaluated_at_collection_and_only_rewards_stored(tmp_path: Path) -> None:
    register_reward(FrameReward.name, FrameReward)
    FrameReward.calls.clear()
    cfg = tiny_config(reward=FrameReward.name, reward_options={"scale": "2"}, steps=100, eval_every=1000,
                      render_size=32, warmup_samples=100)  # fmt: skip
    t = Trainer.create(cfg, tmp_path / "f")
    t.train()
    assert FrameReward.calls == [(50, 32, 32, 3), (50, 32, 32, 3)]  # one batch per episode, T frames of s
    # the stored rewards are the model's on the rendered frames: replay the first episode and render it
    from clipmotion.envs import make_env
    from clipmotion.seeds import derived_seed

    env = make_env(TASK, episode_steps=50, render={"size": 32, "camera": "corner2"}, seed=derived_seed(0, 0, 1))
    env.reset(seed=int(np.random.default_rng(derived_seed(0, 0, 3)).integers(2**31)))
    frames = [env.render()]
    for a in t.buffer.action[:50]:
        env.step(a)
        frames.append(env.render())
    frames = np.stack(frames)
    np.testing.assert_allclose(t.buffer.reward[:50], 2 * frame_score(frames[:-1], frames[1:]), rtol=1e-5)
    assert not hasattr(t.buffer, "frames")
    t.close()


def test_vision_rewards_are_imported_lazily_with_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from clipmotion.rewards import base

    monkeypatch.setattr(base, "_REGISTRY", {k: v for k, v in base._REGISTRY.items() if k not in ("zsrm",)})
    monkeypatch.setitem(sys.modules, "clipmotion.vision", None)  # the module is not installed
    with pytest.raises(ValueError, match="clipmotion.vision, which is not available"):
        build_reward("zsrm", load_task(TASK))


# ------------------------------------------------------------------ errors
def test_bad_inputs_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown reward 'nope'; known rewards: .*motion-state"):
        Trainer.create(tiny_config(reward="nope"), tmp_path / "x")
    assert not (tmp_path / "x").exists()  # nothing created for a bad config
    with pytest.raises(ValueError, match="steps must be an integer >= 1, got -5"):
        tiny_config(steps=-5)
    with pytest.raises(ValueError, match="unknown backend"):
        tiny_config(backend="mpi")
    with pytest.raises(NotARunError, match="is not a clipmotion run folder"):
        Trainer.resume(tmp_path)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "--task", TASK, "--reward", "nope", "--out", "{tmp}/r"], "unknown reward 'nope'"),
        (["train", "--task", TASK, "--steps", "-3", "--out", "{tmp}/r"], "steps must be an integer >= 1"),
        (["train", "--task", "no-such-task", "--out", "{tmp}/r"], "no-such-task"),
        (["train", "--resume", "{tmp}"], "is not a clipmotion run folder"),
        (["train", "--resume", "{tmp}/missing"], "does not exist"),
        (["evaluate", "{tmp}"], "is not a clipmotion run folder"),
        (["train", "--task", TASK, "--agent", "hiden=3", "--out", "{tmp}/r"], "unknown agent field 'hiden'"),
        (
            ["train", "--task", TASK, "--agent", "hidden_dim=256", "--agent", "hidden_dim=128", "--out", "{tmp}/r"],
            "agent field hidden_dim given twice",
        ),  # fmt: skip
    ],
)
def test_cli_errors_are_one_line_with_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert cli_main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_resized_buffer_holds_the_same_transitions_oldest_first() -> None:
    task = load_task(TASK)
    buf = ReplayBuffer(100, task.obs_dim, 4)
    fill(buf, 80, make_reward("default", task), seed=0)
    fill(buf, 50, make_reward("default", task), seed=1)  # wrapped: pos 30
    order = np.r_[np.arange(30, 100), np.arange(30)]  # oldest first
    grown = buf.resized(250)
    assert (grown.capacity, len(grown), grown.pos) == (250, 100, 100)
    for c in ("obs", "action", "next_obs", "env_reward", "reward", "terminated", "truncated"):
        np.testing.assert_array_equal(getattr(grown, c)[:100], getattr(buf, c)[order])
    fill(grown, 150, make_reward("default", task), seed=2)  # fills the new room, overwrites nothing
    np.testing.assert_array_equal(grown.obs[:100], buf.obs[order])
    assert (len(grown), grown.pos) == (250, 0)
    with pytest.raises(ValueError, match="cannot shrink"):
        buf.resized(50)
