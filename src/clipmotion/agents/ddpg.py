"""DDPG with a shared state encoder and clipped double Q, in the DrQ-v2 shape.

Sources: Yarats et al., "Mastering Visual Continuous Control: Improved Data-Augmented
Reinforcement Learning" (DrQ-v2, ``drqv2.py``: the agent API, the encoder trained only by
the critic, the linear std schedule); Fujimoto et al. 2018 (TD3: clipped double Q and
target-policy smoothing); Dang & Edelkamp (CLIP-Motion: LayerNorm, SiLU, λ·mean‖a‖²).

* critic target ``y = r + γᵏ · not_done · min(Q̄1, Q̄2)(s', π(s') + ε)``, with ε the
  clipped smoothing noise (``target_noise_clip=0``: ε = 0). For an n-step batch
  (``DDPGConfig.n_step``, built by the replay buffer) ``r = Σ_{i<k} γⁱ r_{t+i}``, ``s'`` is
  ``s_{t+k}`` and ``k ≤ n`` is shorter where the episode ended first; ``k = 1`` is the
  one-step target;
* critic loss ``Σ_k mean (Q_k(s, a) − y)²`` trains the critics *and* the encoder;
* actor loss ``−mean min(Q1, Q2)(s, π(s)) + λ · mean ‖π(s)‖²`` on detached features, so
  the encoder gets no gradient from it;
* targets ``θ̄ ← (1 − τ)·θ̄ + τ·θ`` for the critics after each update.

>>> agent = DDPGAgent(obs_dim=39, action_dim=4, seed=0)                     # doctest: +SKIP
>>> action = agent.act(obs, step=0, eval_mode=False)                          # doctest: +SKIP
>>> metrics = agent.update(batch, step=0)   # {'critic_loss': ..., ...}        # doctest: +SKIP

The agent never logs; the runner logs what ``update`` returns.

Fast paths, behind the same ``update`` (the maths stays in :meth:`DDPGAgent.critic_loss`
and :meth:`DDPGAgent.actor_loss`): ``DDPGConfig.precision="bf16"`` runs both losses under
``torch.autocast`` (see ``networks.py`` for what stays fp32), ``DDPGConfig.compile=True``
compiles each loss into one graph (forward and backward; :mod:`clipmotion.agents.compiling`).
The target smoothing noise is drawn eagerly outside those graphs, so every mode draws the
same noise from the same generator.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from clipmotion.agents.compiling import CompiledOnce
from clipmotion.agents.config import DDPGConfig
from clipmotion.agents.networks import Actor, Encoder, TwinCritic, use_fused
from clipmotion.hardware import warn_if_bf16_is_slow


class Batch(NamedTuple):
    """A training batch as float32 tensors on the agent's device."""

    obs: torch.Tensor
    """``(B, obs_dim)`` state s."""
    action: torch.Tensor
    """``(B, action_dim)`` action a."""
    reward: torch.Tensor
    """``(B,)`` reward of the transition."""
    next_obs: torch.Tensor
    """``(B, obs_dim)`` state s'."""
    not_done: torch.Tensor
    """``(B,)`` 0 where s' is terminal (no bootstrap), else 1; a time-limit truncation is not terminal."""
    discount: torch.Tensor | None = None
    """``(B,)`` γᵏ for a k-step return in ``reward``; None = ``DDPGConfig.discount`` (one step)."""


def _adam(params: list[nn.Parameter], lr: float) -> torch.optim.Adam:
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):  # a torch/device without fused Adam
        return torch.optim.Adam(params, lr=lr, foreach=True)


def soft_update(target: list[torch.Tensor], online: list[torch.Tensor], tau: float) -> None:
    """``θ̄ ← θ̄ + τ(θ − θ̄)``, i.e. ``(1 − τ)·θ̄ + τ·θ``, for all tensors in one fused call."""
    with torch.no_grad():
        torch._foreach_lerp_(target, online, tau)


