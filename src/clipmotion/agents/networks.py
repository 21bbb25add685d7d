"""The networks of the agent: a shared state encoder, the actor and a fused twin critic.

Every hidden layer is Linear → LayerNorm → SiLU. The two critics are one batched network
(weights of shape ``(2, in, out)``, one ``baddbmm`` per layer) instead of two modules, so
one update runs one forward and one backward pass for both critics.

Mixed precision (``DDPGConfig.precision="bf16"``) runs the networks under
``torch.autocast``: the hidden matmuls go to bf16 on the CPU's matrix units, while the
layers whose inputs or outputs need full precision stay fp32 (:class:`FullPrecisionLinear`
and ``EnsembleLinear(full_precision=True)``): the encoder's first layer, which sees raw
states (bf16 keeps 8 bits: 2 mm at 0.5 m), and the output heads, which give the Q values
of the TD error and the actions. Parameters are fp32 in every mode.

``DDPGConfig.fused`` runs each LayerNorm → SiLU pair as one hand-written kernel
(:mod:`clipmotion.agents.fused`) instead of torch's ops: :class:`Layers` keeps the same
modules and parameters (state dicts do not change) and only its forward differs.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from clipmotion.agents import fused as fused_kernel


class FullPrecisionLinear(nn.Linear):
    """``nn.Linear`` that autocast leaves in fp32 (same parameters and state dict keys)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return super().forward(x.float())


class Layers(nn.Sequential):
    """``nn.Sequential`` whose LayerNorm → SiLU pairs run as one fused kernel when ``fused`` is set.

    Set it with :func:`use_fused`; where the kernel cannot be built, and inside ``torch.compile``
    graphs (inductor fuses the pair itself, faster than a call into the kernel), the pairs run
    as torch ops.
    """

    fused: bool = False

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.fused or torch.compiler.is_compiling():
            return super().forward(x)  # exactly nn.Sequential
        mods = list(self)
        i = 0
        while i < len(mods):
            m, after = mods[i], mods[i + 1] if i + 1 < len(mods) else None
            if isinstance(m, nn.LayerNorm | EnsembleLayerNorm) and isinstance(after, nn.SiLU):
                x = fused_kernel.layer_norm_silu(x, m.weight, m.bias, m.eps)
                i += 2
            else:
                x = m(x)
                i += 1
        return x


def use_fused(module: nn.Module, on: bool) -> None:
    """Run every :class:`Layers` inside ``module`` with the fused LayerNorm+SiLU kernel (if it builds here)."""
    on = on and fused_kernel.available()
    for m in module.modules():
        if isinstance(m, Layers):
            m.fused = on


def mlp(
    in_dim: int, hidden_dim: int, depth: int, out_dim: int | None, *, full_precision_input: bool = False
) -> nn.Sequential:
    """``depth`` Linear→LayerNorm→SiLU layers, then a plain fp32 Linear to ``out_dim`` if given.

    ``full_precision_input`` keeps the first layer in fp32 under autocast too.
    """
    layers: list[nn.Module] = []
    width = in_dim
    for i in range(depth):
        linear = FullPrecisionLinear if full_precision_input and i == 0 else nn.Linear
        layers += [linear(width, hidden_dim), nn.LayerNorm(hidden_dim), nn.SiLU()]
        width = hidden_dim
    if out_dim is not None:
        layers.append(FullPrecisionLinear(width, out_dim))
    return Layers(*layers)


class Encoder(nn.Module):
    """Shared state encoder ``(B, obs_dim) -> (B, feature_dim)``; trained by the critic loss only."""

    def __init__(self, obs_dim: int, hidden_dim: int, feature_dim: int, depth: int) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden_dim, depth - 1, None, full_precision_input=True)
        width = hidden_dim if depth > 1 else obs_dim
        linear = nn.Linear if depth > 1 else FullPrecisionLinear  # raw states: fp32
        self.out = Layers(linear(width, feature_dim), nn.LayerNorm(feature_dim), nn.SiLU())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.out(self.net(obs))


class Actor(nn.Module):
    """Deterministic policy ``(B, feature_dim) -> (B, action_dim)`` in [-1, 1]."""

    def __init__(self, feature_dim: int, action_dim: int, hidden_dim: int, depth: int) -> None:
        super().__init__()
        self.net = mlp(feature_dim, hidden_dim, depth, action_dim)

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(feature))


class EnsembleLinear(nn.Module):
    """``k`` independent linear layers applied as one batched matmul: ``(k, B, in) -> (k, B, out)``.

    ``full_precision=True``: autocast leaves this layer in fp32 (output heads).
    """

    def __init__(self, k: int, in_dim: int, out_dim: int, full_precision: bool = False) -> None:
        super().__init__()
        self.full_precision = full_precision
        self.weight = nn.Parameter(torch.empty(k, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(k, 1, out_dim))
        bound = 1.0 / math.sqrt(in_dim)  # nn.Linear's default initialisation, per member
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.full_precision:
            with torch.autocast(x.device.type, enabled=False):
                return torch.baddbmm(self.bias, x.float(), self.weight)
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleLayerNorm(nn.Module):
    """LayerNorm over the last dim with a separate affine per ensemble member."""

    def __init__(self, k: int, dim: int, eps: float = 1e-5) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(k, 1, dim))
        self.bias = nn.Parameter(torch.zeros(k, 1, dim))
        self.eps = eps
        self.dim = dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.addcmul(self.bias, F.layer_norm(x, (self.dim,), eps=self.eps), self.weight)


class TwinCritic(nn.Module):
    """Two Q heads ``(B, feature_dim), (B, action_dim) -> (2, B)`` in one batched network."""

    def __init__(self, feature_dim: int, action_dim: int, hidden_dim: int, depth: int, k: int = 2) -> None:
        super().__init__()
        self.k = k
        layers: list[nn.Module] = []
        width = feature_dim + action_dim
        for _ in range(depth):
            layers += [EnsembleLinear(k, width, hidden_dim), EnsembleLayerNorm(k, hidden_dim), nn.SiLU()]
            width = hidden_dim
        layers.append(EnsembleLinear(k, width, 1, full_precision=True))
        self.net = Layers(*layers)

    def forward(self, feature: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([feature, action], dim=-1)  # (B, F + A)
        x = x.unsqueeze(0).expand(self.k, -1, -1)  # (k, B, F + A)
        return self.net(x).squeeze(-1)  # (k, B)
