"""The warm-up's actor: uniform random actions (the paper's) or the task's scripted expert."""

from __future__ import annotations

import numpy as np
import pytest

from clipmotion.data.policies import ExpertPolicy
from clipmotion.experiments.sampling import Worker, WorkerSpec
from clipmotion.experiments.trainer import TrainConfig, Trainer
from clipmotion.tasks import load_task


def _worker(policy: str, seed: int = 0, reward: str = "motion-progress") -> Worker:
    spec = WorkerSpec(task="pick-place-v3", episode_steps=100, seed=seed, agent={}, reward=reward,
                      track_stage=reward == "motion-progress", warmup_policy=policy)  # fmt: skip
    return Worker(spec, 0)


def test_an_expert_warm_up_acts_as_the_scripted_expert_on_the_raw_state_and_solves_pick_place() -> None:
    task = load_task("pick-place-v3")
    worker = _worker("expert")
    ep = worker.collect(None, 0)
    worker.close()
    assert ep.obs.shape == (100, task.obs_dim + task.n + 1)  # the stage one-hot after the raw state
    expert = ExpertPolicy(task)
    expected = np.stack([expert.act(o[: task.obs_dim]) for o in ep.obs])
    np.testing.assert_allclose(ep.action, expected, atol=1e-4)  # ep.obs is float32, the expert acted on float64
    assert ep.success.any()  # the expert places the puck within the 100-step training episode
    assert ep.next_obs[-1, task.obs_dim :].argmax() == task.n  # and the tracker saw the goal stage


def test_a_noisy_warm_up_is_reproducible_from_the_seed_and_differs_from_the_expert() -> None:
    a, b, expert = _worker("noisy"), _worker("noisy"), _worker("expert")
    ep_a, ep_b, ep_e = a.collect(None, 0), b.collect(None, 0), expert.collect(None, 0)
    state = a.get_state()
    for w in (a, b, expert):
        w.close()
    np.testing.assert_array_equal(ep_a.action, ep_b.action)
    assert not np.allclose(ep_a.action, ep_e.action)
    resumed = _worker("noisy")
    resumed.set_state(state)  # a resumed run's next warm-up episode is the one it would have had
    again = _worker("noisy")
    again.collect(None, 0)
    np.testing.assert_array_equal(resumed.collect(None, 0).action, again.collect(None, 0).action)
    resumed.close()
    again.close()


def test_the_default_warm_up_stays_uniform_random() -> None:
    worker = _worker("random", reward="default")
    ep = worker.collect(None, 0)
    worker.close()
    assert worker.warmup is None and ep.action.min() < -0.5 and ep.action.max() > 0.5
    assert TrainConfig(task="pick-place-v3").warmup_policy == "random"


def test_the_trainer_gives_its_workers_the_warm_up_policy_and_rejects_an_unknown_one(tmp_path) -> None:
    cfg = TrainConfig(task="pick-place-v3", reward="default", steps=200, warmup_samples=200, eval_every=200,
                      eval_episodes=1, eval_horizon=20, eval_early_steps=10, warmup_policy="expert")  # fmt: skip
    trainer = Trainer.create(cfg, tmp_path / "run")
    try:
        trainer.train()
        first = trainer.buffer.sample(4, np.random.default_rng(0))
    finally:
        trainer.close()
    expert = ExpertPolicy(load_task("pick-place-v3"))
    obs = first.obs.numpy()  # float32 in the buffer: the expert's gains magnify the rounding a little
    np.testing.assert_allclose(first.action.numpy(), np.stack([expert.act(o) for o in obs]), atol=1e-4)
    assert TrainConfig.from_dict(cfg.to_dict()).warmup_policy == "expert"  # config.json keeps it
    with pytest.raises(ValueError, match=r"unknown warmup_policy 'demo'; allowed: random, noisy, expert"):
        TrainConfig(task="pick-place-v3", warmup_policy="demo")


def test_a_scripted_warm_up_on_a_task_without_an_expert_is_refused_before_the_run_folder(tmp_path, monkeypatch) -> None:
    import metaworld.policies

    monkeypatch.delitem(metaworld.policies.ENV_POLICY_MAP, "pick-place-v3")
    cfg = TrainConfig(task="pick-place-v3", reward="default", steps=200, warmup_policy="noisy")
    with pytest.raises(ValueError, match="Metaworld has no scripted expert for 'pick-place-v3'"):
        Trainer.create(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()
