"""Policies that act in a task: scripted expert, noisy expert, uniform random, trained agent.

Every policy draws its randomness from a ``numpy.random.Generator`` it is given, so the
same seed gives the same actions.

Data collection mixes them (:class:`PolicyMix`, ``expert=0.4,noisy=0.4,random=0.2``): the
paper's fine-tuning data comes from good, half-trained and uniformly random behaviour.
``agent:RUN_DIR`` names a trained agent by its training run folder; the agent and its run
folders live in higher layers, which register the loader
(:func:`register_policy_loader`; :mod:`clipmotion.experiments.agent_policy`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import gymnasium as gym
import numpy as np

from clipmotion.envs import ACTION_DIM, RenderConfig
from clipmotion.tasks import TaskSpec


class Policy(Protocol):
    """Acts on raw states. A policy with memory of the episode (an agent that observes the
    task's stage) also defines ``reset()``, which episode loops call before each episode
    (:func:`start_episode`). A policy that reads more than the state (an agent that observes
    the stage an image model tracks from the frames) also defines ``render_config``, the
    frames the env must render, and ``observe(env)``, the env it acts in, whose observations
    are still the raw states (:func:`policy_env`)."""

    name: str

    def act(self, obs: np.ndarray) -> np.ndarray:
        """``(39,)`` observation -> ``(4,)`` float32 action in [-1, 1]."""
        ...


def start_episode(policy: Policy) -> None:
    """Tell a policy that a new episode begins (a no-op for memoryless policies)."""
    reset = getattr(policy, "reset", None)
    if reset is not None:
        reset()


def policy_render(policy: Policy | None) -> RenderConfig | None:
    """The frames ``policy`` needs the env to render (None for a policy that reads states only)."""
    return getattr(policy, "render_config", None)


def policy_env(policy: Policy, env: gym.Env) -> gym.Env:
    """The env ``policy`` acts in: ``policy.observe(env)`` where it defines one, else ``env``;
    either way its observations are the raw states."""
    observe = getattr(policy, "observe", None)
    return env if observe is None else observe(env)


class ExpertPolicy:
    """Metaworld's scripted expert for the task (``metaworld.policies``)."""

    name = "expert"

    def __init__(self, task: TaskSpec) -> None:
        from metaworld.policies import ENV_POLICY_MAP

        if task.env_name not in ENV_POLICY_MAP:
            raise ValueError(f"Metaworld has no scripted expert for {task.env_name!r}")
        self._policy = ENV_POLICY_MAP[task.env_name]()

    def act(self, obs: np.ndarray) -> np.ndarray:
        import warnings

        # A copy: some scripted policies edit their input in place (door-open-v3 does
        # ``pos_door[0] -= 0.05`` on a view of obs), and the caller may have stored obs.
        obs = np.array(obs, dtype=np.float64)
        with warnings.catch_warnings():  # "Constant(s) may be too high": we clip below
            warnings.simplefilter("ignore", UserWarning)
            action = self._policy.get_action(obs)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


class RandomPolicy:
    """Uniformly random actions in [-1, 1]^4."""

    name = "random"

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, ACTION_DIM).astype(np.float32)


@dataclass(frozen=True)
class NoiseConfig:
    """How the noisy expert perturbs the expert."""

    sigma: float = 0.3
    """Standard deviation of the Gaussian noise added to every expert action."""
    random_prob: float = 0.1
    """Probability that a step takes a uniformly random action instead."""

    def __post_init__(self) -> None:
        if not self.sigma >= 0:
            raise ValueError(f"noise sigma must be >= 0, got {self.sigma}")
        if not 0.0 <= self.random_prob <= 1.0:
            raise ValueError(f"random_prob must be in [0, 1], got {self.random_prob}")


class NoisyExpertPolicy:
    """The expert plus Gaussian noise, and a random action with some probability."""

    name = "noisy"

    def __init__(self, task: TaskSpec, rng: np.random.Generator, noise: NoiseConfig | None = None) -> None:
        self.expert = ExpertPolicy(task)
        self.rng = rng
        self.noise = noise or NoiseConfig()

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self.rng.random() < self.noise.random_prob:
            return self.rng.uniform(-1.0, 1.0, ACTION_DIM).astype(np.float32)
        action = self.expert.act(obs) + self.rng.normal(0.0, self.noise.sigma, ACTION_DIM)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


POLICIES = ("expert", "noisy", "random")
"""The built-in policies; ``agent:RUN_DIR`` (a trained agent) comes on top."""
AGENT_PREFIX = "agent:"


PolicyLoader = Callable[[str, TaskSpec], Policy]
"""Builds a policy from its name's text after the prefix (``RUN_DIR[@CKPT]`` for ``agent:``)."""

_LOADERS: dict[str, PolicyLoader] = {}


def register_policy_loader(prefix: str, loader: PolicyLoader) -> None:
    """Let ``make_policy`` build policies named ``PREFIX...`` with ``loader``.

    This is how a higher layer adds policies that ``data/`` cannot build itself: trained
    agents (``agent:RUN_DIR``) are registered by :mod:`clipmotion.experiments.agent_policy`,
    which every entry point (the CLI, the experiments package) imports.
    """
    _LOADERS[prefix] = loader


