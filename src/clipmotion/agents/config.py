"""Hyper-parameters of the DDPG agent, in one frozen dataclass.

Defaults learn on a 2-core CPU (hidden width 256, two hidden layers per head); widths
and depths go up to DrQ-v2's (``hidden_dim=1024``, ``feature_dim=50``…) by configuration.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any


def _positive_int(name: str, value: Any, minimum: int = 1) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"DDPGConfig.{name} must be an integer >= {minimum}, got {value!r}")


def _in_range(name: str, value: Any, low: float, high: float, *, low_open: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    ok = ok and (low < value if low_open else low <= value) and value <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(f"DDPGConfig.{name} must be a number in {bracket}{low}, {high}], got {value!r}")


PRECISIONS = ("fp32", "bf16")


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG in the DrQ-v2 shape, on state observations.

    Exploration noise schedule: the standard deviation of the Gaussian noise added to the
    actor's action decays linearly from ``std_init`` to ``std_final`` over the first
    ``std_decay_samples`` environment samples, then stays at ``std_final`` (DrQ-v2's
    ``linear(init, final, duration)``). The same std, clipped at ``target_noise_clip``,
    smooths the target action (TD3/DrQ-v2); ``target_noise_clip=0`` turns smoothing off,
    which gives exactly ``y = r + γ·min(Q̄1, Q̄2)(s', π(s'))``.
    """

    hidden_dim: int = 256
    """Width of every hidden layer of the actor and the critics (DrQ-v2: 1024)."""
    feature_dim: int = 64
    """Width of the shared encoder's output (DrQ-v2: 50)."""
    encoder_depth: int = 1
    """Number of Linear→LayerNorm→SiLU layers of the shared state encoder."""
    actor_depth: int = 2
    """Hidden layers of the actor head (DrQ-v2: 2)."""
    critic_depth: int = 2
    """Hidden layers of each critic head (DrQ-v2: 2)."""
    lr: float = 3e-4
    """Adam learning rate of actor, critics and encoder (DrQ-v2: 1e-4)."""
    discount: float = 0.99
    """γ of the TD target."""
    n_step: int = 3
    """Rewards summed in the TD target, ``y = Σ_{i<n} γⁱ r_{t+i} + γⁿ · min_k Q̄_k(s_{t+n}, ·)``
    (never across an episode's end); 1 = the one-step target. 3 as in DrQ-v2: in
    ``results/progress-100k`` n = 3 solved drawer-open and plate-slide-side where n = 1 solved
    neither (see the README)."""
    tau: float = 0.01
    """Polyak rate: θ̄ ← (1 − τ)·θ̄ + τ·θ after every update (DrQ-v2: 0.01)."""
    action_l2: float = 1e-3
    """λ of the actor loss −min(Q1, Q2) + λ·mean‖a‖² (the paper: 1e-3)."""
    preact_l2: float = 0.0
    """λᵤ of a penalty λᵤ·mean‖u‖² on the actor's pre-tanh outputs u (π(s) = tanh u), added to the
    actor loss; 0 (the default, the paper's loss) leaves it out. Where |u| is large, tanh is flat and
    the actor's gradient through it, (1 − tanh²u)·∂Q/∂a, vanishes: a policy that commands ±1.00 for
    whole episodes (the failing pick-place agents' gripper, ``results/grid-500k/pick-place-gripper-probe.md``)
    cannot be moved by Q any more. ``action_l2`` cannot pull it back either (its gradient has the same
    factor); this penalty's gradient, 2λᵤu, grows with |u|. Measured on pick-place alone at 500K
    (``results/preact-500k``, λᵤ = 0.001): the default reward 1.0 on 3/3 seeds (0.70 without),
    motion-progress 0.33 (0.67 without)."""
    std_init: float = 0.5
    """Exploration std at sample 0."""
    std_final: float = 0.1
    """Exploration std after ``std_decay_samples`` samples (DrQ-v2: 0.1)."""
    std_decay_samples: int = 100_000
    """Samples over which the std decays linearly from ``std_init`` to ``std_final``."""
    target_noise_clip: float = 0.3
    """Clip of the target-policy smoothing noise (DrQ-v2: 0.3); 0 disables smoothing."""
    precision: str = "fp32"
    """Matmul precision of ``update``: "fp32", or "bf16" (autocast: hidden matmuls in bf16 on the
    CPU's matrix units; weights, Adam state, LayerNorm statistics, TD target, losses and the
    input layer and output heads stay fp32). ``act`` always runs in fp32."""
    compile: bool = False
    """``torch.compile`` the critic loss (TD target included) and the actor loss, one graph each;
    falls back to eager with a warning where compiling fails (e.g. no C++ compiler)."""
    fused: bool = False
    """Run every LayerNorm → SiLU pair of an eager update as one hand-written CPU kernel
    (``agents/fused.py``), forward and backward: the same maths as torch's ops up to float rounding,
    ~1.1× the fp32 eager update's speed (BENCHMARKS.md). Built with the system C compiler on first
    use; torch's ops (and a warning) where it cannot be built. No effect with ``compile=True``,
    whose graphs fuse these ops themselves."""

    def __post_init__(self) -> None:
        for name in ("hidden_dim", "feature_dim", "encoder_depth", "actor_depth", "critic_depth", "n_step"):
            _positive_int(name, getattr(self, name))
        _positive_int("std_decay_samples", self.std_decay_samples, minimum=0)
        _in_range("lr", self.lr, 0.0, 1.0, low_open=True)
        _in_range("discount", self.discount, 0.0, 1.0)
        _in_range("tau", self.tau, 0.0, 1.0, low_open=True)
        _in_range("action_l2", self.action_l2, 0.0, float("inf"))
        _in_range("preact_l2", self.preact_l2, 0.0, float("inf"))
        _in_range("std_init", self.std_init, 0.0, float("inf"))
        _in_range("std_final", self.std_final, 0.0, float("inf"))
        _in_range("target_noise_clip", self.target_noise_clip, 0.0, float("inf"))
        if self.precision not in PRECISIONS:
            raise ValueError(f"DDPGConfig.precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        for name in ("compile", "fused"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"DDPGConfig.{name} must be true or false, got {getattr(self, name)!r}")

    def std(self, step: int) -> float:
        """Exploration std after ``step`` environment samples (the linear schedule)."""
        if self.std_decay_samples == 0:
            return float(self.std_final)
        mix = min(max(step, 0) / self.std_decay_samples, 1.0)
        return float((1.0 - mix) * self.std_init + mix * self.std_final)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DDPGConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown DDPGConfig field(s) {sorted(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**data)
