"""The training loop: collect episodes, update after each, evaluate, checkpoint, resume.

>>> cfg = TrainConfig(task="button-press-v3", reward="motion-state", steps=100_000)    # doctest: +SKIP
>>> Trainer.create(cfg, "runs/bp-state").train()                                     # doctest: +SKIP
>>> Trainer.resume("runs/bp-state").train()      # after a crash or kill -9           # doctest: +SKIP

One round = each of the N sampler workers collects one episode (``episode_steps``
samples; uniform random actions during the warm-up), the episodes go into the replay
buffer with their rewards from the reward interface, then the agent does
``updates_per_episode`` updates per collected episode. Whenever the sample count reaches
the next multiple of ``eval_every`` (and at 0 and at the end), the agent is evaluated,
the metrics row is written, and a checkpoint is saved. A resumed run continues from the
latest checkpoint: its metrics rows come from the checkpoint, so every evaluation appears
in the CSV exactly once, and all RNG states are restored, so it continues as if it had
never stopped.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from clipmotion.agents import Batch, DDPGAgent, DDPGConfig
from clipmotion.data.policies import ExpertPolicy
from clipmotion.envs import ACTION_DIM, METAWORLD_HORIZON, PAPER_EPISODE_STEPS, RenderConfig
from clipmotion.experiments.evaluation import Evaluator
from clipmotion.experiments.replay import ReplayBuffer
from clipmotion.experiments.rewards import build_reward, observes_stage
from clipmotion.experiments.run_dir import (
    REPLAY,
    REWARD_STATE,
    CheckpointError,
    RunDir,
    load_checkpoint,
    load_refreshed_weights,
    load_reward_state,
    read_checkpoint_file,
)
from clipmotion.experiments.sampling import BACKENDS, WARMUP_POLICIES, EpisodeData, WorkerSpec, make_sampler
from clipmotion.rewards import (
    RewardModel,
    counterfactual_lanes,
    option_value,
    stage_dim,
    stage_tracker,
    tracks_stage_from_frames,
)
from clipmotion.seeds import eval_seed, replay_rng
from clipmotion.tasks import TaskSpec, load_task


def _int(name: str, value: Any, minimum: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


@dataclass(frozen=True)
class TrainConfig:
    """One training run; written resolved into the run folder as ``config.json``."""

    task: str
    """A shipped task name or the path of a .toml spec."""
    reward: str = "motion-state"
    """Training reward: ``default`` (Metaworld's), ``motion-state``, or any registered model."""
    reward_options: dict[str, Any] = field(default_factory=dict)
    """Keyword options for the reward factory (e.g. ``{"model": "ckpt.pt"}``)."""
    steps: int = 500_000
    """Environment samples to collect."""
    seed: int = 0
    """Seeds networks, workers, envs and replay sampling."""
    episode_steps: int = PAPER_EPISODE_STEPS
    """Steps per training episode (the paper: 100 instead of Metaworld's 500)."""
    updates_per_episode: int = 25
    """Gradient updates after each collected episode (once the warm-up is over)."""
    warmup_samples: int = 5_000
    """Samples acted by the warm-up (``warmup_policy``: uniform random actions unless set) before
    the agent acts and updates."""
    warmup_policy: str = "random"
    """Who acts during the warm-up: ``random`` (uniform actions, the paper's), ``noisy`` (the
    task's scripted Metaworld expert with Gaussian and random-action noise) or ``expert``."""
    batch_size: int = 256
    """Transitions per update."""
    buffer_size: int = 0
    """Replay capacity in transitions; 0 = ``steps`` (keep everything)."""
    eval_every: int = 50_000
    """Evaluate (and checkpoint) every this many samples."""
    eval_episodes: int = 10
    """Deterministic episodes per evaluation."""
    eval_horizon: int = METAWORLD_HORIZON
    """Steps per evaluation episode (Metaworld's horizon)."""
    eval_early_steps: int = 100
    """Success is also reported within the first this many steps."""
    backend: str = "inprocess"
    """Sampling backend: ``inprocess`` or ``ray``."""
    workers: int = 1
    """Sampler workers; each collects one episode per round."""
    ray_num_cpus: int = 0
    """CPUs given to ``ray.init``; 0 = ``workers``."""
    render_size: int | None = None
    """Frame size for image reward models (``needs_frames``); None = the size the model
    was trained on (its ``render_config``), else :class:`RenderConfig`'s default (128)."""
    camera: str | None = None
    """Camera for image reward models; None = the model's, else :class:`RenderConfig`'s (corner2)."""
    torch_threads: int = 1
    """``torch.set_num_threads`` of the learner and of each worker."""
    keep_replay: int = 1
    """Checkpoints that keep their replay buffer (older ones keep only networks and state)."""
    counterfactual_stages: bool = False
    """Store every episode once per stage of the reward machine (CRM: lane ``j`` reads each
    stage ``k`` as ``max(j, k)``, :func:`~clipmotion.rewards.counterfactual_lanes`), for a
    reward that tracks a stage (``motion-progress``). With ``buffer_size`` 0 the buffer
    holds ``steps × (n + 1)`` transitions; updates per episode are unchanged."""
    agent: DDPGConfig = field(default_factory=DDPGConfig)
    """The agent's hyper-parameters."""

    def __post_init__(self) -> None:
        if not isinstance(self.task, str) or not self.task:
            raise ValueError(f"task must be a task name or spec path, got {self.task!r}")
        if not isinstance(self.reward, str) or not self.reward:
            raise ValueError(f"reward must be a reward model name, got {self.reward!r}")
        if not isinstance(self.reward_options, dict):
            raise ValueError(f"reward_options must be a dict, got {self.reward_options!r}")
        _int("steps", self.steps, 1)
        _int("seed", self.seed, 0)
        _int("episode_steps", self.episode_steps, 1)
        if self.episode_steps > METAWORLD_HORIZON:
            raise ValueError(f"episode_steps must be <= {METAWORLD_HORIZON}, got {self.episode_steps}")
        _int("updates_per_episode", self.updates_per_episode, 0)
        _int("warmup_samples", self.warmup_samples, 0)
        if self.warmup_policy not in WARMUP_POLICIES:
            raise ValueError(f"unknown warmup_policy {self.warmup_policy!r}; allowed: {', '.join(WARMUP_POLICIES)}")
        _int("batch_size", self.batch_size, 1)
        _int("buffer_size", self.buffer_size, 0)
        _int("eval_every", self.eval_every, 1)
        _int("eval_episodes", self.eval_episodes, 1)
        _int("eval_horizon", self.eval_horizon, 1)
        if self.eval_horizon > METAWORLD_HORIZON:
            raise ValueError(f"eval_horizon must be <= {METAWORLD_HORIZON}, got {self.eval_horizon}")
        _int("eval_early_steps", self.eval_early_steps, 1)
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; allowed: {', '.join(BACKENDS)}")
        _int("workers", self.workers, 1)
        _int("ray_num_cpus", self.ray_num_cpus, 0)
        _int("torch_threads", self.torch_threads, 1)
        _int("keep_replay", self.keep_replay, 1)
        if not isinstance(self.counterfactual_stages, bool):
            raise ValueError(f"counterfactual_stages must be true or false, got {self.counterfactual_stages!r}")
        RenderConfig(self.render_size or RenderConfig.size, self.camera or RenderConfig.camera)  # validates both
        if not isinstance(self.agent, DDPGConfig):
            raise ValueError(f"agent must be a DDPGConfig, got {type(self.agent).__name__}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["agent"] = self.agent.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown TrainConfig field(s) {sorted(unknown)}; known: {', '.join(sorted(known))}")
        data = dict(data)
        data["agent"] = DDPGConfig.from_dict(data.get("agent", {}))
        # runs written before reward options were stored typed hold the command line's text
        # ("grip_gated": "true"): read those values as the command line now does
        options = data.get("reward_options", {})
        if isinstance(options, dict):
            data["reward_options"] = {k: option_value(v) if isinstance(v, str) else v for k, v in options.items()}
        return cls(**data)


REFRESH_LOG = "refresh.csv"
"""An on-policy-refreshed image reward's measurements, one row per refresh (in the run folder)."""
POTENTIAL_REFRESH_LOG = "potential-refresh.csv"
"""With ψ̂ refresh (``potential_refresh_*`` options of ``motion-image-progress``), ψ̂'s measurements."""

METRIC_FIELDS = (
    "samples", "episodes", "updates", "wall_s",
    "success_rate", "success_rate_early", "env_return", "motion_return", "train_return",
)  # fmt: skip
"""Columns of ``metrics.csv``, one row per evaluation."""

Callback = Callable[[dict[str, Any]], None]


def _render_for(model: Any, cfg: TrainConfig) -> dict[str, Any]:
    """The frames an image reward model needs: its own render config unless overridden."""
    trained: RenderConfig | None = getattr(model, "render_config", None)
    base = trained or RenderConfig()
    size, camera = cfg.render_size or base.size, cfg.camera or base.camera
    if trained is not None and (size, camera) != (trained.size, trained.camera):
        raise ValueError(
            f"reward {cfg.reward!r}: its model was trained on {trained.size} px frames of camera "
            f"{trained.camera!r}, but --render-size {size} / --camera {camera!r} were given; leave them unset"
        )
    return {"size": size, "camera": camera}


STATE_KEYS = ("samples", "episodes", "updates", "wall_s", "rows", "last_train_return", "rng", "agent_noise", "workers")
"""The keys of a checkpoint's ``state.json`` that :meth:`Trainer._restore` reads."""


class Round(NamedTuple):
    """What one round of a run did: samples collected, updates made, their seconds, the last update's metrics."""

    samples: int
    updates: int
    collect_s: float
    update_s: float
    metrics: dict[str, float]


def progress_bar(total: int, initial: int) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="sample", dynamic_ncols=True)


