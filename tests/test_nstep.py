"""n-step TD targets: the replay buffer's n-step batch and the agent's target, computed by hand."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from clipmotion.agents import DDPGAgent, DDPGConfig
from clipmotion.experiments.replay import ReplayBuffer

GAMMA = 0.9


def small_buffer(capacity: int = 16) -> ReplayBuffer:
    """Two episodes of 4 and 3 steps: the first truncated, the second terminal.

    Observation ``t`` is ``[t]`` (its index in the buffer), ``next_obs`` is ``[t + 0.5]``,
    rewards are ``1, 2, 4, 8`` and ``16, 32, 64``.
    """
    buf = ReplayBuffer(capacity, obs_dim=1, action_dim=1)
    for start, length, terminal in ((0, 4, False), (4, 3, True)):
        t = np.arange(start, start + length, dtype=np.float32)
        last = np.arange(length) == length - 1
        buf.add(
            obs=t[:, None], action=np.zeros((length, 1)), next_obs=(t + 0.5)[:, None], env_reward=np.zeros(length),
            terminated=last & terminal, truncated=last & (not terminal), reward=2.0 ** t,
        )  # fmt: skip
    return buf


class FixedIndex(np.random.Generator):
    """A generator whose ``integers`` returns the given indices (to pick transitions)."""

    def __init__(self, idx: list[int]) -> None:
        super().__init__(np.random.PCG64(0))
        self.idx = np.asarray(idx)

    def integers(self, *args, **kwargs):  # noqa: ANN002, ANN003
        return self.idx


def test_n_step_batch_never_sums_across_an_episode_end() -> None:
    buf = small_buffer()
    b = buf.sample(7, FixedIndex(list(range(7))), n_step=3, discount=GAMMA)
    g = GAMMA
    # episode 1 (truncated at t=3): t=0 sums 3 rewards; t=2 only 2 (t=3 ends it); t=3 only itself
    expected_reward = [1 + g * 2 + g**2 * 4, 2 + g * 4 + g**2 * 8, 4 + g * 8, 8,
                       16 + g * 32 + g**2 * 64, 32 + g * 64, 64]  # fmt: skip
    expected_next = [2.5, 3.5, 3.5, 3.5, 6.5, 6.5, 6.5]  # s_{t+k}: the last state summed
    expected_k = [3, 3, 2, 1, 3, 2, 1]
    np.testing.assert_allclose(b.reward.numpy(), expected_reward, rtol=1e-6)
    np.testing.assert_array_equal(b.next_obs.numpy()[:, 0], expected_next)
    np.testing.assert_allclose(b.discount.numpy(), [g**k for k in expected_k], rtol=1e-6)
    # a truncation bootstraps from its last state, a true terminal does not
    np.testing.assert_array_equal(b.not_done.numpy(), [1, 1, 1, 1, 0, 0, 0])


def test_one_step_batch_is_unchanged_and_the_newest_transition_ends_a_sum() -> None:
    buf = small_buffer()
    one = buf.sample(7, FixedIndex(list(range(7))), n_step=1, discount=GAMMA)
    assert one.discount is None  # the agent's own γ, exactly as before n-step existed
    np.testing.assert_array_equal(one.reward.numpy(), 2.0 ** np.arange(7))
    np.testing.assert_array_equal(one.next_obs.numpy()[:, 0], np.arange(7) + 0.5)
    # an episode still being written (no end flag yet) stops at the newest transition
    no = np.zeros(2, bool)
    buf.add(obs=np.array([[7.0], [8.0]]), action=np.zeros((2, 1)), next_obs=np.array([[7.5], [8.5]]),
            env_reward=np.zeros(2), terminated=no, truncated=no, reward=np.array([1.0, 1.0]))  # fmt: skip
    b = buf.sample(1, FixedIndex([7]), n_step=3, discount=GAMMA)
    assert b.reward.item() == pytest.approx(1 + GAMMA)
    assert b.next_obs.item() == 8.5


def test_n_step_sums_wrap_around_the_ring() -> None:
    buf = ReplayBuffer(4, obs_dim=1, action_dim=1)
    for t in range(6):  # one long episode of 6 steps in a ring of 4: slots hold t = 4, 5, 2, 3
        buf.add(obs=np.array([[t]]), action=np.zeros((1, 1)), next_obs=np.array([[t + 0.5]]), env_reward=np.zeros(1),
                terminated=np.zeros(1, bool), truncated=np.array([t == 5]), reward=np.array([float(t)]))  # fmt: skip
    b = buf.sample(1, FixedIndex([3]), n_step=3, discount=GAMMA)  # slot 3 holds t = 3 → t = 4 (slot 0), 5 (slot 1)
    assert b.reward.item() == pytest.approx(3 + GAMMA * 4 + GAMMA**2 * 5)
    assert b.next_obs.item() == 5.5


def test_agent_target_uses_the_n_step_discount() -> None:
    cfg = DDPGConfig(hidden_dim=16, feature_dim=8, discount=GAMMA, n_step=3, target_noise_clip=0.0)
    agent = DDPGAgent(1, 1, cfg, seed=0)
    b = small_buffer().sample(7, FixedIndex(list(range(7))), n_step=3, discount=GAMMA)
    with torch.no_grad():
        feature = agent.encoder(b.next_obs)
        q = agent.critic_target(feature, agent.actor(feature)).min(dim=0).values
    expected = b.reward + b.discount * b.not_done * q  # y = Σ γⁱ r + γᵏ · not_done · min Q̄(s_{t+k}, π(s_{t+k}))
    torch.testing.assert_close(agent.td_target(b, step=0), expected)
    # the terminal transitions' targets are their summed rewards alone
    torch.testing.assert_close(agent.td_target(b, step=0)[4:], b.reward[4:])


def test_n_step_must_be_a_positive_integer() -> None:
    with pytest.raises(ValueError, match="n_step"):
        DDPGConfig(n_step=0)
    with pytest.raises(ValueError, match="n_step"):
        small_buffer().sample(2, np.random.default_rng(0), n_step=0)
