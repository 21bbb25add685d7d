"""The one episode loop (envs/episode.run_episode) against a tiny env whose every step is known."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from clipmotion.envs.episode import run_episode


class CountingEnv(gym.Env):
    """obs = [seed, t]; reward t; success from step 3 on; terminates at ``end`` or truncates at ``horizon``."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, horizon: int = 5, end: int | None = None, log: list | None = None) -> None:
        self.horizon, self.end, self.log = horizon, end, log if log is not None else []

    def reset(self, *, seed=None, options=None):
        self.seed_, self.t = seed, 0
        self.log.append(("reset", seed))
        return np.array([seed, 0.0]), {}

    def step(self, action):
        self.t += 1
        self.log.append(("step", float(action[0])))
        info = {"success": self.t >= 3} if self.t != 4 else {}  # step 4 gives no success key
        obs = np.array([self.seed_, float(self.t)])
        return obs, float(self.t), self.t == self.end, self.t == self.horizon, info

    def render(self):
        self.log.append(("render", self.t))
        return np.full((2, 2, 3), self.t, np.uint8)


def test_steps_actions_rewards_flags_and_success_are_kept_in_order() -> None:
    log: list = []
    env = CountingEnv(horizon=5, log=log)
    seen = []

    def act(obs, t):
        seen.append((obs.tolist(), t))
        return np.array([t / 10], np.float32)

    steps = run_episode(env, act, seed=7, render_fn=env.render, on_reset=lambda: log.append(("start",)))
    assert len(steps) == 5
    assert seen == [([7.0, float(t)], t) for t in range(5)]  # act sees the observation before step t
    np.testing.assert_array_equal(steps.observations, [[7.0, t] for t in range(6)])
    np.testing.assert_array_equal(steps.actions, np.array([[t / 10] for t in range(5)], np.float32))
    assert steps.actions.dtype == np.float32 and steps.rewards.dtype == np.float64
    np.testing.assert_array_equal(steps.rewards, [1, 2, 3, 4, 5])
    np.testing.assert_array_equal(steps.success, [False, False, True, False, True])
    np.testing.assert_array_equal(steps.terminated, [False] * 5)
    np.testing.assert_array_equal(steps.truncated, [False] * 4 + [True])
    assert [int(f[0, 0, 0]) for f in steps.frames] == [0, 1, 2, 3, 4, 5]
    assert log[:3] == [("reset", 7), ("start",), ("render", 0)]  # on_reset before the first frame
    assert log[3:5] == [("step", 0.0), ("render", 1)]


@pytest.mark.parametrize("end", [2, 1])
def test_a_terminal_step_ends_the_episode_and_no_render_means_no_frames(end: int) -> None:
    steps = run_episode(CountingEnv(horizon=5, end=end), lambda obs, t: np.zeros(1, np.float32), seed=0)
    assert len(steps) == end and steps.frames is None
    assert steps.terminated.tolist() == [False] * (end - 1) + [True]
    assert steps.observations.shape == (end + 1, 2)
