"""Every random stream the package derives from a user's seed, in one place.

A run has one ``seed``; each consumer draws from its own stream so that adding draws to
one never shifts another. The derivations are fixed — they are part of what makes a
seeded run repeatable — so a new stream gets a new function here, never a change to an
existing one.

Any layer may use it: this module imports nothing of the package.
"""

from __future__ import annotations

import numpy as np

EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episodes of a training run with seed ``s`` reset with seeds ``s + 10⁶ + i``:
far from the training workers' streams, and the same at every evaluation."""


def derived_seed(*parts: int) -> int:
    """A 32-bit seed from a tuple of ints (``SeedSequence(parts)``): independent streams for
    ``(seed, worker, role)`` or ``(seed, episode)``."""
    return int(np.random.SeedSequence(list(parts)).generate_state(1)[0])


def derived_rng(*parts: int) -> np.random.Generator:
    """A numpy generator seeded with the ``SeedSequence`` of ``parts``."""
    return np.random.default_rng(np.random.SeedSequence(list(parts)))


def replay_rng(seed: int) -> np.random.Generator:
    """The trainer's replay-sampling generator (``default_rng([seed, 4])``)."""
    return np.random.default_rng([seed, 4])


def eval_seed(seed: int) -> int:
    """The first reset seed of a training run's evaluation episodes."""
    return EVAL_SEED_OFFSET + seed


def epoch_seed(seed: int, epoch: int) -> int:
    """The torch seed of fine-tuning epoch ``epoch``'s sampling order."""
    return seed * 100_003 + epoch