def policy_loaders() -> dict[str, PolicyLoader]:
    """The registered loaders by prefix (a copy: hand it to a worker process)."""
    return dict(_LOADERS)


def load_policy(name: str, task: TaskSpec, loaders: Mapping[str, PolicyLoader] | None = None) -> Policy:
    """The policy of a prefixed name (``agent:RUN_DIR``) from ``loaders`` (default: the registered ones)."""
    check_policy_name(name)
    prefix = AGENT_PREFIX
    loader = (_LOADERS if loaders is None else loaders).get(prefix)
    if loader is None:
        raise ValueError(
            f"no loader for {prefix}RUN_DIR policies is registered; import clipmotion.experiments.agent_policy"
        )
    return loader(name[len(prefix) :], task)


def make_policy(name: str, task: TaskSpec, rng: np.random.Generator, noise: NoiseConfig | None = None) -> Policy:
    """One of :data:`POLICIES` by name, or ``agent:RUN_DIR`` (through the registered loader)."""
    check_policy_name(name)
    if name == "expert":
        return ExpertPolicy(task)
    if name == "noisy":
        return NoisyExpertPolicy(task, rng, noise)
    if name == "random":
        return RandomPolicy(rng)
    return load_policy(name, task)


def check_policy_name(name: str) -> str:
    """Validate a policy name without building the policy."""
    if name in POLICIES or (name.startswith(AGENT_PREFIX) and len(name) > len(AGENT_PREFIX)):
        return name
    raise ValueError(f"unknown policy {name!r}; allowed: {', '.join(POLICIES)} or agent:RUN_DIR")


def resolve_policy_name(policy: str) -> str:
    """A command-line policy: a built-in name, ``agent:RUN_DIR[@CKPT]``, or a bare training run
    folder (``RUN_DIR[@CKPT]``, which becomes ``agent:RUN_DIR[@CKPT]``)."""
    if policy in POLICIES or policy.startswith(AGENT_PREFIX):
        return check_policy_name(policy)
    if Path(policy.partition("@")[0]).is_dir():
        return f"{AGENT_PREFIX}{policy}"
    raise ValueError(f"policy {policy!r} is neither {', '.join(POLICIES)} nor a training run folder")


@dataclass(frozen=True)
class PolicyMix:
    """Which policies act in a collection, and in what share of the episodes.

    The default, ``expert=0.4,noisy=0.4,random=0.2``, follows the paper's mix of good,
    half-trained and random behaviour: the expert is the only one that reliably walks
    through every motion of the sequence to the goal (the late labels); the noisy expert
    stands in for a half-trained agent, visiting the same states with off-sequence and
    interrupted motions; uniformly random actions cover the state space and give most of
    the *unwanted* (label 0) transitions. Episodes are assigned to policies by a
    deterministic low-discrepancy sequence, so any prefix of the episodes has close to the
    requested shares.
    """

    weights: tuple[tuple[str, float], ...] = (("expert", 0.4), ("noisy", 0.4), ("random", 0.2))

    def __post_init__(self) -> None:
        if not self.weights:
            raise ValueError("policy mix is empty; give e.g. expert=0.4,noisy=0.4,random=0.2")
        names = [n for n, _ in self.weights]
        if len(set(names)) != len(names):
            raise ValueError(f"policy mix names a policy twice: {names}")
        for name, w in self.weights:
            check_policy_name(name)
            if not (np.isfinite(w) and w >= 0):
                raise ValueError(f"policy mix weight of {name!r} must be a number >= 0, got {w}")
        if sum(w for _, w in self.weights) <= 0:
            raise ValueError("policy mix weights sum to 0")

    @classmethod
    def parse(cls, text: str) -> PolicyMix:
        """``"expert=0.4,noisy=0.4,random=0.2"`` (weights are normalised)."""
        weights = []
        for part in text.split(","):
            name, sep, value = part.strip().rpartition("=")
            if not sep or not name:
                raise ValueError(f"bad policy mix entry {part!r} in {text!r}; expected NAME=WEIGHT, e.g. expert=0.4")
            try:
                weights.append((name.strip(), float(value)))
            except ValueError:
                raise ValueError(f"bad weight {value!r} for policy {name!r} in policy mix {text!r}") from None
        return cls(tuple(weights))

    def __str__(self) -> str:
        return ",".join(f"{n}={w:g}" for n, w in self.weights)

    @property
    def shares(self) -> dict[str, float]:
        total = sum(w for _, w in self.weights)
        return {n: w / total for n, w in self.weights}

    def policy_for(self, episode: int) -> str:
        """The policy of episode ``episode`` (0-based): a golden-ratio sequence over the shares."""
        u = (episode * 0.6180339887498949 + 0.5) % 1.0
        edge = 0.0
        for name, share in self.shares.items():
            edge += share
            if u < edge:
                return name
        return self.weights[-1][0]
