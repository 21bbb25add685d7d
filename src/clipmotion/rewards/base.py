"""The one reward interface every reward model implements, and its registry.

A reward model labels a batch of transitions and turns labels into rewards:

>>> model = make_reward("motion-state", load_task("pick-place-v3"))   # doctest: +SKIP
>>> model.labels(batch), model.rewards(batch)                         # doctest: +SKIP

The gymnasium wrapper, the dataset labeller, the trainer and the report all go through
:class:`RewardModel`, so a new reward model only has to register a factory.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from clipmotion.tasks import TaskSpec


class Transitions(NamedTuple):
    """A batch of transitions ``(s, s')``, with images when a model needs them."""

    obs: np.ndarray
    """``(B, D)`` float: state ``s`` before the action."""
    next_obs: np.ndarray
    """``(B, D)`` float: state ``s'`` after it."""
    env_reward: np.ndarray | None = None
    """``(B,)`` float: the environment's own reward for the step."""
    frames: np.ndarray | None = None
    """``(B, H, W, 3)`` uint8: camera image of ``s``."""
    next_frames: np.ndarray | None = None
    """``(B, H, W, 3)`` uint8: camera image of ``s'``."""

    @property
    def size(self) -> int:
        """Number of transitions ``B`` (``len()`` of a NamedTuple counts its fields)."""
        return int(np.shape(self.obs)[0])


NO_LABEL = -1
"""Label of reward models that do not label motions (the environment's reward)."""


@runtime_checkable
class RewardModel(Protocol):
    """Labels and rewards for batches of transitions."""

    name: str
    task: TaskSpec
    needs_frames: bool

    def labels(self, batch: Transitions) -> np.ndarray:
        """``(B,)`` int: motion index 1..n, 0 for an unwanted motion, or ``NO_LABEL``."""
        ...

    def rewards(self, batch: Transitions) -> np.ndarray:
        """``(B,)`` float32 rewards."""
        ...


RewardFactory = Callable[..., RewardModel]
_REGISTRY: dict[str, RewardFactory] = {}


def register_reward(name: str, factory: RewardFactory) -> None:
    """Make ``make_reward(name, task, **options)`` call ``factory(task, **options)``."""
    if name in _REGISTRY and _REGISTRY[name] is not factory:
        raise ValueError(f"reward model {name!r} is already registered")
    _REGISTRY[name] = factory


def known_rewards() -> list[str]:
    return sorted(_REGISTRY)


def option_value(text: str) -> Any:
    """A reward option given as text (``--reward-option KEY=VALUE``, or a run's ``config.json``
    written before options were stored typed) as the reward would get it from Python: JSON
    where it reads as JSON (``0.1``, ``500``, ``true``, ``[1, 2]``), else the text itself
    (``model=pp.safetensors``). The one place text becomes option values; the rewards take
    typed options only."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def make_reward(name: str, task: TaskSpec, **options: Any) -> RewardModel:
    """Build a registered reward model for ``task``."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown reward {name!r}; known rewards: {', '.join(known_rewards())}")
    return _REGISTRY[name](task, **options)
