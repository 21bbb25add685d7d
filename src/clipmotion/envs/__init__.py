"""Metaworld env factory, fast rendering and the motion-reward wrapper."""

from clipmotion.envs.factory import ACTION_DIM, METAWORLD_HORIZON, PAPER_EPISODE_STEPS, MetaworldEnv, make_env
from clipmotion.envs.rendering import CAMERAS, DEFAULT_CAMERA, FastRenderer, RenderConfig
from clipmotion.envs.wrappers import MotionReward

__all__ = [
    "ACTION_DIM",
    "CAMERAS",
    "DEFAULT_CAMERA",
    "METAWORLD_HORIZON",
    "PAPER_EPISODE_STEPS",
    "FastRenderer",
    "MetaworldEnv",
    "MotionReward",
    "RenderConfig",
    "make_env",
]