class LoadedCheckpoint(NamedTuple):
    """The files of a training checkpoint, read and checked."""

    path: Path
    agent_state: dict
    state: dict[str, Any]
    buffer: ReplayBuffer
    reward_states: dict[int, dict[str, Any]]
    """Worker -> the refresh state of its image reward (``reward-<worker>.pt``); empty for other rewards."""

    @classmethod
    def read(cls, path: Path) -> LoadedCheckpoint:
        """Read ``agent.pt``, ``state.json``, ``replay.npz`` and any ``reward-<worker>.pt``; a damaged
        one is a :class:`CheckpointError`."""
        agent_state, state = load_checkpoint(path, STATE_KEYS)
        buffer = read_checkpoint_file(path / REPLAY, ReplayBuffer.load)
        rewards = {}
        for file in path.glob(REWARD_STATE.format(worker="*")):
            worker = file.stem.removeprefix("reward-")
            if not worker.isdigit():
                continue
            rewards[int(worker)] = read_checkpoint_file(file, load_reward_state)
        return cls(path, agent_state, state, buffer, rewards)


def newest_loadable_checkpoint(run: RunDir) -> LoadedCheckpoint | None:
    """The newest checkpoint of ``run`` whose files all load (a warning names each one skipped).

    ``None`` when the run has no checkpoint; a :class:`CheckpointError` when none loads.
    """
    latest = run.latest_checkpoint()
    candidates = list(dict.fromkeys(([latest] if latest else []) + run.list_checkpoints()[::-1]))
    errors = []
    for path in candidates:
        try:
            return LoadedCheckpoint.read(path)
        except CheckpointError as e:
            errors.append(str(e))
            warnings.warn(f"skipping checkpoint {path.name}: {e}", stacklevel=3)
    if errors:
        raise CheckpointError(f"run {run.path}: no checkpoint can be resumed from: {'; '.join(errors)}")
    return None


