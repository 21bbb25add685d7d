"""The fused LayerNorm+SiLU kernel (``DDPGConfig.fused``): torch's maths, forward and backward, and a clean fallback."""

from __future__ import annotations

import warnings

import pytest
import torch
import torch.nn.functional as F

from clipmotion.agents import DDPGAgent, DDPGConfig, fused
from clipmotion.agents.batched import BatchedDDPG, stack_batches
from clipmotion.agents.networks import Layers
from test_agent_fast import SMALL, all_state_tensors, batches

pytestmark = pytest.mark.skipif(not fused.available(), reason="no C compiler to build the fused kernel")


def reference(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """torch's ops, as the networks run them without the kernel."""
    if weight.dim() == 1:
        return F.silu(F.layer_norm(x, x.shape[-1:], weight, bias))
    return F.silu(torch.addcmul(bias, F.layer_norm(x, x.shape[-1:]), weight))


@pytest.mark.parametrize(
    ("shape", "members"),
    [((256, 128), 1), ((1, 64), 1), ((3, 5, 7), 1), ((2, 256, 256), 2), ((6, 33, 40), 6)],
)
def test_forward_and_backward_match_torch(shape: tuple[int, ...], members: int) -> None:
    g = torch.Generator().manual_seed(0)
    d = shape[-1]
    affine = (d,) if members == 1 else (members, 1, d)
    # spread-out inputs and affines: large |y| reaches the clamped tails of the exponential
    x = (torch.randn(shape, generator=g) * 3 + 1).requires_grad_(True)
    w = (torch.rand(affine, generator=g) * 4 - 2).requires_grad_(True)
    b = (torch.randn(affine, generator=g) * 5).requires_grad_(True)
    grad = torch.randn(shape, generator=g)
    out = fused.layer_norm_silu(x, w, b)
    out.backward(grad)
    got = [out.detach(), x.grad, w.grad, b.grad]
    x.grad = w.grad = b.grad = None
    ref = reference(x, w, b)
    ref.backward(grad)
    assert out.shape == ref.shape and out.dtype == torch.float32
    for name, a, e in zip(("out", "dx", "dw", "db"), got, [ref.detach(), x.grad, w.grad, b.grad], strict=True):
        torch.testing.assert_close(a, e, rtol=1e-4, atol=1e-4 * max(1.0, e.abs().max().item())), name


def test_bf16_input_is_normalised_in_fp32() -> None:
    x = torch.randn(16, 32).bfloat16().requires_grad_(True)
    w, b = torch.ones(32, requires_grad=True), torch.zeros(32, requires_grad=True)
    out = fused.layer_norm_silu(x, w, b)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, reference(x.float(), w, b), rtol=1e-5, atol=1e-5)
    out.sum().backward()
    assert x.grad.dtype == torch.bfloat16  # the gradient comes back in the input's dtype


def test_a_weight_that_does_not_fit_is_refused() -> None:
    with pytest.raises(ValueError, match=r"weight of shape \(3, 1, 8\) does not fit x of \(4, 5, 8\)"):
        fused.layer_norm_silu(torch.randn(4, 5, 8), torch.ones(3, 1, 8), torch.zeros(3, 1, 8))


def test_fused_agent_updates_like_the_torch_ops_and_keeps_its_state_dict(monkeypatch) -> None:
    plain = DDPGAgent(6, 2, SMALL, seed=0)
    fast = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "fused": True}), seed=0)
    nets = (fast.encoder, fast.actor, fast.critic, fast.critic_target)
    layers = [m for net in nets for m in net.modules() if isinstance(m, Layers)]
    assert len(layers) == 5 and all(m.fused for m in layers)  # the encoder's two, actor, critic, target
    calls = {"forward": 0, "backward": 0}

    def counted(name, run):  # noqa: ANN001, ANN202
        def call(*args):  # noqa: ANN002, ANN202
            calls[name] += 1
            return run(*args)

        return call

    monkeypatch.setattr(fused, "_run_forward", counted("forward", fused._run_forward))
    monkeypatch.setattr(fused, "_run_backward", counted("backward", fused._run_backward))
    for step, b in enumerate(batches(30)):
        mp, mf = plain.update(b, step), fast.update(b, step)
    # the kernel ran, forward and backward (on some CPUs its results equal torch's to the bit, so the
    # metrics alone cannot tell)
    assert calls["forward"] > 0 and calls["backward"] > 0, calls
    for key in mp:
        assert mf[key] == pytest.approx(mp[key], rel=1e-3, abs=1e-4), key
    for tp, tf in zip(all_state_tensors(plain), all_state_tensors(fast), strict=True):
        torch.testing.assert_close(tf, tp, rtol=1e-3, atol=1e-4)
    assert fast.state_dict()["critic"].keys() == plain.state_dict()["critic"].keys()


def test_batched_seeds_use_the_kernel_per_member() -> None:
    cfg = DDPGConfig(**{**SMALL.to_dict(), "fused": True})
    separate = [DDPGAgent(6, 2, cfg, seed=s) for s in (0, 1)]
    batched = BatchedDDPG(6, 2, cfg, seeds=[0, 1])
    for step in range(20):
        per_seed = [batches(1, seed=100 * step + s)[0] for s in (0, 1)]
        expected = [a.update(b, step) for a, b in zip(separate, per_seed, strict=True)]
        got = batched.update(stack_batches(per_seed), step)
    for e, g in zip(expected, got, strict=True):
        for key in e:
            assert g[key] == pytest.approx(e[key], rel=1e-3, abs=1e-4), key


def test_compiled_updates_ignore_the_flag() -> None:
    cfg = {**SMALL.to_dict(), "compile": True}
    compiled = DDPGAgent(6, 2, DDPGConfig(**cfg), seed=0)
    both = DDPGAgent(6, 2, DDPGConfig(**{**cfg, "fused": True}), seed=0)
    for step, b in enumerate(batches(2)):
        mc, mb = compiled.update(b, step), both.update(b, step)
        assert {k: v for k, v in mb.items() if k != "compile_s"} == {k: v for k, v in mc.items() if k != "compile_s"}


def test_without_a_compiler_it_warns_once_and_runs_torchs_ops(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.setattr(fused, "_lib", None)
    monkeypatch.setattr(fused, "_failed", None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # nothing built yet
    monkeypatch.setenv("CC", "/bin/false")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fast = DDPGAgent(6, 2, DDPGConfig(**{**SMALL.to_dict(), "fused": True}), seed=0)
        assert not fused.available()
    assert len(caught) == 1
    assert "fused LayerNorm+SiLU kernel could not be built (RuntimeError: /bin/false failed" in str(caught[0].message)
    assert not list((tmp_path / "clipmotion" / "kernels").glob("*"))  # no half-built library left behind
    plain = DDPGAgent(6, 2, SMALL, seed=0)
    for step, b in enumerate(batches(3)):
        assert fast.update(b, step) == plain.update(b, step)  # exactly torch's ops


def test_the_kernel_is_built_once_into_the_cache(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.setattr(fused, "_lib", None)
    monkeypatch.setattr(fused, "_failed", None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert fused.available()
    built = list((tmp_path / "clipmotion" / "kernels").glob("*"))
    assert len(built) == 1 and built[0].suffix == ".so"
    monkeypatch.setattr(fused, "_lib", None)  # a second process finds the library and compiles nothing

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(fused.subprocess, "run", no_compiler)
    assert fused.available()
