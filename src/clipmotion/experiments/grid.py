"""The experiment grid: one training run per (task, reward, seed).

Layout of a grid folder ``OUT``::

    OUT/
      grid.json                          the resolved config of the last grid run into OUT
      runs/<task>/<reward>/seed<k>/      one run folder per trial (config.json, metrics.csv, …)
      tune/                              Ray Tune's experiment state (--backend ray only)

A folder filled by several ``grid`` runs (a trial or a seed at a time, as ``results/grid-500k``
is) keeps only the last one's ``grid.json``; each trial's own record is its run folder's
``config.json``.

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
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clipmotion.experiments.run_dir import MetricsError, RunDir, atomic_write_json, read_metrics
from clipmotion.ray_cluster import init_ray
from clipmotion.tasks import load_task

if TYPE_CHECKING:
    from clipmotion.experiments.trainer import TrainConfig

IMAGE_REWARDS = {"motion-image": "motion", "zsrm": "zsrm", "motion-image-progress": "motion"}
"""Reward name -> the kind of image-model checkpoint it needs."""
MODEL_FILES = {"motion-image-progress": "motion-image"}
"""Rewards that score with another reward's checkpoint: ``<models>/<task>/<that name>.safetensors``."""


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
    seeds_per_process: int = 1
    """Seeds of one (task, reward) trained together in one process (one Ray trial), their agents
    updated as one batched network (3 seeds: ~1.5× the updates/s of 3 processes on a core, see
    BENCHMARKS.md); each seed keeps its own run folder, envs, replay buffer and RNG streams."""
    train: dict[str, Any] = field(default_factory=dict)
    """Further :class:`~clipmotion.experiments.trainer.TrainConfig` fields for every trial."""

    def __post_init__(self) -> None:
        for name in ("tasks", "rewards", "seeds"):
            if not getattr(self, name):
                raise ValueError(f"grid: {name} must not be empty")
        if not isinstance(self.seeds_per_process, int) or self.seeds_per_process < 1:
            raise ValueError(f"grid: seeds_per_process must be an integer >= 1, got {self.seeds_per_process!r}")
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
        return Path(self.models) / trial.task / f"{MODEL_FILES.get(trial.reward, trial.reward)}.safetensors"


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


def seed_jobs(config: GridConfig, out: Path, todo: list[Trial]) -> list[list[Trial]]:
    """The trials to run, grouped into processes: up to ``seeds_per_process`` seeds of one (task,
    reward) that start alike (all new, or all resuming from checkpoints at the same samples)."""
    groups: dict[tuple, list[Trial]] = {}
    for trial in todo:
        start: tuple = ("new",)
        if trial_state(config, out, trial) == "resume":
            latest = RunDir(run_folder(out, trial)).latest_checkpoint()
            start = ("resume", latest.name if latest else "")
        groups.setdefault((trial.task, trial.reward, *start), []).append(trial)
    k = config.seeds_per_process
    return [trials[i : i + k] for trials in groups.values() for i in range(0, len(trials), k)]


def job_name(job: list[Trial]) -> str:
    first = job[0]
    return first.name if len(job) == 1 else f"{first.task}/{first.reward}/seed{'+'.join(str(t.seed) for t in job)}"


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


def _prepare(path: Path, steps: int) -> str:
    """``finished``, ``resume`` or ``new`` for a trial's run folder; a stale folder (metrics, no
    checkpoint) is moved aside as ``seed<k>.stale-<n>`` first, so that it trains anew."""
    if evaluated_samples(path) >= steps:
        return "finished"
    if has_checkpoint(path):
        return "resume"
    if path.exists():
        n = 1
        while path.with_name(f"{path.name}.stale-{n}").exists():
            n += 1
        path.rename(path.with_name(f"{path.name}.stale-{n}"))
    path.parent.mkdir(parents=True, exist_ok=True)
    return "new"


def _train_one(config: TrainConfig, path: Path, state: str, report: Callable[[dict[str, Any]], None] | None,
               progress: bool) -> str:  # fmt: skip
    """Train one trial whose folder :func:`_prepare` found in ``state`` (``resume`` or ``new``)."""
    from clipmotion.experiments.trainer import Trainer

    # resumed with the grid's budget: a grid rerun with a larger --steps extends its trials
    trainer = Trainer.resume(path, steps=config.steps) if state == "resume" else Trainer.create(config, path)
    try:
        trainer.train(progress=progress, callback=report)
    finally:
        trainer.close()
    return "resumed" if state == "resume" else "trained"