def _with_refresh_log(options: dict[str, Any], run: RunDir) -> dict[str, Any]:
    """The reward options the sampler builds its reward with: an image reward that refreshes
    (``refresh_every``) logs its measurements to ``RUN_DIR/refresh.csv``, and one that refreshes ψ̂ too
    (``potential_refresh_*``) ψ̂'s to ``RUN_DIR/potential-refresh.csv``, unless told otherwise."""
    options = dict(options)
    if "refresh_every" in options and "refresh_log" not in options:
        options["refresh_log"] = str(run.path / REFRESH_LOG)
    from clipmotion.vision.potential_refresh import PREFIX

    psi = any(k.startswith(PREFIX) for k in options)
    if psi and "refresh_every" in options and "potential_refresh_log" not in options:
        options["potential_refresh_log"] = str(run.path / POTENTIAL_REFRESH_LOG)
    return options


def _check_reward_state(config: TrainConfig, loaded: LoadedCheckpoint | None) -> None:
    """A checkpoint of a run whose image reward fine-tunes itself must hold that reward's state
    (checkpoints written before it was kept do not); a measure-only reward resumes without it."""
    options = config.reward_options
    if loaded is None or loaded.reward_states or "refresh_every" not in options:
        return
    from clipmotion.vision.refresh import refresh_config

    if refresh_config(options).steps > 0:
        raise CheckpointError(
            f"{loaded.path}: no {REWARD_STATE.format(worker='<worker>')}, the refreshed image reward's state "
            "(a checkpoint written before it was kept), so the run cannot go on with the reward it had; rerun "
            "it from the start"
        )
    warnings.warn(
        f"{loaded.path}: no refresh state (an older checkpoint): the measure-only reward starts a new "
        "measurement window, and its log counts samples from here",
        stacklevel=3,
    )


