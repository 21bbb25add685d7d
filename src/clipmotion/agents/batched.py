"""N independent DDPG agents (N seeds) trained in one process as one batched network.

Every network gets a leading seed axis: the encoder and actor are ensembles of N members
(``EnsembleLinear`` weights ``(N, in, out)``, one ``baddbmm`` a layer), and the twin critic's
batch axis grows from 2 critics to 2·N (critic-major: member ``c·N + s`` is critic ``c`` of
seed ``s``). A batch carries the seed axis too (``obs`` ``(N, B, obs_dim)``, ``reward``
``(N, B)``…): each seed samples its own batch from its own replay buffer. The DDPG maths is
:class:`~clipmotion.agents.ddpg.DDPGAgent`'s, inherited unchanged: its losses average over
the last (batch) axis and come out per seed, their sum is what is differentiated, and as
no parameter is shared between seeds each seed gets exactly its own gradient. Adam and
the Polyak step are elementwise, so one optimiser over the stacked parameters is N
optimisers. Each seed keeps its own target-smoothing generator and exploration RNG, seeded
as ``DDPGAgent(seed=s)``'s, and starts from ``DDPGAgent(seed=s)``'s weights: N separate
agents given the same batches compute the same updates up to float rounding.

>>> agents = BatchedDDPG(obs_dim=39, action_dim=4, seeds=[0, 1, 2])          # doctest: +SKIP
>>> actions = agents.act(obs, step, eval_mode=False)   # (3, 39) → (3, 4)     # doctest: +SKIP
>>> metrics = agents.update(batch, step)               # one dict per seed     # doctest: +SKIP
>>> per_seed = agents.split()                          # N plain DDPGAgents    # doctest: +SKIP
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from clipmotion.agents.compiling import CompiledOnce
from clipmotion.agents.config import DDPGConfig
from clipmotion.agents.ddpg import Batch, DDPGAgent, _adam
from clipmotion.agents.networks import EnsembleLayerNorm, EnsembleLinear, Layers, TwinCritic, use_fused


def stack_batches(batches: Sequence[Batch]) -> Batch:
    """One :class:`Batch` per seed → one batch with a leading seed axis (``(N, B, …)``; None stays None)."""
    columns = zip(*batches, strict=True)
    return Batch(*(None if col[0] is None else torch.stack(col) for col in columns))


def ensemble_mlp(
    k: int, in_dim: int, hidden_dim: int, depth: int, out_dim: int | None, *, full_precision_input: bool = False
) -> nn.Sequential:
    """:func:`~clipmotion.agents.networks.mlp` for ``k`` members: ``(k, B, in) -> (k, B, out)``."""
    layers: list[nn.Module] = []
    width = in_dim
    for i in range(depth):
        linear = EnsembleLinear(k, width, hidden_dim, full_precision=full_precision_input and i == 0)
        layers += [linear, EnsembleLayerNorm(k, hidden_dim), nn.SiLU()]
        width = hidden_dim
    if out_dim is not None:
        layers.append(EnsembleLinear(k, width, out_dim, full_precision=True))
    return Layers(*layers)


class SeedEncoder(nn.Module):
    """N state encoders ``(N, B, obs_dim) -> (N, B, feature_dim)``; the layers of :class:`Encoder`."""

    def __init__(self, n: int, obs_dim: int, hidden_dim: int, feature_dim: int, depth: int) -> None:
        super().__init__()
        self.net = ensemble_mlp(n, obs_dim, hidden_dim, depth - 1, None, full_precision_input=True)
        width = hidden_dim if depth > 1 else obs_dim
        first = EnsembleLinear(n, width, feature_dim, full_precision=depth == 1)  # raw states: fp32
        self.out = Layers(first, EnsembleLayerNorm(n, feature_dim), nn.SiLU())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.out(self.net(obs))


class SeedActor(nn.Module):
    """N policies ``(N, B, feature_dim) -> (N, B, action_dim)`` in [-1, 1]; the layers of :class:`Actor`."""

    def __init__(self, n: int, feature_dim: int, action_dim: int, hidden_dim: int, depth: int) -> None:
        super().__init__()
        self.net = ensemble_mlp(n, feature_dim, hidden_dim, depth, action_dim)

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(feature))


class SeedTwinCritic(TwinCritic):
    """N twin critics ``(N, B, F), (N, B, A) -> (2, N, B)`` as one :class:`TwinCritic` of 2·N members."""

    def __init__(self, n: int, feature_dim: int, action_dim: int, hidden_dim: int, depth: int) -> None:
        super().__init__(feature_dim, action_dim, hidden_dim, depth, k=2 * n)
        self.n = n

    def forward(self, feature: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([feature, action], dim=-1)  # (N, B, F + A)
        n, b, d = x.shape
        x = x.unsqueeze(0).expand(2, n, b, d).reshape(2 * n, b, d)  # (2N, B, F + A), critic-major
        return self.net(x).view(2, n, b)  # (2, N, B)


def _leaves(module: nn.Module) -> list[nn.Module]:
    kinds = (nn.Linear, nn.LayerNorm, EnsembleLinear, EnsembleLayerNorm)
    return [m for m in module.modules() if isinstance(m, kinds)]


@torch.no_grad()
def _stack_into(batched: nn.Module, singles: Sequence[nn.Module]) -> None:
    """Copy N single networks (``nn.Linear``/``nn.LayerNorm`` or a 2-member twin critic) into ``batched``."""
    columns = [_leaves(m) for m in singles]
    for dst, *srcs in zip(_leaves(batched), *columns, strict=True):
        if isinstance(srcs[0], nn.Linear):  # weight (out, in) → (N, in, out); bias (out,) → (N, 1, out)
            dst.weight.copy_(torch.stack([s.weight.T for s in srcs]))
            dst.bias.copy_(torch.stack([s.bias[None] for s in srcs]))
        elif isinstance(srcs[0], nn.LayerNorm):  # (dim,) → (N, 1, dim)
            dst.weight.copy_(torch.stack([s.weight[None] for s in srcs]))
            dst.bias.copy_(torch.stack([s.bias[None] for s in srcs]))
        else:  # twin critics' (2, …) members → (2, N, …) → (2N, …), critic-major
            dst.weight.copy_(torch.stack([s.weight for s in srcs], dim=1).flatten(0, 1))
            dst.bias.copy_(torch.stack([s.bias for s in srcs], dim=1).flatten(0, 1))


def _moment_copy(module: nn.Module) -> nn.Module:
    return copy.deepcopy(module).requires_grad_(False)


@torch.no_grad()
def _moment_module(module: nn.Module, opt: torch.optim.Optimizer, key: str) -> nn.Module:
    """A copy of ``module`` whose parameters hold Adam's ``key`` moment of each, so that the moments
    can be stacked by :func:`_stack_into` exactly like the weights."""
    out = _moment_copy(module)
    for mine, theirs in zip(out.parameters(), module.parameters(), strict=True):
        mine.copy_(opt.state[theirs][key])
    return out


@torch.no_grad()
def _split_from(batched: nn.Module, singles: Sequence[nn.Module]) -> None:
    """The inverse of :func:`_stack_into`: seed ``i``'s members of ``batched`` into ``singles[i]``."""
    n = len(singles)
    columns = [_leaves(m) for m in singles]
    for src, *dsts in zip(_leaves(batched), *columns, strict=True):
        for i, dst in enumerate(dsts):
            if isinstance(dst, nn.Linear):
                dst.weight.copy_(src.weight[i].T)
                dst.bias.copy_(src.bias[i, 0])
            elif isinstance(dst, nn.LayerNorm):
                dst.weight.copy_(src.weight[i, 0])
                dst.bias.copy_(src.bias[i, 0])
            else:
                dst.weight.copy_(src.weight.unflatten(0, (2, n))[:, i])
                dst.bias.copy_(src.bias.unflatten(0, (2, n))[:, i])


