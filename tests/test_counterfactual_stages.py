"""Counterfactual stages (CRM): every episode stored once per stage of the reward machine."""

from __future__ import annotations

import numpy as np
import pytest

from clipmotion.data.policies import ExpertPolicy
from clipmotion.data.rollout import rollout
from clipmotion.envs import make_env
from clipmotion.rewards import Transitions, counterfactual_lanes, make_reward
from clipmotion.tasks import load_task
from test_train_loop import tiny_config

TASK = "drawer-open-v3"


@pytest.fixture(scope="module")
def episode():
    """An expert episode of drawer-open read by the reward machine: stage-augmented states."""
    task = load_task(TASK)
    model = make_reward("motion-progress", task)
    ep = rollout(make_env(task, episode_steps=100, seed=3), ExpertPolicy(task), seed=3)
    labels = model.tracker.labeller.labels(ep.obs, ep.next_obs)
    aug = model.tracker.augment(ep.observations, model.tracker.stages(labels)).astype(np.float32)
    return task, model, aug[:-1], aug[1:]


def test_lane_j_reads_every_stage_as_at_least_j_and_is_an_episode_of_the_machine(episode):
    task, model, obs, next_obs = episode
    tracker = model.tracker
    _, stage = tracker.split(obs)
    assert stage[0] == 0 and stage.max() == task.n  # the expert goes through every stage
    lanes = counterfactual_lanes(model, obs, next_obs)
    assert len(lanes) == task.n
    for j, (lane_obs, lane_next) in enumerate(lanes, start=1):
        assert lane_obs.dtype == obs.dtype and lane_obs.shape == obs.shape
        raw, lane_stage = tracker.split(lane_obs)
        np.testing.assert_array_equal(raw, obs[:, : task.obs_dim])  # the same transitions
        np.testing.assert_array_equal(lane_stage, np.maximum(stage, j))
        # each step of the lane is what the tracker makes of the lane's own state
        for t in range(len(obs)):
            np.testing.assert_array_equal(tracker.step(lane_obs[t], next_obs[t, : task.obs_dim]), lane_next[t])
        np.testing.assert_array_equal(lane_obs[1:], lane_next[:-1])  # consecutive: n-step returns hold
    # a lane's rewards are the model's on its transitions; the goal still pays only on goal steps
    lane_obs, lane_next = lanes[0]
    r = model.rewards(Transitions(lane_obs, lane_next))
    assert r.shape == (len(obs),) and np.isfinite(r).all()
    assert not np.array_equal(r, model.rewards(Transitions(obs, next_obs)))  # the counterfactual reads differ


def test_training_stores_every_lane_and_rejects_a_reward_without_stages(tmp_path):
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import Trainer

    cfg = tiny_config(
        task=TASK, reward="motion-progress", steps=200, counterfactual_stages=True,
        agent=DDPGConfig(hidden_dim=32, feature_dim=16, std_decay_samples=200, n_step=3),
    )  # fmt: skip
    trainer = Trainer.create(cfg, tmp_path / "run")
    rows = trainer.train()
    trainer.close()
    task = load_task(TASK)
    buf = trainer.buffer
    assert trainer.capacity == 200 * (task.n + 1) and len(buf) == 200 * (task.n + 1)
    stages = np.argmax(buf.obs[: len(buf), task.obs_dim :], axis=1)
    first = stages.reshape(-1, 50)[:, 0]  # 50-step episodes: 4 episodes × (n + 1) lanes, lane by lane
    np.testing.assert_array_equal(first, np.tile(np.arange(task.n + 1), 4))
    stored = buf.reward[: len(buf)].copy()
    buf.relabel(make_reward("motion-progress", task))  # every lane's reward is the model's on its transitions
    np.testing.assert_array_equal(buf.reward[: len(buf)], stored)
    assert rows[-1]["samples"] == 200  # samples count the environment's steps, not the lanes
    with pytest.raises(ValueError, match="counterfactual_stages needs a reward that tracks"):
        Trainer.create(tiny_config(counterfactual_stages=True), tmp_path / "state")
    assert not (tmp_path / "state").exists()