def _lanes(config: TrainConfig, model: RewardModel, task: TaskSpec) -> int:
    """Copies of each episode the replay buffer stores: 1, or ``n + 1`` with counterfactual stages."""
    if not config.counterfactual_stages:
        return 1
    if stage_dim(model) == 0 or model.needs_frames:
        raise ValueError(
            f"counterfactual_stages needs a reward that tracks the task's stage from states (motion-progress), "
            f"not {config.reward!r}"
        )
    if getattr(stage_tracker(model), "regrasp", False):
        raise ValueError(
            "counterfactual_stages reads every stage k as max(j, k), which a regrasp stage tracker does not "
            "follow (its stage falls back): use one of the two"
        )
    return task.n + 1


def _syncs_stage_model(config: TrainConfig, model: RewardModel) -> bool:
    """Whether the evaluator must take the sampler's fine-tuned weights before each evaluation: an image
    reward that tracks the stage itself (``motion-image-progress``) and fine-tunes itself (``refresh_steps``
    > 0). Only with one worker: each worker would fine-tune a model of its own, on its own episodes."""
    if not (tracks_stage_from_frames(model) and getattr(model, "fine_tunes", False)):
        return False
    if config.workers != 1:
        raise ValueError(
            f"{config.reward} with refresh_steps > 0 fine-tunes the model whose stage the agent observes, in the "
            f"sampler worker; with {config.workers} workers each would fine-tune its own: use workers=1 "
            "(or refresh_steps=0, which only measures)"
        )
    return True


