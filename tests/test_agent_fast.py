"""The fast paths of the DDPG update: bf16 autocast and compiled losses give the eager fp32 results."""

from __future__ import annotations

import shutil
import warnings

import pytest
import torch

from clipmotion.agents import Batch, DDPGAgent, DDPGConfig, compiling
from clipmotion.cli.train import _agent_config

SMALL = DDPGConfig(hidden_dim=64, feature_dim=16, lr=1e-3)


def batches(n: int, size: int = 64, obs_dim: int = 6, action_dim: int = 2, seed: int = 0) -> list[Batch]:
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        out.append(
            Batch(
                obs=torch.randn(size, obs_dim, generator=g),
                action=torch.rand(size, action_dim, generator=g) * 2 - 1,
                reward=torch.rand(size, generator=g),
                next_obs=torch.randn(size, obs_dim, generator=g),
                not_done=(torch.rand(size, generator=g) > 0.2).float(),
                discount=0.99 ** torch.randint(1, 4, (size,), generator=g).float(),  # n-step γᵏ
            )
        )
    return out


def all_state_tensors(agent: DDPGAgent) -> list[torch.Tensor]:
    """Every parameter, target parameter and Adam moment of the agent."""
    state = agent.state_dict()
    out = [*state["encoder"].values(), *state["actor"].values(), *state["critic"].values()]
    out += list(state["critic_target"].values())
    for opt in (state["critic_opt"], state["actor_opt"]):
        for s in opt["state"].values():
            out += [s["exp_avg"], s["exp_avg_sq"]]
    return out


def test_bf16_update_is_close_to_fp32_and_keeps_fp32_state() -> None:
    fp32 = DDPGAgent(6, 2, SMALL, seed=0)
    bf16 = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "precision": "bf16"}), seed=0)
    for step, b in enumerate(batches(5)):
        m32, m16 = fp32.update(b, step), bf16.update(b, step)
        for key in ("critic_loss", "q1", "q2", "target_q", "actor_loss"):
            assert m16[key] == pytest.approx(m32[key], rel=0.05, abs=0.02), key
    assert m16 != m32  # the bf16 matmuls did run
    state = all_state_tensors(bf16)
    assert len(state) > 40 and all(t.dtype == torch.float32 for t in state)
    # losses, TD target and Q heads in fp32 while the hidden matmuls ran in bf16
    b = batches(1, seed=1)[0]
    loss, q, y, feature = bf16.critic_loss(b, bf16.target_noise(b, 0))
    assert (loss.dtype, q.dtype, y.dtype) == (torch.float32,) * 3
    assert feature.dtype == torch.float32  # the one-layer encoder sees raw states: fp32
    with bf16._autocast():
        assert bf16.actor.net[0](feature).dtype == torch.bfloat16  # a hidden layer: bf16
    assert bf16.actor_loss(feature).dtype == torch.float32


def test_bf16_acting_is_fp32_and_identical_to_fp32_acting() -> None:
    fp32 = DDPGAgent(6, 2, SMALL, seed=0)
    bf16 = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "precision": "bf16"}), seed=0)
    obs = torch.randn(6).numpy()
    assert (fp32.act(obs, 0, eval_mode=True) == bf16.act(obs, 0, eval_mode=True)).all()


@pytest.mark.slow  # two inductor compiles, ~1 min on 2 busy cores; `make test` runs it
@pytest.mark.skipif(shutil.which("g++") is None and shutil.which("c++") is None, reason="inductor needs a C++ compiler")
def test_compiled_updates_match_eager_updates() -> None:
    eager = DDPGAgent(6, 2, SMALL, seed=0)
    compiled = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "compile": True}), seed=0)
    for step, b in enumerate(batches(4)):
        me, mc = eager.update(b, step), compiled.update(b, step)
        for key in me:
            assert mc[key] == pytest.approx(me[key], rel=1e-4, abs=1e-5), key
    assert compiled._critic_loss.compiled and compiled._actor_loss.compiled
    assert mc["compile_s"] > 0
    for te, tc in zip(all_state_tensors(eager), all_state_tensors(compiled), strict=True):
        torch.testing.assert_close(tc, te, rtol=1e-4, atol=1e-5)
    assert "compile_s" not in me
    # a second compiled agent in the same process reuses the graphs, with its own weights
    eager2 = DDPGAgent(6, 2, SMALL, seed=1)
    compiled2 = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "compile": True}), seed=1)
    for step, b in enumerate(batches(2, seed=3)):
        me, mc = eager2.update(b, step), compiled2.update(b, step)
        for key in me:
            assert mc[key] == pytest.approx(me[key], rel=1e-4, abs=1e-5), key
    for te, tc in zip(all_state_tensors(eager2), all_state_tensors(compiled2), strict=True):
        torch.testing.assert_close(tc, te, rtol=1e-4, atol=1e-5)


def test_a_failing_compile_warns_and_runs_eagerly(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken_compile(fn, **kwargs):
        def run(*args):
            raise RuntimeError("no C++ compiler found\nmore detail")

        return run

    monkeypatch.setattr(compiling.torch, "compile", broken_compile)
    eager = DDPGAgent(6, 2, SMALL, seed=0)
    fallback = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "compile": True}), seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for step, b in enumerate(batches(3)):
            me, mf = eager.update(b, step), fallback.update(b, step)
            assert {k: v for k, v in mf.items() if k != "compile_s"} == me
    assert [(w.category, str(w.message)) for w in caught] == [
        (RuntimeWarning, f"torch.compile of {name} failed (RuntimeError: no C++ compiler found); running it eagerly")
        for name in ("critic_loss", "actor_loss")
    ]  # once each, not at every update
    assert not fallback._critic_loss.compiled
    for te, tf in zip(all_state_tensors(eager), all_state_tensors(fallback), strict=True):
        torch.testing.assert_close(tf, te, rtol=0, atol=0)


def test_config_precision_and_compile_are_validated_and_parsed_from_the_cli() -> None:
    with pytest.raises(ValueError, match="DDPGConfig.precision must be one of fp32, bf16"):
        DDPGConfig(precision="fp16")
    with pytest.raises(ValueError, match="DDPGConfig.compile"):
        DDPGConfig(compile="yes")  # type: ignore[arg-type]
    cfg = _agent_config([("precision", "bf16"), ("compile", "true")])
    assert (cfg.precision, cfg.compile) == ("bf16", True)
    assert DDPGConfig.from_dict(cfg.to_dict()) == cfg