class BatchedDDPG(DDPGAgent):
    """``len(seeds)`` independent DDPG agents behind one ``act``/``update``, with a leading seed axis.

    ``act``: ``(N, obs_dim)`` → ``(N, action_dim)``; ``update``: a :class:`Batch` of ``(N, B, …)``
    tensors → one metrics dict per seed. :meth:`split` gives the N plain agents (weights, target
    networks, Adam moments and RNG states), e.g. to save or evaluate one seed.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        config: DDPGConfig | None = None,
        seeds: Sequence[int] = (0, 1, 2),
        device: str | torch.device = "cpu",
    ) -> None:
        # not DDPGAgent.__init__: the same attributes, built with a seed axis
        if len(seeds) < 1:
            raise ValueError("BatchedDDPG needs at least one seed")
        self.config = cfg = config or DDPGConfig()
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.device = torch.device(device)
        self.actor_only = False
        self.seeds = list(seeds)
        n = len(self.seeds)
        singles = [DDPGAgent(obs_dim, action_dim, cfg, seed=s, device="cpu") for s in self.seeds]
        self.encoder = SeedEncoder(n, obs_dim, cfg.hidden_dim, cfg.feature_dim, cfg.encoder_depth)
        self.actor = SeedActor(n, cfg.feature_dim, action_dim, cfg.hidden_dim, cfg.actor_depth)
        self.critic = SeedTwinCritic(n, cfg.feature_dim, action_dim, cfg.hidden_dim, cfg.critic_depth)
        _stack_into(self.encoder, [a.encoder for a in singles])
        _stack_into(self.actor, [a.actor for a in singles])
        _stack_into(self.critic, [a.critic for a in singles])
        self.encoder, self.actor, self.critic = (m.to(self.device) for m in (self.encoder, self.actor, self.critic))
        for net in (self.encoder, self.actor, self.critic):
            use_fused(net, cfg.fused)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.noise_rngs = [a.noise_rng for a in singles]
        """Exploration noise of :meth:`act`, one generator per seed."""
        self.update_generators = [torch.Generator(device=self.device).manual_seed(s) for s in self.seeds]
        """Target-policy smoothing noise of :meth:`update`, one generator per seed."""
        self.critic_opt = _adam([*self.encoder.parameters(), *self.critic.parameters()], cfg.lr)
        self.actor_opt = _adam(list(self.actor.parameters()), cfg.lr)
        self._actor_params = list(self.actor.parameters())
        self._critic_params = list(self.critic.parameters())
        self._target_params = list(self.critic_target.parameters())
        self._actor_shells: list[DDPGAgent] | None = None
        self._critic_loss: CompiledOnce | None = None
        self._actor_loss: CompiledOnce | None = None
        if cfg.compile:
            self._critic_loss = CompiledOnce(self.critic_loss, "critic_loss")
            self._actor_loss = CompiledOnce(self.actor_loss, "actor_loss")

    @property
    def n(self) -> int:
        return len(self.seeds)

    @classmethod
    def from_agents(cls, agents: Sequence[DDPGAgent], seeds: Sequence[int]) -> BatchedDDPG:
        """The inverse of :meth:`split`: N plain agents (e.g. resumed from their checkpoints) stacked,
        with their target networks, Adam moments and RNG states."""
        first = agents[0]
        if len(agents) != len(seeds):
            raise ValueError(f"{len(agents)} agents for {len(seeds)} seeds")
        batched = cls(first.obs_dim, first.action_dim, first.config, seeds, device=first.device)
        for name in ("encoder", "actor", "critic", "critic_target"):
            _stack_into(getattr(batched, name), [getattr(a, name) for a in agents])
        for i, a in enumerate(agents):
            batched.noise_rngs[i].bit_generator.state = a.noise_rng.bit_generator.state
            batched.update_generators[i].set_state(a.update_generator.get_state())
        for modules, opt_name in ((("encoder", "critic"), "critic_opt"), (("actor",), "actor_opt")):
            opts = [getattr(a, opt_name) for a in agents]
            if any(p not in opt.state for a, opt in zip(agents, opts, strict=True) for n in modules
                   for p in getattr(a, n).parameters()):  # fmt: skip
                continue  # no update yet: Adam has no moments to carry over
            params = [p for n in modules for p in getattr(batched, n).parameters()]
            step = opts[0].state[next(getattr(first, modules[0]).parameters())]["step"]
            state: dict[nn.Parameter, dict[str, torch.Tensor]] = {p: {"step": step.clone()} for p in params}
            for key in ("exp_avg", "exp_avg_sq"):
                moments = []
                for n in modules:  # the moments stacked exactly like the weights they belong to
                    stacked = _moment_copy(getattr(batched, n))
                    _stack_into(
                        stacked, [_moment_module(getattr(a, n), opt, key) for a, opt in zip(agents, opts, strict=True)]
                    )
                    moments += list(stacked.parameters())
                for p, value in zip(params, moments, strict=True):
                    state[p][key] = value.detach().clone()
            getattr(batched, opt_name).state.update(state)
        return batched

    @torch.inference_mode()
    def act(self, obs: np.ndarray, step: int, eval_mode: bool) -> np.ndarray:
        """``(N, obs_dim)`` states, one per seed → ``(N, action_dim)`` float32 actions in [-1, 1]."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device).unsqueeze(1)  # (N, 1, D)
        mu = self.actor(self.encoder(x))[:, 0].cpu().numpy()  # (N, A)
        if eval_mode:
            return mu.astype(np.float32)
        std = self.config.std(step)
        noise = np.stack([rng.normal(0.0, std, size=mu.shape[1:]) for rng in self.noise_rngs])  # (N, A)
        return np.clip(mu + noise, -1.0, 1.0).astype(np.float32)

    def target_noise(self, batch: Batch, step: int) -> torch.Tensor | None:
        """``(N, B, A)`` smoothing noise, seed ``s``'s drawn from its own generator."""
        cfg = self.config
        if cfg.target_noise_clip <= 0:
            return None
        shape = batch.action.shape[1:]  # (B, A)
        noise = torch.stack([torch.randn(shape, generator=g, device=self.device) for g in self.update_generators])
        return (noise * cfg.std(step)).clamp_(-cfg.target_noise_clip, cfg.target_noise_clip)

    def update(self, batch: Batch, step: int) -> list[dict[str, float]]:  # type: ignore[override]
        """Critic, actor and Polyak steps of every seed; one metrics dict per seed."""
        loss, q, y, feature = self._critic_step(batch, step)  # (N,), (2, N, B), (N, B), (N, B, F)
        actor_loss = self._actor_step(feature)  # (N,)
        self.update_target()
        columns = {
            "critic_loss": loss,
            "q1": q[0].mean(dim=-1),
            "q2": q[1].mean(dim=-1),
            "target_q": y.mean(dim=-1),
            "actor_loss": actor_loss,
        }
        values = {k: v.detach().tolist() for k, v in columns.items()}
        std = self.config.std(step)
        return [{**{k: v[i] for k, v in values.items()}, "std": std} for i in range(self.n)]

    def actor_states(self) -> list[dict[str, torch.Tensor]]:
        """Each seed's :meth:`DDPGAgent.actor_state` (encoder and actor weights, CPU copies), e.g. for
        its sampler; cheaper than :meth:`split`, which also copies critics and optimiser state."""
        if self._actor_shells is None:
            self._actor_shells = [
                DDPGAgent(self.obs_dim, self.action_dim, self.config, seed=s, actor_only=True) for s in self.seeds
            ]
        _split_from(self.encoder, [a.encoder for a in self._actor_shells])
        _split_from(self.actor, [a.actor for a in self._actor_shells])
        return [a.actor_state() for a in self._actor_shells]

    def update_critic(self, batch: Batch, step: int) -> tuple[dict[str, float], torch.Tensor]:
        raise NotImplementedError("BatchedDDPG updates through update(), which returns metrics per seed")

    def split(self) -> list[DDPGAgent]:
        """The N seeds as plain :class:`DDPGAgent` s: networks, targets, Adam moments, RNG states."""
        agents = [DDPGAgent(self.obs_dim, self.action_dim, self.config, seed=s, device=self.device) for s in self.seeds]
        _split_from(self.encoder, [a.encoder for a in agents])
        _split_from(self.actor, [a.actor for a in agents])
        _split_from(self.critic, [a.critic for a in agents])
        _split_from(self.critic_target, [a.critic_target for a in agents])
        for i, a in enumerate(agents):
            a.noise_rng.bit_generator.state = self.noise_rngs[i].bit_generator.state
            a.update_generator.set_state(self.update_generators[i].get_state())
            for opt, ours, params in (
                (a.critic_opt, self.critic_opt, [*self.encoder.parameters(), *self.critic.parameters()]),
                (a.actor_opt, self.actor_opt, self._actor_params),
            ):
                singles = [p for group in opt.param_groups for p in group["params"]]
                for single, p in zip(singles, params, strict=True):
                    if p not in ours.state:
                        continue
                    state = ours.state[p]
                    opt.state[single] = {
                        "step": state["step"].clone(),
                        "exp_avg": self._member(p, state["exp_avg"], i, single.shape),
                        "exp_avg_sq": self._member(p, state["exp_avg_sq"], i, single.shape),
                    }
        return agents

    def _member(self, param: nn.Parameter, value: torch.Tensor, i: int, shape: torch.Size) -> torch.Tensor:
        """Seed ``i``'s slice of a stacked tensor shaped like ``param``, reshaped to the single agent's ``shape``."""
        if param.shape[0] == 2 * self.n:  # twin critic, critic-major
            out = value.unflatten(0, (2, self.n))[:, i]
        else:
            out = value[i]
            if len(shape) == 2 and out.shape[-1] == shape[0] and out.shape[0] == shape[1]:  # nn.Linear weight
                out = out.T
        return out.reshape(shape).clone()

    # a batched agent is saved and evaluated seed by seed, through split()
    def actor_state(self) -> dict[str, torch.Tensor]:
        raise NotImplementedError("use BatchedDDPG.split()[i].actor_state()")

    def state_dict(self) -> dict:
        raise NotImplementedError("use BatchedDDPG.split()[i].state_dict()")

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError("build the seeds' DDPGAgents and stack them instead")

    def rng_state(self) -> dict:
        raise NotImplementedError("use BatchedDDPG.split()[i].rng_state()")
