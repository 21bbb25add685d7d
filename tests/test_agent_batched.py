"""BatchedDDPG: N seeds in one batched network compute what N separate DDPGAgents compute."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from clipmotion.agents import Batch, DDPGAgent, DDPGConfig
from clipmotion.agents.batched import BatchedDDPG, stack_batches

CFG = DDPGConfig(hidden_dim=32, feature_dim=8, lr=1e-3, encoder_depth=2)
SEEDS = [0, 1, 5]
OBS, ACT = 6, 2


def seed_batches(n_seeds: int, size: int = 32, seed: int = 0) -> list[Batch]:
    """One batch per seed, different for every seed (each samples its own replay buffer)."""
    g = torch.Generator().manual_seed(seed)
    return [
        Batch(
            obs=torch.randn(size, OBS, generator=g),
            action=torch.rand(size, ACT, generator=g) * 2 - 1,
            reward=torch.rand(size, generator=g),
            next_obs=torch.randn(size, OBS, generator=g),
            not_done=(torch.rand(size, generator=g) > 0.1).float(),
            discount=0.99 ** torch.randint(1, 4, (size,), generator=g).float(),  # n-step γᵏ
        )
        for _ in range(n_seeds)
    ]


def agent_tensors(agent: DDPGAgent) -> list[torch.Tensor]:
    state = agent.state_dict()
    out = [v for key in ("encoder", "actor", "critic", "critic_target") for v in state[key].values()]
    for opt in (state["critic_opt"], state["actor_opt"]):
        for s in opt["state"].values():
            out += [s["exp_avg"], s["exp_avg_sq"], s["step"]]
    return out


def test_split_of_a_fresh_batched_agent_is_the_seeds_agents_exactly() -> None:
    batched = BatchedDDPG(OBS, ACT, CFG, seeds=SEEDS)
    for single, seed in zip(batched.split(), SEEDS, strict=True):
        fresh = DDPGAgent(OBS, ACT, CFG, seed=seed)
        for a, b in zip(agent_tensors(single), agent_tensors(fresh), strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_batched_updates_equal_separate_agents_over_hundreds_of_updates() -> None:
    separate = [DDPGAgent(OBS, ACT, CFG, seed=s) for s in SEEDS]
    batched = BatchedDDPG(OBS, ACT, CFG, seeds=SEEDS)
    for step in range(300):
        per_seed = seed_batches(len(SEEDS), seed=step)
        expected = [agent.update(b, step) for agent, b in zip(separate, per_seed, strict=True)]
        got = batched.update(stack_batches(per_seed), step)
        if step % 50 == 0 or step == 299:
            for e, g in zip(expected, got, strict=True):
                assert g.keys() == e.keys()
                for key in e:
                    assert g[key] == pytest.approx(e[key], rel=1e-3, abs=1e-4), (step, key)
    for single, agent in zip(batched.split(), separate, strict=True):
        for a, b in zip(agent_tensors(single), agent_tensors(agent), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-4)
    # acting: the same deterministic actions, and each seed's own exploration noise
    obs = np.random.default_rng(0).normal(size=(len(SEEDS), OBS))
    np.testing.assert_allclose(
        batched.act(obs, 10, eval_mode=True),
        np.stack([a.act(o, 10, eval_mode=True) for a, o in zip(separate, obs, strict=True)]),
        atol=1e-5,
    )
    np.testing.assert_allclose(
        batched.act(obs, 10, eval_mode=False),
        np.stack([a.act(o, 10, eval_mode=False) for a, o in zip(separate, obs, strict=True)]),
        atol=1e-5,
    )


def test_batched_preact_l2_equals_separate_agents() -> None:
    """The pre-tanh penalty acts per seed in the batched actor as in each agent's own."""
    cfg = DDPGConfig(hidden_dim=32, feature_dim=8, lr=1e-3, preact_l2=0.05)
    separate = [DDPGAgent(OBS, ACT, cfg, seed=s) for s in SEEDS]
    batched = BatchedDDPG(OBS, ACT, cfg, seeds=SEEDS)
    for step in range(20):
        per_seed = seed_batches(len(SEEDS), seed=step)
        expected = [agent.update(b, step) for agent, b in zip(separate, per_seed, strict=True)]
        got = batched.update(stack_batches(per_seed), step)
    for e, g in zip(expected, got, strict=True):
        assert g["actor_loss"] == pytest.approx(e["actor_loss"], rel=1e-3, abs=1e-4)
    for single, agent in zip(batched.split(), separate, strict=True):
        for a, b in zip(agent_tensors(single), agent_tensors(agent), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-4)


def test_seeds_do_not_leak_into_each_other() -> None:
    """Seed 1's batches change only seed 1's results."""
    a, b = BatchedDDPG(OBS, ACT, CFG, seeds=SEEDS), BatchedDDPG(OBS, ACT, CFG, seeds=SEEDS)
    for step in range(5):
        batches = seed_batches(3, seed=step)
        other = list(batches)
        other[1] = seed_batches(1, seed=100 + step)[0]
        ma, mb = a.update(stack_batches(batches), step), b.update(stack_batches(other), step)
        assert ma[0] == mb[0] and ma[2] == mb[2] and ma[1] != mb[1]


def test_from_agents_is_the_inverse_of_split_and_continues_identically() -> None:
    """Stacking trained agents back (a resumed seed batch) gives the same next updates as before."""
    batched = BatchedDDPG(OBS, ACT, CFG, seeds=SEEDS)
    for step in range(20):
        batched.update(stack_batches(seed_batches(len(SEEDS), seed=step)), step)
    restacked = BatchedDDPG.from_agents(batched.split(), SEEDS)
    for a, b in zip(restacked.split(), batched.split(), strict=True):
        for x, y in zip(agent_tensors(a), agent_tensors(b), strict=True):
            torch.testing.assert_close(x, y, rtol=0, atol=0)
    for step in range(20, 30):
        per_seed = stack_batches(seed_batches(len(SEEDS), seed=step))
        assert restacked.update(per_seed, step) == batched.update(per_seed, step)


def test_from_agents_of_fresh_agents_and_actor_states() -> None:
    agents = [DDPGAgent(OBS, ACT, CFG, seed=s) for s in SEEDS]
    batched = BatchedDDPG.from_agents(agents, SEEDS)  # no update yet: no Adam moments
    assert not batched.critic_opt.state and not batched.actor_opt.state
    for state, agent in zip(batched.actor_states(), agents, strict=True):
        expected = agent.actor_state()
        assert state.keys() == expected.keys()
        for k in state:
            torch.testing.assert_close(state[k], expected[k], rtol=0, atol=0)
    with pytest.raises(ValueError, match="2 agents for 3 seeds"):
        BatchedDDPG.from_agents(agents[:2], SEEDS)
