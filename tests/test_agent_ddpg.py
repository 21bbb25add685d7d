"""The DDPG agent: TD target, actor loss, encoder isolation, Polyak targets, save/load, config."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from clipmotion.agents import Batch, DDPGAgent, DDPGConfig, TwinCritic

TINY = DDPGConfig(hidden_dim=16, feature_dim=8, lr=1e-2)


def random_batch(n: int = 32, obs_dim: int = 6, action_dim: int = 2, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    return Batch(
        obs=torch.randn(n, obs_dim, generator=g),
        action=torch.rand(n, action_dim, generator=g) * 2 - 1,
        reward=torch.rand(n, generator=g),
        next_obs=torch.randn(n, obs_dim, generator=g),
        not_done=(torch.rand(n, generator=g) > 0.2).float(),
    )


class Const(nn.Module):
    """Returns a fixed tensor whatever the input."""

    def __init__(self, value: torch.Tensor) -> None:
        super().__init__()
        self.value = value

    def forward(self, *args: torch.Tensor) -> torch.Tensor:
        return self.value


def test_td_target_matches_hand_computed_values() -> None:
    agent = DDPGAgent(2, 2, DDPGConfig(discount=0.9, target_noise_clip=0.0), seed=0)
    agent.encoder = nn.Identity()
    agent.actor = Const(torch.zeros(2, 2))
    agent.critic_target = Const(torch.tensor([[1.0, 2.0], [3.0, 0.5]]))  # (k=2, B=2): Q̄1, Q̄2
    batch = Batch(
        obs=torch.zeros(2, 2), action=torch.zeros(2, 2), reward=torch.tensor([1.0, 0.0]),
        next_obs=torch.zeros(2, 2), not_done=torch.tensor([1.0, 0.0]),
    )  # fmt: skip
    # y = r + γ·not_done·min(Q̄1, Q̄2): [1 + 0.9·min(1, 3), 0 + 0.9·0·min(2, 0.5)]
    torch.testing.assert_close(agent.td_target(batch, step=0), torch.tensor([1.9, 0.0]))


def test_td_target_uses_target_critics_at_the_policy_action() -> None:
    agent = DDPGAgent(6, 2, DDPGConfig(hidden_dim=16, feature_dim=8, target_noise_clip=0.0), seed=3)
    for p in agent.critic.parameters():  # the online critic must not enter the target
        p.data.add_(1.0)
    batch = random_batch()
    with torch.no_grad():
        f2 = agent.encoder(batch.next_obs)
        q = agent.critic_target(f2, agent.actor(f2))  # (2, B)
        expected = batch.reward + 0.99 * batch.not_done * torch.minimum(q[0], q[1])
    torch.testing.assert_close(agent.td_target(batch, 0), expected)


def test_actor_loss_matches_hand_computed_values() -> None:
    agent = DDPGAgent(2, 2, DDPGConfig(action_l2=1e-3), seed=0)
    a = torch.tensor([[0.5, -0.5], [0.2, 0.1]])
    agent.actor = Const(a)

    class Q(nn.Module):  # Q1 = Σa, Q2 = 2Σa
        def forward(self, feature: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
            s = action.sum(-1)
            return torch.stack([s, 2 * s])

    agent.critic = Q()
    # min(Q1, Q2) = [0, 0.3] → −0.15;  ‖a‖² = [0.5, 0.05] → mean 0.275, λ·0.275 = 2.75e-4
    loss = agent.actor_loss(torch.zeros(2, 3))
    assert loss.item() == pytest.approx(-0.15 + 2.75e-4, abs=1e-7)


def test_preact_l2_adds_the_penalty_on_the_pre_tanh_outputs() -> None:
    agent = DDPGAgent(2, 2, DDPGConfig(action_l2=1e-3, preact_l2=0.1), seed=0)
    u = torch.tensor([[0.5, -2.0], [0.0, 1.0]])
    agent.actor.net = Const(u)  # π(s) = tanh u
    agent.critic = _SumCritic()
    a = torch.tanh(u)
    expected = -torch.minimum(a.sum(-1), 2 * a.sum(-1)).mean() + 1e-3 * a.pow(2).sum(-1).mean()
    expected = expected + 0.1 * (0.25 + 4.0 + 0.0 + 1.0) / 2  # λᵤ · mean ‖u‖²
    assert agent.actor_loss(torch.zeros(2, 3)).item() == pytest.approx(expected.item(), abs=1e-6)


def test_preact_l2_pulls_a_saturated_actor_back_where_action_l2_cannot() -> None:
    """At u = 6 (π = 0.99999) the gradient of Q and of λ‖a‖² through tanh is ~1e-5 of its size at
    u = 0; the pre-tanh penalty's gradient is 2λᵤu whatever the saturation."""

    def grad_of_bias(config: DDPGConfig) -> float:
        agent = DDPGAgent(2, 1, config, seed=0)
        layer = nn.Linear(3, 1)
        nn.init.zeros_(layer.weight)
        nn.init.constant_(layer.bias, 6.0)
        agent.actor.net = layer
        agent.critic = _SumCritic()
        agent.actor_loss(torch.zeros(4, 3)).backward()
        return layer.bias.grad.item()

    plain = grad_of_bias(DDPGConfig(action_l2=1.0))
    assert abs(plain) < 1e-3  # Q's pull (−1) and λ‖a‖²'s push (+2λa) both × (1 − tanh²6)
    with_preact = grad_of_bias(DDPGConfig(action_l2=1.0, preact_l2=0.01))
    assert with_preact == pytest.approx(plain + 2 * 0.01 * 6.0, rel=1e-4)