class Trainer:
    """Owns the agent, replay buffer, sampler, evaluator and run folder of one run."""

    def __init__(
        self,
        config: TrainConfig,
        run: RunDir,
        checkpoint: Path | LoadedCheckpoint | None = None,
        reward_model: RewardModel | None = None,
    ) -> None:
        """``reward_model``: the one built from ``config`` already (:meth:`create` has), else built here."""
        self.config = cfg = config
        self.run = run
        self.task = load_task(cfg.task)
        self.reward_model = reward_model or build_reward(cfg.reward, self.task, cfg.reward_options)
        needs_frames = bool(self.reward_model.needs_frames)
        self.syncs_stage_model = _syncs_stage_model(cfg, self.reward_model)
        """The evaluator's stage model takes the sampler's fine-tuned weights before each evaluation."""
        spec = WorkerSpec(
            task=cfg.task,
            episode_steps=cfg.episode_steps,
            seed=cfg.seed,
            agent=cfg.agent.to_dict(),
            reward=cfg.reward,
            reward_options=_with_refresh_log(cfg.reward_options, run),
            render=_render_for(self.reward_model, cfg) if needs_frames else None,
            torch_threads=cfg.torch_threads,
            track_stage=stage_dim(self.reward_model) > 0,
            warmup_policy=cfg.warmup_policy,
        )
        obs_dim, action_dim = self.task.obs_dim + stage_dim(self.reward_model), ACTION_DIM
        self.lanes = _lanes(cfg, self.reward_model, self.task)
        self.agent = DDPGAgent(obs_dim, action_dim, cfg.agent, seed=cfg.seed)
        self.buffer = ReplayBuffer(self.capacity, obs_dim, action_dim, reward_name=cfg.reward)
        self.rng = replay_rng(cfg.seed)
        self.samples = self.episodes = self.updates = 0
        self.wall_s = 0.0
        self.rows: list[dict[str, Any]] = []
        self.last_train_return: float | None = None  # no training episode yet
        self.evaluator = Evaluator(
            self.task, cfg.eval_episodes, cfg.eval_horizon, cfg.eval_early_steps, seed=eval_seed(cfg.seed),
            stage_model=self.reward_model if spec.track_stage else None,
        )  # fmt: skip
        loaded = None
        if checkpoint is not None:  # read and checked before any worker starts
            loaded = checkpoint if isinstance(checkpoint, LoadedCheckpoint) else LoadedCheckpoint.read(checkpoint)
            _check_reward_state(cfg, loaded)
        self.sampler = make_sampler(cfg.backend, spec, cfg.workers, cfg.ray_num_cpus or cfg.workers)
        if loaded is not None:
            self._restore(loaded)
        self.run.write_metrics(self.rows)  # drop rows written after the checkpoint we resume from
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(run.tb_path), purge_step=self.samples if checkpoint else None)

    # ------------------------------------------------------------ construction
    @classmethod
    def create(cls, config: TrainConfig, out: str | Path) -> Trainer:
        """A new run in ``out`` (which must not hold a run yet)."""
        task = load_task(config.task)
        model = build_reward(config.reward, task, config.reward_options)  # fail before
        _lanes(config, model, task)  # creating the folder
        _syncs_stage_model(config, model)
        if config.warmup_policy != "random":
            ExpertPolicy(task)  # a task without a scripted expert: refused here, not by the worker
        if model.needs_frames:
            _render_for(model, config)
        run = RunDir.create(out, config.to_dict())
        return cls(config, run, reward_model=model)

    @classmethod
    def resume(cls, path: str | Path, steps: int | None = None) -> Trainer:
        """Continue the run in ``path`` from its latest checkpoint (``steps`` extends it).

        A checkpoint with a damaged file is skipped, with a warning, for the newest one that loads.
        """
        run = RunDir.open(path)
        config = TrainConfig.from_dict(run.read_config())
        run.remove_partial_checkpoints()
        if steps is not None and steps != config.steps:
            config = TrainConfig.from_dict({**config.to_dict(), "steps": steps})
            from clipmotion.experiments.run_dir import atomic_write_json

            atomic_write_json(run.config_path, config.to_dict())
        return cls(config, run, newest_loadable_checkpoint(run))

    # ------------------------------------------------------------ checkpoints
    def _state(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "episodes": self.episodes,
            "updates": self.updates,
            "wall_s": self.wall_s,
            "rows": self.rows,
            "last_train_return": self.last_train_return,
            "rng": self.rng.bit_generator.state,
            "agent_noise": self.agent.rng_state(),
            "workers": self.sampler.get_state(),
        }

    @property
    def refreshes(self) -> bool:
        """Whether the sampler's image reward measures (and may fine-tune) itself during the run."""
        return "refresh_every" in self.config.reward_options

    def save_checkpoint(self) -> Path:
        return self.run.save_checkpoint(
            self.samples, self.agent.state_dict(), self._state(), self.buffer.save, self.config.keep_replay,
            reward_states=self.sampler.get_reward_states() if self.refreshes else None,
        )  # fmt: skip

    def _restore_reward(self, loaded: LoadedCheckpoint) -> None:
        """The refreshing reward's weights, pool and counters as they were, and its log cut back to them."""
        from clipmotion.vision.refresh import write_log

        if not loaded.reward_states:  # a measure-only reward's older checkpoint (_check_reward_state)
            return
        options = _with_refresh_log(self.config.reward_options, self.run)
        states = [loaded.reward_states.get(i) for i in range(self.config.workers)]
        self.sampler.set_reward_states(states)
        rows = sorted((row for state in states if state for row in state["history"]), key=lambda r: r["samples"])
        write_log(options["refresh_log"], rows)
        psi_states = [state["potential"] for state in states if state and state.get("potential")]
        if psi_states and "potential_refresh_log" in options:
            from clipmotion.vision.potential_refresh import write_potential_log

            psi_rows = sorted((row for state in psi_states for row in state["history"]), key=lambda r: r["samples"])
            write_potential_log(options["potential_refresh_log"], psi_rows)

    def _restore(self, loaded: LoadedCheckpoint) -> None:
        agent_state, state = loaded.agent_state, loaded.state
        self.agent.load_state_dict(agent_state)
        self.agent.set_rng_state(state["agent_noise"])
        self.buffer = loaded.buffer
        if self.buffer.capacity < self.capacity:  # extended (buffer_size 0 keeps every sample)
            self.buffer = self.buffer.resized(self.capacity)
        self.rng.bit_generator.state = state["rng"]
        self.sampler.set_state(state["workers"])
        if self.refreshes:
            self._restore_reward(loaded)
        self.samples, self.episodes, self.updates = state["samples"], state["episodes"], state["updates"]
        self.wall_s = state["wall_s"]
        self.rows = state["rows"]
        self.last_train_return = state["last_train_return"]

    @property
    def capacity(self) -> int:
        """Replay capacity in transitions: ``buffer_size``, else every sample of every lane."""
        cfg = self.config
        return cfg.buffer_size or cfg.steps * self.lanes

    # ------------------------------------------------------------ the loop
    def _add(self, ep: EpisodeData) -> np.ndarray:
        """The episode into the replay buffer (and its counterfactual lanes); its rewards."""
        rewards = self.buffer.add(
            ep.obs, ep.action, ep.next_obs, ep.env_reward, ep.terminated, ep.truncated,
            reward=ep.reward, reward_model=None if ep.reward is not None else self.reward_model,
        )  # fmt: skip
        if self.lanes > 1:
            for obs, next_obs in counterfactual_lanes(self.reward_model, ep.obs, ep.next_obs):
                self.buffer.add(obs, ep.action, next_obs, ep.env_reward, ep.terminated, ep.truncated,
                                reward_model=self.reward_model)  # fmt: skip
        return rewards

    def _evaluate(self) -> dict[str, Any]:
        if self.syncs_stage_model:  # the agent is evaluated on the stage its sampler's model tracks now
            self.reward_model.load_model_state(self.sampler.get_reward_model_state())  # type: ignore[attr-defined]
        result = self.evaluator.run(self.agent, self.samples)
        row = {
            "samples": self.samples, "episodes": self.episodes, "updates": self.updates,
            "wall_s": round(self.wall_s, 2), **result.to_dict(), "train_return": self.last_train_return,
        }  # fmt: skip
        row = {k: row[k] for k in METRIC_FIELDS}
        self.rows.append(row)
        self.run.write_metrics(self.rows)
        w = self.writer
        w.add_scalar("charts/success_rate", result.success_rate, self.samples)
        w.add_scalar("charts/success_rate_early", result.success_rate_early, self.samples)
        w.add_scalar("charts/eval_env_return", result.env_return, self.samples)
        w.add_scalar("charts/eval_motion_return", result.motion_return, self.samples)
        w.flush()
        self.save_checkpoint()
        return row

    def _next_eval(self) -> int:
        return len(self.rows) * self.config.eval_every

    @property
    def evaluation_due(self) -> bool:
        """Whether :meth:`finish_round` will evaluate (and checkpoint) now."""
        return self.samples >= self._next_eval() or self.samples >= self.config.steps

    def train(self, progress: bool = False, callback: Callback | None = None) -> list[dict[str, Any]]:
        """Run until ``config.steps`` samples; returns the metrics rows."""
        cfg = self.config
        torch.set_num_threads(cfg.torch_threads)  # the learner's; set here, at the run's entry, not on construction
        bar = progress_bar(cfg.steps, self.samples) if progress else None
        start = time.perf_counter() - self.wall_s
        try:
            if not self.rows:
                self._emit(self._evaluate(), callback)
            while self.samples < cfg.steps:
                n_new, n_episodes, t_collect = self.collect_round(None if self.warming_up else self.agent.actor_state())
                metrics: dict[str, float] = {}
                t1 = time.perf_counter()
                n_updates = self.updates_due(n_episodes)
                for _ in range(n_updates):
                    metrics = self.agent.update(self.sample_batch(), self.samples)
                round_ = Round(n_new, n_updates, t_collect, time.perf_counter() - t1, metrics)
                self.finish_round(round_, time.perf_counter() - start, callback, bar)
        finally:
            if bar is not None:
                bar.close()
            self.writer.flush()
        return self.rows

    # The steps of one round, in order; a trainer of several seeds (experiments/seed_batch.py)
    # runs them for each of its seeds around one batched update.
    @property
    def warming_up(self) -> bool:
        """Whether the next round still acts uniformly at random (and does not update)."""
        return self.samples < self.config.warmup_samples

    def collect_round(self, actor_state: dict[str, torch.Tensor] | None) -> tuple[int, int, float]:
        """One episode from each sampler worker into the replay buffer (``actor_state`` None: random
        actions); returns (new samples, episodes, seconds spent collecting)."""
        t0 = time.perf_counter()
        episodes = self.sampler.collect(actor_state, self.samples)
        t_collect = time.perf_counter() - t0
        n_new = 0
        for ep in episodes:
            rewards = self._add(ep)
            n_new += len(ep)
            self.episodes += 1
            self.last_train_return = float(rewards.sum())
            at = self.samples + n_new
            self.writer.add_scalar("charts/episode_return", self.last_train_return, at)
            self.writer.add_scalar("charts/episode_env_return", float(ep.env_reward.sum()), at)
            self.writer.add_scalar("charts/episode_success", float(ep.success.any()), at)
        self.samples += n_new
        return n_new, len(episodes), t_collect

    def updates_due(self, n_episodes: int) -> int:
        """Updates after a round of ``n_episodes`` episodes (none until the warm-up is over)."""
        return 0 if self.samples < self.config.warmup_samples else self.config.updates_per_episode * n_episodes

    def sample_batch(self) -> Batch:
        """One training batch from this run's replay buffer and replay RNG."""
        cfg = self.config
        return self.buffer.sample(cfg.batch_size, self.rng, n_step=cfg.agent.n_step, discount=cfg.agent.discount)

    def finish_round(self, r: Round, wall_s: float, callback: Callback | None = None, bar: Any = None) -> None:
        """Count the round's updates, log it, and evaluate + checkpoint when an evaluation is due."""
        self.updates += r.updates
        self.wall_s = wall_s
        for k, v in r.metrics.items():
            self.writer.add_scalar(f"losses/{k}", v, self.samples)
        self.writer.add_scalar("charts/samples_per_s", r.samples / max(r.collect_s, 1e-9), self.samples)
        if r.updates:
            self.writer.add_scalar("charts/updates_per_s", r.updates / max(r.update_s, 1e-9), self.samples)
        if self.evaluation_due:
            self._emit(self._evaluate(), callback)
        if bar is not None:
            bar.update(r.samples)
            last = self.rows[-1]["success_rate"] if self.rows else float("nan")
            bar.set_postfix(
                upd_s=f"{r.updates / max(r.update_s, 1e-9):.0f}" if r.updates else "-",
                updates=self.updates, success=f"{last:.0%}", refresh=False,
            )  # fmt: skip

    def _emit(self, row: dict[str, Any], callback: Callback | None) -> None:
        if callback is not None:
            callback(row)

    def close(self) -> None:
        self.writer.close()
        self.sampler.close()
        self.evaluator.close()


