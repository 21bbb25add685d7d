"""Trained agents as data-collection policies: ``agent:RUN_DIR[@CHECKPOINT]``.

``data/`` names policies but cannot load an agent (the agent and its run folders are in
higher layers), so this module registers :class:`AgentPolicy` as the loader of
``agent:`` names with :func:`clipmotion.data.policies.register_policy_loader`. Importing
it is enough; ``clipmotion.experiments`` and the CLI import it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from clipmotion.agents import DDPGAgent
from clipmotion.data.policies import AGENT_PREFIX, register_policy_loader
from clipmotion.envs import ACTION_DIM
from clipmotion.experiments.rewards import observes_stage
from clipmotion.experiments.run_dir import RunDir, load_checkpoint
from clipmotion.rewards import StageTracker
from clipmotion.tasks import TaskSpec, load_task


class AgentPolicy:
    """A trained DDPG agent, loaded from its training run folder: ``agent:RUN_DIR[@CHECKPOINT]``.

    Loads a checkpoint the way ``experiments.trainer.evaluate_checkpoint`` does (the run's
    ``config.json`` and ``checkpoints/``) and acts deterministically (``eval_mode``).
    ``CHECKPOINT`` is a sample count or a checkpoint folder name (default: the latest), so
    an early checkpoint of a run gives a *half-trained* policy.
    """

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
        if config.reward == "motion-image-progress":
            raise ValueError(
                f"agent run {self.run_dir} observes the stage its image model tracks (motion-image-progress), which "
                "an agent policy cannot score from states; evaluate it with `clipmotion evaluate` instead"
            )
        agent_state, _ = load_checkpoint(self.checkpoint)
        # an agent trained on a stage-tracking reward (motion-progress) observes the stage too
        self._tracker = StageTracker(task) if observes_stage(config.reward, task, config.reward_options) else None
        self._obs: np.ndarray | None = None  # the last (augmented) observation of this episode
        obs_dim = self._tracker.obs_dim if self._tracker else task.obs_dim
        self._agent = DDPGAgent(obs_dim, ACTION_DIM, config.agent, seed=config.seed, actor_only=True)
        self._agent.load_actor_state(
            {
                **{f"encoder.{k}": v for k, v in agent_state["encoder"].items()},
                **{f"actor.{k}": v for k, v in agent_state["actor"].items()},
            }
        )

    def reset(self) -> None:
        """A new episode: the stage starts at 0 again."""
        self._obs = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._tracker is not None:
            first = self._obs is None
            self._obs = self._tracker.reset(obs) if first else self._tracker.step(self._obs, obs)
            obs = self._obs
        action = self._agent.act(obs, 0, True)
        return np.clip(np.asarray(action, dtype=np.float32).reshape(ACTION_DIM), -1.0, 1.0)


register_policy_loader(AGENT_PREFIX, AgentPolicy)