class _SumCritic(nn.Module):  # Q1 = Σa, Q2 = 2Σa
    def forward(self, feature: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        s = action.sum(-1)
        return torch.stack([s, 2 * s])


def test_encoder_gets_no_gradient_from_the_actor_loss() -> None:
    agent = DDPGAgent(6, 2, TINY, seed=0)
    batch = random_batch()
    agent.actor_loss(agent.encoder(batch.obs)).backward()
    assert all(p.grad is None for p in agent.encoder.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())

    # and in a full update, the encoder moves exactly as the critic step alone moves it
    full, critic_only = agent, copy.deepcopy(agent)
    full.update(batch, step=0)
    critic_only.update_critic(batch, step=0)
    for p, q in zip(full.encoder.parameters(), critic_only.encoder.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=0, atol=0)
    pairs = zip(full.actor.parameters(), critic_only.actor.parameters(), strict=True)
    moved = [not torch.equal(p, q) for p, q in pairs]
    assert any(moved)  # the actor step did happen


def test_target_networks_move_by_the_polyak_rule() -> None:
    tau = 0.05
    agent = DDPGAgent(6, 2, DDPGConfig(hidden_dim=16, feature_dim=8, tau=tau, lr=1e-2), seed=0)
    before = [p.detach().clone() for p in agent.critic_target.parameters()]
    agent.update(random_batch(), step=0)
    online = list(agent.critic.parameters())
    for old, new, theta in zip(before, agent.critic_target.parameters(), online, strict=True):
        torch.testing.assert_close(new, (1 - tau) * old + tau * theta.detach(), rtol=0, atol=1e-7)
        assert not torch.equal(new, old)


def test_twin_critic_computes_two_independent_layernorm_silu_mlps() -> None:
    torch.manual_seed(0)
    critic = TwinCritic(feature_dim=5, action_dim=3, hidden_dim=7, depth=2)
    with torch.no_grad():
        for m in critic.modules():  # non-trivial LayerNorm affines
            if hasattr(m, "weight") and m.weight.shape[-2:] == (1, 7):
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.5, 0.5)
    f, a = torch.randn(4, 5), torch.randn(4, 3)
    out = critic(f, a)  # (2, 4)
    lin1, ln1, _, lin2, ln2, _, head = critic.net
    for k in range(2):
        x = torch.cat([f, a], -1)
        x = F.silu(F.layer_norm(x @ lin1.weight[k] + lin1.bias[k], (7,), ln1.weight[k, 0], ln1.bias[k, 0]))
        x = F.silu(F.layer_norm(x @ lin2.weight[k] + lin2.bias[k], (7,), ln2.weight[k, 0], ln2.bias[k, 0]))
        torch.testing.assert_close(out[k], (x @ head.weight[k] + head.bias[k]).squeeze(-1))