def _train_seeds(
    trial_dicts: list[dict[str, Any]],
    runs: list[str],
    report: Callable[[dict[str, Any]], None] | None = None,
    progress: bool = False,
) -> list[str]:
    """Run (or resume, or skip) the trials of one job, shared by both backends; returns their states.

    Several seeds of one (task, reward) train in this process as one batch (:mod:`.seed_batch`);
    one seed, or seeds that cannot share a batch (some to resume, some new), go one by one."""
    from clipmotion.experiments.seed_batch import SeedBatchTrainer
    from clipmotion.experiments.trainer import TrainConfig

    configs = [TrainConfig.from_dict(d) for d in trial_dicts]
    paths = [Path(r) for r in runs]
    states = [_prepare(p, c.steps) for p, c in zip(paths, configs, strict=True)]
    todo = [i for i, s in enumerate(states) if s != "finished"]
    kinds = {states[i] for i in todo}
    if len(todo) < 2 or len(kinds) > 1:
        return [
            _train_one(configs[i], paths[i], states[i], report, progress) if i in todo else "finished"
            for i in range(len(runs))
        ]
    if kinds == {"resume"}:
        batch = SeedBatchTrainer.resume([paths[i] for i in todo], steps=configs[todo[0]].steps)
    else:
        batch = SeedBatchTrainer.create([configs[i] for i in todo], [paths[i] for i in todo])
    callbacks = [None if report is None else _with_seed(report, configs[i].seed) for i in todo]
    try:
        batch.train(progress=progress, callbacks=callbacks)
    finally:
        batch.close()
    done = "resumed" if kinds == {"resume"} else "trained"
    return [done if i in todo else "finished" for i in range(len(runs))]


def _with_seed(report: Callable[[dict[str, Any]], None], seed: int) -> Callable[[dict[str, Any]], None]:
    return lambda row: report({**row, "seed": seed})


def _tune_trainable(params: dict[str, Any]) -> None:
    from ray import tune

    def report(row: dict[str, Any]) -> None:
        tune.report({k: v for k, v in row.items() if isinstance(v, (int, float))})

    trials = params["trials"] if "trials" in params else [params["trial"]]  # "trial": grids before seed batches
    run = Path(trials[0]["run"])
    if not run.parents[2].is_dir():  # <out>/runs, made by the driver before any trial starts
        import socket

        raise RuntimeError(
            f"grid folder {run.parents[3]} is not visible on node {socket.gethostname()}: on a Ray cluster, "
            "--out must be on a filesystem every node mounts at the same path"
        )
    _train_seeds([t["train"] for t in trials], [t["run"] for t in trials], report)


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

    jobs = seed_jobs(config, out, todo)
    if config.backend == "inprocess":
        for i, job in enumerate(jobs, start=1):
            log(f"grid: [{i}/{len(jobs)}] {job_name(job)} ({trial_state(config, out, job[0])})")
            dicts = [config._trial_dict(t, options(t)) for t in job]
            _train_seeds(dicts, [str(run_folder(out, t)) for t in job], progress=progress)
    elif jobs:
        _run_tune(config, out, jobs, options)
    return GridResult(todo, finished, problems)


def _run_tune(config: GridConfig, out: Path, jobs: list[list[Trial]], options: Callable[[Trial], dict]) -> None:
    import ray
    from ray import tune

    (out / "runs").mkdir(parents=True, exist_ok=True)  # what each trial checks it can see
    init_ray(config.ray_num_cpus, config.ray_address, log_to_driver=False)  # a cluster brings its own CPUs
    try:
        trainable = tune.with_resources(_tune_trainable, {"cpu": config.cpus_per_trial})
        storage = (out / "tune").resolve()
        name = "grid"
        path = storage / name
        # The experiment state knows which of its trials finished: restore it when the
        # trials still to run all belong to it (an interrupted grid); otherwise (a grid
        # with other trials) start a new experiment.
        wanted = sorted(t.name for job in jobs for t in job)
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
                "trials": tune.grid_search(
                    [
                        [
                            {"train": config._trial_dict(t, options(t)), "run": str(run_folder(out, t).resolve())}
                            for t in job
                        ]
                        for job in jobs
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
