"""The experiment grid: one training run per (task, reward, seed).

Layout of a grid folder ``OUT``::

    OUT/
      grid.json                          the grid's resolved config
      runs/<task>/<reward>/seed<k>/      one run folder per trial (config.json, metrics.csv, …)
      tune/                              Ray Tune's experiment state (--backend ray only)

The embedded backend runs the trials one after another in this process; ``--backend
ray`` runs them as Ray Tune trials with per-trial resources, on a local Ray or, with
``--ray-address`` (or ``$RAY_ADDRESS``), on an existing cluster. Tune's ``storage_path`` is
``OUT/tune`` and each trial writes its run folder under ``OUT/runs``, so on a cluster
``OUT`` must be on a filesystem every node mounts at the same path (a trial on a node that
cannot see it fails with that message). Either way a trial whose
``metrics.csv`` already reaches the grid's sample budget is *finished* and never rerun, a
trial with a checkpoint resumes from it, and a trial whose folder holds metrics but no
checkpoint (e.g. committed results whose checkpoints were left out of git) restarts
from scratch, its old folder kept aside as ``seed<k>.stale-<n>``. An interrupted Ray grid
is restored with ``Tuner.restore`` so that finished trials are not scheduled again.

Image reward models come from ``--models DIR``: ``DIR/<task>/motion-image.safetensors``
and ``DIR/<task>/zsrm.safetensors`` (made by ``clipmotion finetune``). The grid checks
them all before training and lists the trials it cannot run and why.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from clipmotion.experiments.run_dir import MetricsError, RunDir, atomic_write_json, read_metrics
from clipmotion.tasks import load_task

IMAGE_REWARDS = {"motion-image": "motion", "zsrm": "zsrm"}
"""Reward name -> the kind of image-model checkpoint it needs."""


@dataclass(frozen=True)
class Trial:
    task: str
    reward: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.task}/{self.reward}/seed{self.seed}"


@dataclass(frozen=True)
class GridConfig:
    """A (task x reward x seed) grid of training runs."""

    tasks: tuple[str, ...]
    rewards: tuple[str, ...]
    seeds: tuple[int, ...]
    steps: int = 500_000
    """Environment samples per trial."""
    eval_every: int = 50_000
    """Evaluate (and checkpoint) every this many samples."""
    models: str | None = None
    """Folder of image-model checkpoints: ``<models>/<task>/<reward>.safetensors`` (``motion-image`` and
    ``zsrm``)."""
    backend: str = "inprocess"
    """``inprocess`` (trials one after another here) or ``ray`` (Ray Tune trials)."""
    cpus_per_trial: float = 1.0
    """Ray resources per trial (``--backend ray``)."""
    ray_num_cpus: int = 2
    """``num_cpus`` of the local Ray started by the grid (not used with ``ray_address``)."""
    ray_address: str | None = None
    """An existing Ray cluster to run on (``HOST:PORT`` or ``auto``); default: ``$RAY_ADDRESS``,
    else a local Ray started for the grid. Every node must see the grid folder at the same path."""
    train: dict[str, Any] = field(default_factory=dict)
    """Further :class:`~clipmotion.experiments.trainer.TrainConfig` fields for every trial."""

    def __post_init__(self) -> None:
        for name in ("tasks", "rewards", "seeds"):
            if not getattr(self, name):
                raise ValueError(f"grid: {name} must not be empty")
        for task in self.tasks:
            load_task(task)
        from clipmotion.experiments.trainer import TrainConfig

        if self.backend not in ("inprocess", "ray"):
            raise ValueError(f"grid: backend must be inprocess or ray, got {self.backend!r}")
        reserved = {"task", "reward", "seed", "steps", "eval_every", "reward_options"} & set(self.train)
        if reserved:
            raise ValueError(f"grid: {sorted(reserved)} are set per trial by the grid, not through train options")
        TrainConfig.from_dict(self._trial_dict(Trial(self.tasks[0], "default", self.seeds[0])))  # validates

    def _trial_dict(self, trial: Trial, reward_options: dict[str, Any] | None = None) -> dict[str, Any]:
        return {
            **self.train,
            "task": trial.task,
            "reward": trial.reward,
            "seed": trial.seed,
            "steps": self.steps,
            "eval_every": self.eval_every,
            "reward_options": reward_options or {},
        }

    @property
    def trials(self) -> list[Trial]:
        return [Trial(t, r, s) for t in self.tasks for r in self.rewards for s in self.seeds]

    def model_path(self, trial: Trial) -> Path | None:
        if trial.reward not in IMAGE_REWARDS or self.models is None:
            return None
        return Path(self.models) / trial.task / f"{trial.reward}.safetensors"


def run_folder(out: Path, trial: Trial) -> Path:
    return out / "runs" / trial.task / trial.reward / f"seed{trial.seed}"


def evaluated_samples(run: Path) -> int:
    """Samples of the last row of a run's metrics.csv (0 when it has none)."""
    run_dir = RunDir(run)
    rows = read_metrics(run_dir.metrics_path, require=("samples",))
    try:
        return int(rows[-1]["samples"]) if rows else 0
    except ValueError:
        raise MetricsError(
            f"{run_dir.metrics_path}: malformed metrics (no integer 'samples' in its last row)"
        ) from None


