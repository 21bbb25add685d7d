"""Policies, episode rollouts, collection and the image-pair datasets.

The dataset reader lives in :mod:`clipmotion.data.dataset` (``PairDataset``; it imports
torch) and collection in :mod:`clipmotion.data.collect`; they are not imported here.
"""

from clipmotion.data.policies import (
    POLICIES,
    ExpertPolicy,
    NoiseConfig,
    NoisyExpertPolicy,
    PolicyMix,
    RandomPolicy,
    make_policy,
    resolve_policy_name,
)
from clipmotion.data.rollout import Episode, rollout

__all__ = [
    "POLICIES",
    "Episode",
    "ExpertPolicy",
    "NoiseConfig",
    "NoisyExpertPolicy",
    "PolicyMix",
    "RandomPolicy",
    "make_policy",
    "resolve_policy_name",
    "rollout",
]
