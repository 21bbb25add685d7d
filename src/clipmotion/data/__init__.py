"""Policies, episode rollouts, collection and the image-pair datasets.

The dataset reader lives in :mod:`clipmotion.data.dataset` (``PairDataset``; it imports
torch) and collection in :mod:`clipmotion.data.collect`; they are not imported here.
"""

from clipmotion.data.policies import (
    POLICIES,
    AgentPolicy,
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
    "AgentPolicy",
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