def has_checkpoint(run: Path) -> bool:
    """Whether a run folder holds a complete checkpoint to resume from."""
    return RunDir(run).latest_checkpoint() is not None


def trial_state(config: GridConfig, out: Path, trial: Trial) -> str:
    """``finished``, ``resume`` (has a checkpoint), ``stale`` (metrics, no checkpoint) or ``new``."""
    run = run_folder(out, trial)
    if evaluated_samples(run) >= config.steps:
        return "finished"
    if has_checkpoint(run):
        return "resume"
    return "stale" if run.exists() else "new"


def check_models(config: GridConfig) -> dict[Trial, str]:
    """Trials whose image-model checkpoint is missing or unusable, with the reason."""
    problems: dict[Trial, str] = {}
    for trial in config.trials:
        if trial.reward not in IMAGE_REWARDS:
            continue
        path = config.model_path(trial)
        if path is None:
            problems[trial] = f"{trial.reward} needs an image model: pass --models DIR"
            continue
        if not path.is_file():
            problems[trial] = f"no model at {path} (train one with `clipmotion finetune`)"
            continue
        try:
            from clipmotion.vision.checkpoint import check_card, read_card

            check_card(read_card(path), path, load_task(trial.task), IMAGE_REWARDS[trial.reward])
        except ValueError as e:
            problems[trial] = str(e)
    return problems


def _train_one(
    trial_dict: dict[str, Any],
    run: str,
    report: Callable[[dict[str, Any]], None] | None = None,
    progress: bool = False,
) -> str:
    """Run (or resume, or skip) one trial; shared by both backends. Returns its state."""
    from clipmotion.experiments.trainer import TrainConfig, Trainer

    config = TrainConfig.from_dict(trial_dict)
    path = Path(run)
    if evaluated_samples(path) >= config.steps:
        return "finished"
    if has_checkpoint(path):
        trainer, state = Trainer.resume(path), "resumed"
    else:
        if path.exists():
            n = 1
            while path.with_name(f"{path.name}.stale-{n}").exists():
                n += 1
            path.rename(path.with_name(f"{path.name}.stale-{n}"))
        path.parent.mkdir(parents=True, exist_ok=True)
        trainer, state = Trainer.create(config, path), "trained"
    try:
        trainer.train(progress=progress, callback=report)
    finally:
        trainer.close()
    return state