def test_save_load_gives_identical_actions(tmp_path: Path) -> None:
    agent = DDPGAgent(6, 2, TINY, seed=0)
    for i in range(5):
        agent.update(random_batch(seed=i), step=i)
    torch.save(agent.state_dict(), tmp_path / "agent.pt")
    rng_state = agent.rng_state()

    other = DDPGAgent(6, 2, TINY, seed=99)
    other.load_state_dict(torch.load(tmp_path / "agent.pt", weights_only=True))
    other.set_rng_state(rng_state)
    obs = np.random.default_rng(0).normal(size=(10, 6))
    for o in obs:
        np.testing.assert_array_equal(agent.act(o, 500, eval_mode=True), other.act(o, 500, eval_mode=True))
        np.testing.assert_array_equal(agent.act(o, 500, eval_mode=False), other.act(o, 500, eval_mode=False))
    # and training continues identically (optimiser moments and the update generator came along)
    b = random_batch(seed=7)
    assert agent.update(b, 10) == other.update(b, 10)


def test_act_explores_with_the_scheduled_noise_and_eval_mode_is_deterministic() -> None:
    cfg = DDPGConfig(hidden_dim=16, feature_dim=8, std_init=0.4, std_final=0.0, std_decay_samples=100)
    agent = DDPGAgent(6, 2, cfg, seed=0)
    obs = np.zeros(6)
    mu = agent.act(obs, 0, eval_mode=True)
    np.testing.assert_array_equal(mu, agent.act(obs, 0, eval_mode=True))
    np.testing.assert_array_equal(agent.act(obs, 100, eval_mode=False), mu)  # std 0 at the end of the decay
    noisy = np.stack([agent.act(obs, 0, eval_mode=False) for _ in range(400)])
    inside = np.abs(mu) < 0.3  # away from the clip at ±1
    assert noisy.std(0)[inside] == pytest.approx(0.4, rel=0.15)


def test_noise_schedule_is_linear_then_constant() -> None:
    cfg = DDPGConfig(std_init=1.0, std_final=0.1, std_decay_samples=1000)
    assert [cfg.std(s) for s in (0, 500, 1000, 5000)] == pytest.approx([1.0, 0.55, 0.1, 0.1])


@pytest.mark.parametrize(
    "field, value",
    [("hidden_dim", 0), ("lr", 0.0), ("discount", 1.5), ("tau", 0.0), ("action_l2", -1.0), ("std_init", -0.1),
     ("preact_l2", -0.1), ("encoder_depth", 1.5), ("std_decay_samples", -1)],
)  # fmt: skip
def test_config_rejects_bad_values(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"DDPGConfig.{field}"):
        DDPGConfig(**{field: value})


def test_config_round_trips_and_rejects_unknown_fields() -> None:
    cfg = DDPGConfig(hidden_dim=1024, feature_dim=50, lr=1e-4)
    assert DDPGConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown DDPGConfig field"):
        DDPGConfig.from_dict({"hiden_dim": 3})


@pytest.mark.parametrize("units", [False, True])
def test_bf16_on_a_cpu_without_bf16_units_warns(monkeypatch, units: bool) -> None:
    import warnings

    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: units)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: units)
    if units:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            DDPGAgent(6, 2, DDPGConfig(hidden_dim=16, feature_dim=8, precision="bf16"), seed=0)
    else:
        with pytest.warns(RuntimeWarning, match=r"precision='bf16' on a CPU without AMX or AVX512-BF16"):
            DDPGAgent(6, 2, DDPGConfig(hidden_dim=16, feature_dim=8, precision="bf16"), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        DDPGAgent(6, 2, DDPGConfig(hidden_dim=16, feature_dim=8), seed=0)  # fp32: never