def evaluate_checkpoint(
    run_path: str | Path, checkpoint: str | None = None, episodes: int | None = None
) -> dict[str, Any]:
    """Re-run the evaluation of a run's latest (or a given) checkpoint; returns the result row."""
    run = RunDir.open(run_path)
    cfg = TrainConfig.from_dict(run.read_config())
    path = run.resolve_checkpoint(checkpoint)
    agent_state, state = load_checkpoint(path)
    task = load_task(cfg.task)
    torch.set_num_threads(cfg.torch_threads)
    extra = observes_stage(cfg.reward, task, cfg.reward_options)
    agent = DDPGAgent(task.obs_dim + extra, ACTION_DIM, cfg.agent, seed=cfg.seed)
    agent.load_state_dict(agent_state)
    # the stage an agent observes comes from its reward model's tracker (states) or, for an image reward,
    # from the model itself: load it
    stage_model = build_reward(cfg.reward, task, cfg.reward_options) if extra else None
    if stage_model is not None:
        load_refreshed_weights(stage_model, path)
    evaluator = Evaluator(
        task, episodes or cfg.eval_episodes, cfg.eval_horizon, cfg.eval_early_steps, seed=eval_seed(cfg.seed),
        stage_model=stage_model,
    )  # fmt: skip
    try:
        result = evaluator.run(agent, state["samples"])
    finally:
        evaluator.close()
    return {"checkpoint": path.name, "samples": state["samples"], **result.to_dict()}


__all__ = ["METRIC_FIELDS", "Round", "TrainConfig", "Trainer", "evaluate_checkpoint", "progress_bar"]