def _tune_trainable(params: dict[str, Any]) -> None:
    from ray import tune

    def report(row: dict[str, Any]) -> None:
        tune.report({k: v for k, v in row.items() if isinstance(v, (int, float))})

    trial = params["trial"]
    run = Path(trial["run"])
    if not run.parents[2].is_dir():  # <out>/runs, made by the driver before any trial starts
        import socket

        raise RuntimeError(
            f"grid folder {run.parents[3]} is not visible on node {socket.gethostname()}: on a Ray cluster, "
            "--out must be on a filesystem every node mounts at the same path"
        )
    _train_one(trial["train"], str(run), report)


@dataclass
class GridResult:
    ran: list[Trial]
    skipped_finished: list[Trial]
    cannot_run: dict[Trial, str]


def run_grid(
    config: GridConfig, out: str | Path, log: Callable[[str], None] = print, progress: bool = True
) -> GridResult:
    """Run every runnable trial of the grid that is not finished yet."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    grid_json = out / "grid.json"
    atomic_write_json(grid_json, asdict(config))
    problems = check_models(config)
    for trial, why in problems.items():
        log(f"grid: cannot run {trial.name}: {why}")
    todo, finished = [], []
    for trial in config.trials:
        if trial in problems:
            continue
        state = trial_state(config, out, trial)
        (finished if state == "finished" else todo).append(trial)
    counts = f"{len(finished)} finished · {len(todo)} to run · {len(problems)} cannot run"
    log(f"grid: {len(config.trials)} trials · {counts}")

    def options(trial: Trial) -> dict[str, Any]:
        path = config.model_path(trial)
        return {"model": str(path.resolve())} if path else {}

    if config.backend == "inprocess":
        for i, trial in enumerate(todo, start=1):
            log(f"grid: [{i}/{len(todo)}] {trial.name} ({trial_state(config, out, trial)})")
            _train_one(config._trial_dict(trial, options(trial)), str(run_folder(out, trial)), progress=progress)
    elif todo:
        _run_tune(config, out, todo, options)
    return GridResult(todo, finished, problems)


def _run_tune(config: GridConfig, out: Path, todo: list[Trial], options: Callable[[Trial], dict]) -> None:
    import ray
    from ray import tune

    (out / "runs").mkdir(parents=True, exist_ok=True)  # what each trial checks it can see
    address = config.ray_address or os.environ.get("RAY_ADDRESS")
    if address:  # an existing cluster brings its own resources: num_cpus must not be passed
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    else:
        ray.init(num_cpus=config.ray_num_cpus, include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    try:
        trainable = tune.with_resources(_tune_trainable, {"cpu": config.cpus_per_trial})
        storage = (out / "tune").resolve()
        name = "grid"
        path = storage / name
        # The experiment state knows which of its trials finished: restore it when the
        # trials still to run all belong to it (an interrupted grid); otherwise (a grid
        # with other trials) start a new experiment.
        wanted = sorted(t.name for t in todo)
        todo_file = storage / "trials.json"
        known = json.loads(todo_file.read_text()) if todo_file.is_file() else []
        if tune.Tuner.can_restore(str(path)) and set(wanted) <= set(known):
            tuner = tune.Tuner.restore(str(path), trainable, resume_unfinished=True, resume_errored=True)
        else:
            if path.exists():
                shutil.rmtree(path)
            storage.mkdir(parents=True, exist_ok=True)
            atomic_write_json(todo_file, wanted)
            space = {
                "trial": tune.grid_search(
                    [
                        {"train": config._trial_dict(t, options(t)), "run": str(run_folder(out, t).resolve())}
                        for t in todo
                    ]
                )
            }
            tuner = tune.Tuner(
                trainable,
                param_space=space,
                run_config=tune.RunConfig(name=name, storage_path=str(storage), verbose=0),
            )
        results = tuner.fit()
        errors = [r.error for r in results if r.error]
        if errors:
            raise RuntimeError(f"grid: {len(errors)} Ray trial(s) failed; first: {errors[0]}")
    finally:
        ray.shutdown()
