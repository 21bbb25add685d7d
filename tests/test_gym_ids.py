"""``gymnasium.make("clipmotion/<task>", reward=...)``, its vector envs and SB3 on top."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import clipmotion  # noqa: F401  (registers the ids)
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import known_tasks, load_task

STEPS = 6


def test_import_registers_every_shipped_task_without_torch():
    code = (
        "import sys, gymnasium, clipmotion;"
        "print(sorted(k for k in gymnasium.registry if k.startswith('clipmotion/')));"
        "print('torch' in sys.modules, 'clipmotion.experiments' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[0] == str(sorted(f"clipmotion/{t}" for t in known_tasks()))
    assert out[1] == "False False"


@pytest.mark.parametrize("task", known_tasks())
def test_make_gives_the_motion_reward_of_the_labeller(task):
    env = gym.make(f"clipmotion/{task}", reward="motion-state", seed=0)
    spec = load_task(task)
    labeller = MotionLabeller(spec)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(STEPS):
        nxt, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        assert reward == labeller.label_step(obs, nxt) / spec.n
        assert info["motion"] == labeller.label_step(obs, nxt)
        obs = nxt
    assert env.spec.id == f"clipmotion/{task}"
    assert env.unwrapped.sim is env.unwrapped.metaworld_env  # Metaworld's env stays reachable
    env.close()


def test_default_reward_and_episode_steps():
    env = gym.make("clipmotion/button-press-v3", reward="default", episode_steps=5, seed=0)
    env.reset(seed=0)
    for t in range(5):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == pytest.approx(info["env_reward"], rel=1e-6)  # float32 through the model
        assert truncated == (t == 4)
    env.close()


def test_unknown_reward_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown reward 'shiny'; known rewards: .*motion-state"):
        gym.make("clipmotion/button-press-v3", reward="shiny")


def test_make_vec_rewards_equal_the_labellers():
    envs = gym.make_vec(
        "clipmotion/drawer-open-v3", num_envs=2, vectorization_mode="sync", reward="motion-state", seed=0
    )
    labeller = MotionLabeller(load_task("drawer-open-v3"))
    obs, _ = envs.reset(seed=0)
    assert not np.array_equal(obs[0], obs[1])  # the two envs run different episodes
    for _ in range(STEPS):
        nxt, rewards, *_ = envs.step(envs.action_space.sample())
        expected = labeller.labels(obs, nxt) / labeller.n
        np.testing.assert_allclose(rewards, expected)
        obs = nxt
    envs.close()


def test_stable_baselines3_checks_and_trains_on_an_id():
    from stable_baselines3 import TD3
    from stable_baselines3.common.env_checker import check_env
    from stable_baselines3.common.env_util import make_vec_env

    env = gym.make("clipmotion/button-press-v3", reward="motion-state", seed=0)
    check_env(env.unwrapped)  # our env: no longer mistaken for a GoalEnv
    check_env(env)
    env.close()

    vec = make_vec_env("clipmotion/button-press-v3", n_envs=2, seed=0, env_kwargs={"reward": "motion-state"})
    labeller = MotionLabeller(load_task("button-press-v3"))
    obs = vec.reset()
    for _ in range(STEPS):
        actions = np.stack([vec.action_space.sample() for _ in range(2)])
        nxt, rewards, dones, infos = vec.step(actions)
        assert not dones.any()
        np.testing.assert_allclose(rewards, labeller.labels(obs, nxt) / labeller.n, rtol=1e-6)
        assert [i["motion"] for i in infos] == labeller.labels(obs, nxt).tolist()
        obs = nxt
    model = TD3("MlpPolicy", vec, learning_starts=100, seed=0, policy_kwargs={"net_arch": [32, 32]})
    model.learn(200)
    assert model.num_timesteps >= 200
    vec.close()
