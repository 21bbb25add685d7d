"""Build the training reward by name, importing image reward models only when asked for."""

from __future__ import annotations

import importlib
from typing import Any

from clipmotion.rewards import RewardModel, known_rewards, make_reward, stage_dim
from clipmotion.tasks import TaskSpec

VISION_REWARDS = ("motion-image", "zsrm", "motion-image-progress")
"""Reward models that ``clipmotion.vision`` registers when it is imported."""


def ensure_registered(name: str) -> None:
    """Import ``clipmotion.vision`` if ``name`` is one of its rewards and not registered yet."""
    if name in known_rewards() or name not in VISION_REWARDS:
        return
    try:
        importlib.import_module("clipmotion.vision")
    except ModuleNotFoundError as e:
        if e.name != "clipmotion.vision":
            raise
        raise ValueError(
            f"reward {name!r} is an image reward model from clipmotion.vision, which is not available in this "
            "installation; state rewards: " + ", ".join(known_rewards())
        ) from e


def available_rewards() -> list[str]:
    return sorted({*known_rewards(), *VISION_REWARDS})


def build_reward(name: str, task: TaskSpec, options: dict[str, Any] | None = None) -> RewardModel:
    """``make_reward(name, task, **options)``, with the lazy vision import and clear errors."""
    ensure_registered(name)
    if name not in known_rewards():
        raise ValueError(f"unknown reward {name!r}; known rewards: {', '.join(available_rewards())}")
    try:
        return make_reward(name, task, **(options or {}))
    except TypeError as e:  # a factory that does not take one of the options
        raise ValueError(f"reward {name!r} does not accept options {sorted(options or {})}: {e}") from e


def observes_stage(name: str, task: TaskSpec, options: dict[str, Any] | None = None) -> int:
    """Values the reward ``name`` appends to the agent's observation (its stage one-hot; 0 for most)."""
    if name == "motion-image-progress":  # its stage one-hot, without loading its checkpoint
        return task.n + 1
    if name in VISION_REWARDS:  # the other image rewards track no stage; building one would load its checkpoint
        return 0
    return stage_dim(build_reward(name, task, options))
