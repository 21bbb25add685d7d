"""Episode collection by N workers: in-process (the embedded default) or Ray actors.

A :class:`Worker` holds one env, an actor-only copy of the agent and its own RNG. Each
round, every worker receives the current actor weights and collects one episode. Both
backends run the same ``Worker`` code, so they give the same episodes for the same seed.

Image reward models (``needs_frames``) are evaluated by the worker right after its
episode, from frames it renders; the frames are dropped and only rewards come back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from clipmotion.agents import DDPGAgent, DDPGConfig
from clipmotion.data.policies import make_policy, start_episode
from clipmotion.envs import make_env
from clipmotion.envs.contacts import use_fast_contacts
from clipmotion.envs.episode import run_episode
from clipmotion.envs.wrappers import observe_stage
from clipmotion.experiments.rewards import build_reward
from clipmotion.ray_cluster import init_ray
from clipmotion.rewards import Transitions
from clipmotion.seeds import derived_seed

BACKENDS = ("inprocess", "ray")
WARMUP_POLICIES = ("random", "noisy", "expert")
"""Who acts during the warm-up: uniform random actions (the paper's), or the task's scripted
expert with noise (:class:`~clipmotion.data.policies.NoisyExpertPolicy`) or without."""


@dataclass(frozen=True)
class WorkerSpec:
    """Everything a worker needs, as plain values (it crosses process boundaries)."""

    task: str
    episode_steps: int
    seed: int
    agent: dict[str, Any]
    reward: str
    reward_options: dict[str, Any] = field(default_factory=dict)
    render: dict[str, Any] | None = None
    """Render settings for image reward models; ``None`` for state rewards."""
    torch_threads: int = 1
    track_stage: bool = False
    """Append the task's stage to the observations (rewards with ``stage_dim > 0``)."""
    warmup_policy: str = "random"
    """Who acts while no actor is given (the warm-up): one of :data:`WARMUP_POLICIES`."""


@dataclass(frozen=True)
class EpisodeData:
    """One collected episode, raw (float32 states as the replay buffer keeps them)."""

    obs: np.ndarray
    """``(T, D)`` states before each action."""
    action: np.ndarray
    """``(T, A)``."""
    next_obs: np.ndarray
    """``(T, D)`` states after each action."""
    env_reward: np.ndarray
    """``(T,)`` Metaworld's reward."""
    terminated: np.ndarray
    """``(T,)`` bool."""
    truncated: np.ndarray
    """``(T,)`` bool."""
    success: np.ndarray
    """``(T,)`` bool ``info["success"]``."""
    reward: np.ndarray | None
    """``(T,)`` rewards of an image reward model, computed from frames; ``None`` otherwise."""
    worker: int

    def __len__(self) -> int:
        return len(self.action)


class Worker:
    """One env and an actor-only agent; collects one episode per :meth:`collect` call."""

    def __init__(self, spec: WorkerSpec, worker_id: int) -> None:
        """Leaves the process's torch threads alone: whoever starts the process sets them
        (:meth:`Trainer.train <clipmotion.experiments.trainer.Trainer.train>` in-process,
        :class:`RayWorker` in a Ray actor)."""
        self.spec, self.worker_id = spec, worker_id
        env = make_env(
            spec.task, episode_steps=spec.episode_steps, render=spec.render, seed=derived_seed(spec.seed, worker_id, 1)
        )
        env = use_fast_contacts(env)  # the same steps, faster
        self.reward_model = None  # an image reward: it scores the episode's frames here
        stage_model = None  # the reward whose stage the agent observes (motion-progress: its tracker)
        if spec.render is not None or spec.track_stage:
            stage_model = build_reward(spec.reward, env.task, spec.reward_options)
            self.reward_model = stage_model if spec.render is not None else None
        self.env = observe_stage(env, stage_model if spec.track_stage else None)
        obs_dim = self.env.observation_space.shape[0]
        action_dim = self.env.action_space.shape[0]
        self.policy = DDPGAgent(
            obs_dim,
            action_dim,
            DDPGConfig.from_dict(spec.agent),
            seed=derived_seed(spec.seed, worker_id, 2),
            actor_only=True,
        )
        self.rng = np.random.default_rng(derived_seed(spec.seed, worker_id, 3))
        self.warmup = None if spec.warmup_policy == "random" else make_policy(spec.warmup_policy, env.task, self.rng)
        """The scripted warm-up policy (it reads raw states, draws its noise from ``rng``); None: uniform."""
        self.raw_dim = env.task.obs_dim
        """Width of the raw state; a tracked stage's one-hot comes after it."""

    def collect(self, actor_state: dict[str, torch.Tensor] | None, step: int) -> EpisodeData:
        """One episode: the warm-up's actions when ``actor_state`` is None (uniform random, or the
        scripted ``warmup_policy``), else π + noise."""
        if actor_state is not None:
            self.policy.load_actor_state(actor_state)
        seed = int(self.rng.integers(2**31))  # drawn before the episode's random actions, from the same rng
        if actor_state is None and self.warmup is not None:
            warmup, raw = self.warmup, self.raw_dim
            start_episode(warmup)

            def act(obs: np.ndarray, _t: int) -> np.ndarray:
                return warmup.act(obs[:raw])
        elif actor_state is None:
            low, high = self.env.action_space.low, self.env.action_space.high

            def act(_obs: np.ndarray, _t: int) -> np.ndarray:
                return self.rng.uniform(low, high).astype(np.float32)
        else:

            def act(obs: np.ndarray, t: int) -> np.ndarray:
                return self.policy.act(obs, step + t, eval_mode=False)

        render_fn = None if self.reward_model is None else self.env.render
        steps = run_episode(self.env, act, seed=seed, render_fn=render_fn)
        states = steps.observations.astype(np.float32)
        env_reward = steps.rewards.astype(np.float32)
        reward = None
        if self.reward_model is not None:
            imgs = np.stack(steps.frames)  # (T+1, H, W, 3)
            batch = Transitions(states[:-1], states[1:], env_reward, imgs[:-1], imgs[1:])
            reward = np.asarray(self.reward_model.rewards(batch), dtype=np.float32)
        return EpisodeData(
            obs=states[:-1],
            action=steps.actions.astype(np.float32),
            next_obs=states[1:],
            env_reward=env_reward,
            terminated=steps.terminated,
            truncated=steps.truncated,
            success=steps.success,
            reward=reward,
            worker=self.worker_id,
        )

    def get_state(self) -> dict[str, Any]:
        """JSON-serialisable RNG states (the env is reset with seeds drawn from ``rng``)."""
        return {"rng": self.rng.bit_generator.state, "noise": self.policy.rng_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.policy.set_rng_state(state["noise"])

    def reward_state(self) -> dict[str, Any] | None:
        """The state of an image reward that refreshes itself (tensors, for ``torch.save``), else None."""
        refresh_state = getattr(self.reward_model, "refresh_state", None)
        return None if refresh_state is None else refresh_state()

    def reward_model_state(self) -> dict[str, torch.Tensor] | None:
        """The weights an image reward that fine-tunes itself scores with now, else None."""
        if not getattr(self.reward_model, "fine_tunes", False):
            return None
        return self.reward_model.model_state()  # type: ignore[union-attr]

    def set_reward_state(self, state: dict[str, Any] | None) -> None:
        refreshes = getattr(self.reward_model, "refresher", None) is not None
        if refreshes != (state is not None):
            mine, theirs = ("a", "no") if refreshes else ("no", "a")
            raise ValueError(f"worker {self.worker_id} has {mine} refreshing reward, the checkpoint {theirs} state")
        if state is not None:
            self.reward_model.load_refresh_state(state)  # type: ignore[union-attr]

    def close(self) -> None:
        self.env.close()


class RayWorker(Worker):
    """A :class:`Worker` as the whole of a Ray actor process: sets that process's torch threads first."""

    def __init__(self, spec: WorkerSpec, worker_id: int) -> None:
        torch.set_num_threads(spec.torch_threads)
        super().__init__(spec, worker_id)


class InProcessSampler:
    """N workers in this process, run one after the other."""

    def __init__(self, spec: WorkerSpec, workers: int) -> None:
        self.workers = [Worker(spec, i) for i in range(workers)]

    def collect(self, actor_state: dict[str, torch.Tensor] | None, step: int) -> list[EpisodeData]:
        episodes = []
        for w in self.workers:
            episodes.append(w.collect(actor_state, step))
            step += len(episodes[-1])
        return episodes

    def get_state(self) -> list[dict[str, Any]]:
        return [w.get_state() for w in self.workers]

    def set_state(self, states: list[dict[str, Any]]) -> None:
        _check_states(states, len(self.workers))
        for w, s in zip(self.workers, states, strict=True):
            w.set_state(s)

    def get_reward_states(self) -> list[dict[str, Any] | None]:
        return [w.reward_state() for w in self.workers]

    def get_reward_model_state(self) -> dict[str, torch.Tensor] | None:
        """Worker 0's :meth:`Worker.reward_model_state`."""
        return self.workers[0].reward_model_state()

    def set_reward_states(self, states: list[dict[str, Any] | None]) -> None:
        _check_states(states, len(self.workers))
        for w, s in zip(self.workers, states, strict=True):
            w.set_reward_state(s)

    def close(self) -> None:
        for w in self.workers:
            w.close()


class RaySampler:
    """N Ray actors, each holding one :class:`Worker`; they collect in parallel."""

    def __init__(self, spec: WorkerSpec, workers: int, num_cpus: int | None = None) -> None:
        import ray

        self._ray = ray
        self._episode_steps = spec.episode_steps
        init_ray(num_cpus, log_to_driver=False)  # joins $RAY_ADDRESS's cluster when set
        total = ray.cluster_resources().get("CPU", 1.0)
        per_actor = min(1.0, total / workers)
        remote = ray.remote(RayWorker).options(num_cpus=per_actor)
        self.actors = [remote.remote(spec, i) for i in range(workers)]
        ray.get([a.get_state.remote() for a in self.actors])  # fail here, not later, if a worker cannot start

    def collect(self, actor_state: dict[str, torch.Tensor] | None, step: int) -> list[EpisodeData]:
        ref = None if actor_state is None else self._ray.put(actor_state)
        steps = self._steps(step)
        return self._ray.get([a.collect.remote(ref, s) for a, s in zip(self.actors, steps, strict=True)])

    def _steps(self, step: int) -> list[int]:
        # the in-process sampler's step counters: worker i starts after i full episodes
        return [step + i * self._episode_steps for i in range(len(self.actors))]

    def get_state(self) -> list[dict[str, Any]]:
        return self._ray.get([a.get_state.remote() for a in self.actors])

    def set_state(self, states: list[dict[str, Any]]) -> None:
        _check_states(states, len(self.actors))
        self._ray.get([a.set_state.remote(s) for a, s in zip(self.actors, states, strict=True)])

    def get_reward_states(self) -> list[dict[str, Any] | None]:
        return self._ray.get([a.reward_state.remote() for a in self.actors])

    def get_reward_model_state(self) -> dict[str, torch.Tensor] | None:
        """Worker 0's :meth:`Worker.reward_model_state`."""
        return self._ray.get(self.actors[0].reward_model_state.remote())

    def set_reward_states(self, states: list[dict[str, Any] | None]) -> None:
        _check_states(states, len(self.actors))
        self._ray.get([a.set_reward_state.remote(s) for a, s in zip(self.actors, states, strict=True)])

    def close(self) -> None:
        for a in self.actors:
            self._ray.kill(a)


def _check_states(states: list[dict[str, Any]], n: int) -> None:
    if len(states) != n:
        raise ValueError(f"the checkpoint has the states of {len(states)} workers, this run has {n}")


def make_sampler(
    backend: str, spec: WorkerSpec, workers: int, num_cpus: int | None = None
) -> InProcessSampler | RaySampler:
    """The sampler of a backend, one of :data:`BACKENDS`."""
    if backend == "inprocess":
        return InProcessSampler(spec, workers)
    if backend == "ray":
        return RaySampler(spec, workers, num_cpus)
    raise ValueError(f"unknown backend {backend!r}; allowed: {', '.join(BACKENDS)}")