class DDPGAgent:
    """DDPG on state observations. ``actor_only=True`` builds only what ``act`` needs (samplers)."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        config: DDPGConfig | None = None,
        seed: int = 0,
        device: str | torch.device = "cpu",
        actor_only: bool = False,
    ) -> None:
        if obs_dim < 1 or action_dim < 1:
            raise ValueError(f"obs_dim and action_dim must be >= 1, got {obs_dim} and {action_dim}")
        self.config = cfg = config or DDPGConfig()
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.device = torch.device(device)
        self.actor_only = actor_only
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.encoder = Encoder(obs_dim, cfg.hidden_dim, cfg.feature_dim, cfg.encoder_depth).to(self.device)
            self.actor = Actor(cfg.feature_dim, action_dim, cfg.hidden_dim, cfg.actor_depth).to(self.device)
            if not actor_only:
                self.critic = TwinCritic(cfg.feature_dim, action_dim, cfg.hidden_dim, cfg.critic_depth).to(self.device)
        for net in (self.encoder, self.actor, getattr(self, "critic", None)):
            if net is not None:
                use_fused(net, cfg.fused)
        self.noise_rng = np.random.default_rng(seed)
        """Exploration noise of :meth:`act`."""
        if actor_only:
            return
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.critic_opt = _adam([*self.encoder.parameters(), *self.critic.parameters()], cfg.lr)
        self.actor_opt = _adam(list(self.actor.parameters()), cfg.lr)
        self._actor_params = list(self.actor.parameters())
        self._critic_params = list(self.critic.parameters())
        self._target_params = list(self.critic_target.parameters())
        self.update_generator = torch.Generator(device=self.device).manual_seed(seed)
        """Target-policy smoothing noise of :meth:`update`."""
        if cfg.precision == "bf16":
            warn_if_bf16_is_slow(
                "DDPGConfig.precision='bf16'",
                self.device,
                hint="use precision='fp32' (compile=True is faster in fp32 too)",
            )
        self._critic_loss: CompiledOnce | None = None
        self._actor_loss: CompiledOnce | None = None
        if cfg.compile:
            self._critic_loss = CompiledOnce(self.critic_loss, "critic_loss")
            self._actor_loss = CompiledOnce(self.actor_loss, "actor_loss")

    def _autocast(self) -> torch.autocast:
        """bf16 autocast for ``precision="bf16"``, else a disabled (no-op) one."""
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.config.precision == "bf16")

    # ---------------------------------------------------------------- acting
    @torch.inference_mode()
    def act(self, obs: np.ndarray, step: int, eval_mode: bool) -> np.ndarray:
        """``(obs_dim,)`` state → ``(action_dim,)`` float32 action in [-1, 1].

        Exploration adds N(0, std(step)²) noise (see :class:`DDPGConfig`); ``eval_mode``
        returns the deterministic action π(s).
        """
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device).unsqueeze(0)  # (1, D)
        mu = self.actor(self.encoder(x))[0].cpu().numpy()  # (A,)
        if eval_mode:
            return mu.astype(np.float32)
        noise = self.noise_rng.normal(0.0, self.config.std(step), size=mu.shape)
        return np.clip(mu + noise, -1.0, 1.0).astype(np.float32)

    # ---------------------------------------------------------------- losses
    def target_noise(self, batch: Batch, step: int) -> torch.Tensor | None:
        """``(B, A)`` clipped smoothing noise ε ~ clip(N(0, std(step)²)) of the target action; None when off."""
        cfg = self.config
        if cfg.target_noise_clip <= 0:
            return None
        noise = torch.randn(batch.action.shape, generator=self.update_generator, device=self.device)  # (B, A)
        return (noise * cfg.std(step)).clamp_(-cfg.target_noise_clip, cfg.target_noise_clip)

    def td_target(self, batch: Batch, step: int) -> torch.Tensor:
        """``(B,)`` TD target ``r + γᵏ · not_done · min_j Q̄_j(s', π(s') + ε)``, without grad."""
        return self._td_target(batch, self.target_noise(batch, step))

    def _td_target(self, batch: Batch, noise: torch.Tensor | None) -> torch.Tensor:
        with torch.no_grad():
            with self._autocast():
                next_feature = self.encoder(batch.next_obs)  # (B, F)
                next_action = self.actor(next_feature)  # (B, A), fp32 head
                if noise is not None:
                    next_action = (next_action + noise).clamp(-1.0, 1.0)
                target_q = self.critic_target(next_feature, next_action).min(dim=0).values  # (B,), fp32 head
            discount = self.config.discount if batch.discount is None else batch.discount  # γ or (B,) γᵏ
            return batch.reward + discount * batch.not_done * target_q

    def critic_loss(
        self, batch: Batch, noise: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """``Σ_k mean (Q_k(s, a) − y)²`` with ``y`` from :meth:`td_target` (smoothing noise ``noise``).

        Returns the loss, ``q`` ``(2, B)``, ``y`` ``(B,)`` and the features ``(B, F)`` of ``s``. Means
        run over the last (batch) axis, so networks with a leading seed axis
        (:class:`~clipmotion.agents.batched.BatchedDDPG`) give ``(N,)`` losses, one per seed.
        """
        y = self._td_target(batch, noise)  # (B,)
        with self._autocast():
            feature = self.encoder(batch.obs)  # (B, F)
            q = self.critic(feature, batch.action)  # (2, B), fp32 head
        loss = (q - y).pow(2).mean(dim=-1).sum(dim=0)  # () or (N,)
        return loss, q, y, feature

    def actor_loss(self, feature: torch.Tensor) -> torch.Tensor:
        """``−mean min(Q1, Q2)(s, π(s)) + λ · mean ‖π(s)‖² [+ λᵤ · mean ‖u‖², π(s) = tanh u]`` on
        *detached* features (``()`` or ``(N,)``); the last term only with ``preact_l2 > 0``."""
        feature = feature.detach()
        cfg = self.config
        with self._autocast():
            if cfg.preact_l2 > 0:
                preact = self.actor.net(feature)  # (B, A), fp32 head
                action = torch.tanh(preact)
            else:
                action = self.actor(feature)  # (B, A), fp32 head
            q = self.critic(feature, action).min(dim=0).values  # (B,)
        loss = -q.mean(dim=-1) + cfg.action_l2 * action.pow(2).sum(dim=-1).mean(dim=-1)
        if cfg.preact_l2 > 0:
            loss = loss + cfg.preact_l2 * preact.pow(2).sum(dim=-1).mean(dim=-1)
        return loss

    # ---------------------------------------------------------------- updates
    def update_critic(self, batch: Batch, step: int) -> tuple[dict[str, float], torch.Tensor]:
        """One Adam step of encoder + critics; returns metrics and the (pre-step) features."""
        loss, q, y, feature = self._critic_step(batch, step)
        metrics = {
            "critic_loss": loss.item(),
            "q1": q[0].mean().item(),
            "q2": q[1].mean().item(),
            "target_q": y.mean().item(),
        }
        return metrics, feature

    def update_actor(self, feature: torch.Tensor) -> dict[str, float]:
        """One Adam step of the actor; only actor parameters receive gradients."""
        return {"actor_loss": self._actor_step(feature).item()}

    def _critic_step(self, batch: Batch, step: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The Adam step of :meth:`update_critic`; returns what :meth:`critic_loss` returned."""
        noise = self.target_noise(batch, step)
        loss, q, y, feature = (self._critic_loss or self.critic_loss)(batch, noise)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.sum().backward()  # per-seed losses: each seed's parameters get its own gradient
        self.critic_opt.step()
        return loss, q, y, feature

    def _actor_step(self, feature: torch.Tensor) -> torch.Tensor:
        """The Adam step of :meth:`update_actor`; returns the loss (``()`` or ``(N,)``)."""
        self.critic.requires_grad_(False)  # only input gradients through Q (a compiled backward would do all)
        try:
            loss = (self._actor_loss or self.actor_loss)(feature)
            grads = torch.autograd.grad(loss.sum(), self._actor_params)
        finally:
            self.critic.requires_grad_(True)
        for p, g in zip(self._actor_params, grads, strict=True):
            p.grad = g
        self.actor_opt.step()
        return loss

    def update_target(self) -> None:
        soft_update(self._target_params, self._critic_params, self.config.tau)

    def update(self, batch: Batch, step: int) -> dict[str, float]:
        """Critic step, actor step, Polyak step; returns the metrics (the agent never logs)."""
        if self.actor_only:
            raise RuntimeError("this agent was built with actor_only=True and cannot be updated")
        metrics, feature = self.update_critic(batch, step)
        metrics.update(self.update_actor(feature))
        self.update_target()
        metrics["std"] = self.config.std(step)
        if self._critic_loss is not None and self._actor_loss is not None:
            metrics["compile_s"] = (self._critic_loss.seconds or 0.0) + (self._actor_loss.seconds or 0.0)
        return metrics

    # ---------------------------------------------------------------- state
    def actor_state(self) -> dict[str, torch.Tensor]:
        """What a sampler needs to act: encoder and actor weights (CPU copies)."""
        state = {f"encoder.{k}": v for k, v in self.encoder.state_dict().items()}
        state.update({f"actor.{k}": v for k, v in self.actor.state_dict().items()})
        return {k: v.detach().to("cpu", copy=True) for k, v in state.items()}

    def load_actor_state(self, state: dict[str, torch.Tensor]) -> None:
        self.encoder.load_state_dict({k[8:]: v for k, v in state.items() if k.startswith("encoder.")})
        self.actor.load_state_dict({k[6:]: v for k, v in state.items() if k.startswith("actor.")})

    def state_dict(self) -> dict:
        """Networks, optimisers and the update generator: tensors and plain containers only
        (loads with ``torch.load(weights_only=True)``). The numpy noise RNG state is in
        :meth:`rng_state` (JSON)."""
        if self.actor_only:
            raise RuntimeError("an actor_only agent has no training state")
        return {
            "encoder": self.encoder.state_dict(),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "update_generator": self.update_generator.get_state(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.encoder.load_state_dict(state["encoder"])
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.update_generator.set_state(state["update_generator"])

    def rng_state(self) -> dict:
        """JSON-serialisable state of the exploration noise generator."""
        return self.noise_rng.bit_generator.state

    def set_rng_state(self, state: dict) -> None:
        self.noise_rng.bit_generator.state = state
