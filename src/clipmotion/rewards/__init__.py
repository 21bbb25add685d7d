"""The labeller and the reward models, behind one interface (:class:`RewardModel`)."""

from clipmotion.rewards.base import (
    NO_LABEL,
    RewardModel,
    Transitions,
    known_rewards,
    make_reward,
    option_value,
    register_reward,
)
from clipmotion.rewards.env_reward import EnvReward
from clipmotion.rewards.labeller import LABELLER_VERSION, MotionLabeller, StateMotionReward
from clipmotion.rewards.progress import (
    ProgressReward,
    StageTracker,
    counterfactual_lanes,
    episode_rewards,
    stage_dim,
    stage_tracker,
    tracks_stage_from_frames,
)

__all__ = [
    "LABELLER_VERSION",
    "NO_LABEL",
    "EnvReward",
    "MotionLabeller",
    "ProgressReward",
    "RewardModel",
    "StageTracker",
    "StateMotionReward",
    "Transitions",
    "counterfactual_lanes",
    "known_rewards",
    "make_reward",
    "episode_rewards",
    "option_value",
    "register_reward",
    "stage_dim",
    "stage_tracker",
    "tracks_stage_from_frames",
]
