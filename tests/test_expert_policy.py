"""The scripted expert must not edit the observation it is given (rollout stores it)."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

from clipmotion.data.policies import ExpertPolicy
from clipmotion.data.rollout import rollout

STEPS = 4


class _RecordStates(gym.Wrapper):
    """Keeps a private copy of every observation the env returns, at the time it returns it."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.states: list[np.ndarray] = []

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.states = [obs.copy()]
        return obs, info

    def step(self, action):
        obs, *rest = self.env.step(action)
        self.states.append(obs.copy())
        return (obs, *rest)


def _v3_envs_with_experts() -> list[str]:
    import metaworld
    from metaworld.policies import ENV_POLICY_MAP

    return sorted(name for name in metaworld.ALL_V3_ENVIRONMENTS if name in ENV_POLICY_MAP)


def test_every_v3_env_has_an_expert_to_check():
    assert len(_v3_envs_with_experts()) == 50


@pytest.mark.parametrize("env_name", _v3_envs_with_experts())
def test_rollout_stores_the_states_the_env_returned(env_name):
    import metaworld

    # the bare env class (no 50-variation benchmark): a few steps are all this needs
    raw = metaworld.ALL_V3_ENVIRONMENTS[env_name]()
    raw._partially_observable = False
    raw._freeze_rand_vec = False
    raw._set_task_called = True
    raw.seed(0)
    env = _RecordStates(gym.wrappers.TimeLimit(raw, STEPS))
    expert = ExpertPolicy(SimpleNamespace(env_name=env_name))
    ep = rollout(env, expert)
    env.close()
    assert len(ep) == STEPS
    np.testing.assert_array_equal(ep.observations, np.stack(env.states))


def test_expert_leaves_its_input_unchanged_on_door_open():
    import metaworld

    raw = metaworld.ALL_V3_ENVIRONMENTS["door-open-v3"]()
    raw._partially_observable = False
    raw._freeze_rand_vec = False
    raw._set_task_called = True
    obs, _ = raw.reset()
    before = obs.copy()
    ExpertPolicy(SimpleNamespace(env_name="door-open-v3")).act(obs)
    raw.close()
    np.testing.assert_array_equal(obs, before)
