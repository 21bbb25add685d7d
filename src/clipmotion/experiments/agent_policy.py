"""Trained agents as data-collection policies: ``agent:RUN_DIR[@CHECKPOINT]``.

``data/`` names policies but cannot load an agent (the agent and its run folders are in
higher layers), so this module registers :class:`AgentPolicy` as the loader of
``agent:`` names with :func:`clipmotion.data.policies.register_policy_loader`. Importing
it is enough; ``clipmotion.experiments`` and the CLI import it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from clipmotion.agents import DDPGAgent
from clipmotion.data.policies import AGENT_PREFIX, register_policy_loader
from clipmotion.envs import ACTION_DIM, RenderConfig
from clipmotion.experiments.rewards import build_reward, observes_stage
from clipmotion.experiments.run_dir import RunDir, load_checkpoint, load_refreshed_weights
from clipmotion.rewards import StageTracker, stage_tracker, tracks_stage_from_frames
from clipmotion.tasks import TaskSpec, load_task


class AgentPolicy:
    """A trained DDPG agent, loaded from its training run folder: ``agent:RUN_DIR[@CHECKPOINT]``.

    Loads a checkpoint the way ``experiments.trainer.evaluate_checkpoint`` does (the run's
    ``config.json`` and ``checkpoints/``) and acts deterministically (``eval_mode``).
    ``CHECKPOINT`` is a sample count or a checkpoint folder name (default: the latest), so
    an early checkpoint of a run gives a *half-trained* policy.

    An agent trained on a stage-tracking reward observes the stage: ``motion-progress``'s is
    tracked here from the states; ``motion-image-progress``'s comes from its image model,
    which needs the frames, so such a policy renders (:attr:`render_config`) and acts in
    the env that :meth:`observe` wraps (``data.policies.policy_env``; observations stay raw).
    """

    render_config: RenderConfig | None = None
    """The frames the policy needs the env to render (an image-stage agent's model's), else None."""

    def __init__(self, spec: str | Path, task: TaskSpec) -> None:
        from clipmotion.experiments.trainer import TrainConfig  # the trainer imports torch and the samplers

        text = str(spec)
        run_dir, _, which = text.partition("@")
        self.name = f"{AGENT_PREFIX}{text}"
        self.run_dir = Path(run_dir)
        if not self.run_dir.is_dir():
            raise ValueError(f"agent policies need a training run; no run folder at {self.run_dir}")
        try:
            run = RunDir.open(self.run_dir)
            config = TrainConfig.from_dict(run.read_config())
            self.checkpoint = run.resolve_checkpoint(which or None)
        except ValueError as e:  # NotARunError is a ValueError
            raise ValueError(f"agent policies need a training run; {e}") from e
        if load_task(config.task).name != task.name:
            raise ValueError(f"agent run {self.run_dir} was trained on {config.task}, not on {task.name}")
        agent_state, _ = load_checkpoint(self.checkpoint)
        self._tracker: StageTracker | None = None  # the stage from the states (motion-progress)
        self._image: Any = None  # the stage from the frames (motion-image-progress), fed by observe()
        extra = observes_stage(config.reward, task, config.reward_options)
        if extra:
            model = build_reward(config.reward, task, config.reward_options)
            if tracks_stage_from_frames(model):
                load_refreshed_weights(model, self.checkpoint)  # the weights its sampler scored with
                self._image, self.render_config = model, model.render_config
            else:
                self._tracker = stage_tracker(model)
        self._obs: np.ndarray | None = None  # the last (augmented) observation of this episode
        self._stage: int | None = None  # the image stage of the state the next act() sees
        self._agent = DDPGAgent(task.obs_dim + extra, ACTION_DIM, config.agent, seed=config.seed, actor_only=True)
        self._agent.load_actor_state(
            {
                **{f"encoder.{k}": v for k, v in agent_state["encoder"].items()},
                **{f"actor.{k}": v for k, v in agent_state["actor"].items()},
            }
        )

    def reset(self) -> None:
        """A new episode: the stage starts at 0 again."""
        self._obs = None

    def observe(self, env: gym.Env) -> gym.Env:
        """The env this policy acts in: ``env`` itself, or for an image-stage agent ``env`` with its
        image model scoring each step's frames and feeding the stage to :meth:`act` (the env must
        render :attr:`render_config`'s frames; its observations stay the raw states)."""
        if self._image is None:
            return env
        try:
            rendered = env.get_wrapper_attr("render_config")
        except AttributeError:
            rendered = None
        if rendered != self.render_config:
            raise ValueError(
                f"agent run {self.run_dir} observes the stage its image model tracks from "
                f"{self.render_config.size} px frames of camera {self.render_config.camera!r}; "
                f"this env renders {rendered!r}"
            )
        return _StageFeed(self._image.observe(env), self._image.split, self._see_stage)

    def _see_stage(self, stage: int) -> None:
        """The image stage of the state that the next :meth:`act` is given."""
        self._stage = stage

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._image is not None:
            if self._stage is None:
                raise RuntimeError(
                    f"agent run {self.run_dir} observes its image model's stage: act in the env that "
                    "policy.observe(env) returns (data.policies.policy_env), one act() per reset or step"
                )
            obs, self._stage = self._image.augment(obs, self._stage), None
        elif self._tracker is not None:
            first = self._obs is None
            self._obs = self._tracker.reset(obs) if first else self._tracker.step(self._obs, obs)
            obs = self._obs
        action = self._agent.act(obs, 0, True)
        return np.clip(np.asarray(action, dtype=np.float32).reshape(ACTION_DIM), -1.0, 1.0)


class _StageFeed(gym.Wrapper):
    """Hands the stage of an ``ImageStageObservation`` (the image model's, scored on the frames) to
    ``see_stage`` and returns the raw states (``split`` parts them), so that labels and datasets see states."""

    def __init__(
        self, env: gym.Env, split: Callable[[np.ndarray], tuple[np.ndarray, Any]], see_stage: Callable[[int], None]
    ) -> None:
        super().__init__(env)
        self._split, self._see_stage = split, see_stage
        self.observation_space = env.env.observation_space  # the raw states, under the stage one-hot

    def _raw(self, aug: np.ndarray) -> np.ndarray:
        raw, stage = self._split(aug)
        self._see_stage(int(stage))
        return raw

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        aug, info = self.env.reset(**kwargs)
        return self._raw(aug), info

    def step(self, action: Any) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        aug, reward, terminated, truncated, info = self.env.step(action)
        return self._raw(aug), reward, terminated, truncated, info


register_policy_loader(AGENT_PREFIX, AgentPolicy)
