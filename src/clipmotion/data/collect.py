"""Collect labelled image-pair datasets: mixed policies, rendering, shards, Ray workers.

>>> cfg = CollectConfig(task="pick-place-v3", samples=20_000, image_size=64)   # doctest: +SKIP
>>> collect(cfg, "datasets/pick-place-v3")                                    # in-process  # doctest: +SKIP
>>> collect(cfg, "datasets/pick-place-v3", workers=2, backend="ray")          # doctest: +SKIP

The dataset is a deterministic function of its :class:`CollectConfig`: episode ``j`` has
its own seed (``SeedSequence([seed, j])``) and its policy from the mix
(:meth:`PolicyMix.policy_for`), and shard ``k`` holds episodes
``[k * episodes_per_shard, (k + 1) * episodes_per_shard)``. So it does not matter which
worker collects which shard, or in which order, and an interrupted collection resumes:
rerunning the same command keeps every shard the manifest lists as complete and collects
the rest. A worker that dies loses only the shard it was writing (its temporary file is
removed on the next run).

Episodes are reproducible from their seed alone: Metaworld picks a reset's goal/object
variation with the env's own generator *before* the reset (its ``reset(seed=)`` is
ignored), so each episode reseeds the env (``env.sim.seed``) first. The set of 50
variations is fixed by the env seed, ``seed`` of the config, shared by all workers.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from clipmotion.data.dataset import (
    FORMAT,
    MANIFEST,
    EpisodeRecord,
    Manifest,
    ShardError,
    ShardInfo,
    read_manifest,
    read_shard,
    sha256,
    shard_name,
    spec_text,
    write_shard,
)
from clipmotion.data.policies import (
    AGENT_PREFIX,
    NoiseConfig,
    Policy,
    PolicyLoader,
    PolicyMix,
    load_policy,
    make_policy,
    policy_env,
    policy_loaders,
)
from clipmotion.data.rollout import rollout
from clipmotion.envs import CAMERAS, DEFAULT_CAMERA, PAPER_EPISODE_STEPS, RenderConfig, make_env
from clipmotion.files import atomic_write_json
from clipmotion.ray_cluster import init_ray
from clipmotion.rewards import LABELLER_VERSION, MotionLabeller
from clipmotion.seeds import derived_rng, derived_seed
from clipmotion.tasks import TaskSpec, load_task

BACKENDS = ("inprocess", "ray")
DEFAULT_IMAGE_SIZE = 64
"""Default image side: CPU-friendly to render (~5-10 ms) and to train the CLIP model on."""


@dataclass(frozen=True)
class CollectConfig:
    """Everything that decides a dataset's content (``samples`` only how much of it)."""

    task: str
    """A shipped task name or the path of a .toml spec."""
    samples: int
    """Transitions wanted; rounded up to whole episodes."""
    image_size: int = DEFAULT_IMAGE_SIZE
    """Square camera image side in pixels."""
    camera: str = DEFAULT_CAMERA
    """Metaworld camera name."""
    policy_mix: str = str(PolicyMix())
    """``NAME=WEIGHT,...`` over expert, noisy, random and agent:RUN_DIR."""
    noise_sigma: float = NoiseConfig.sigma
    """Gaussian noise std of the noisy expert."""
    noise_random_prob: float = NoiseConfig.random_prob
    """Probability of a uniformly random action in a noisy-expert step."""
    episode_steps: int = PAPER_EPISODE_STEPS
    """Steps per episode (the paper's 100)."""
    episodes_per_shard: int = 10
    """Episodes per HDF5 shard: the most an interrupted worker loses."""
    seed: int = 0
    """Seed of the env's variation set and of every episode."""

    def __post_init__(self) -> None:
        if not isinstance(self.samples, int) or self.samples < 1:
            raise ValueError(f"samples must be a positive integer, got {self.samples!r}")
        if not isinstance(self.episodes_per_shard, int) or self.episodes_per_shard < 1:
            raise ValueError(f"episodes_per_shard must be a positive integer, got {self.episodes_per_shard!r}")
        if not isinstance(self.episode_steps, int) or not 1 <= self.episode_steps <= 500:
            raise ValueError(f"episode_steps must be an integer in 1..500, got {self.episode_steps!r}")
        RenderConfig(self.image_size, self.camera)  # validates size and camera
        NoiseConfig(self.noise_sigma, self.noise_random_prob)
        PolicyMix.parse(self.policy_mix)

    @property
    def mix(self) -> PolicyMix:
        return PolicyMix.parse(self.policy_mix)

    @property
    def noise(self) -> NoiseConfig:
        return NoiseConfig(self.noise_sigma, self.noise_random_prob)

    @property
    def render(self) -> RenderConfig:
        return RenderConfig(self.image_size, self.camera)

    @property
    def episodes(self) -> int:
        return math.ceil(self.samples / self.episode_steps)

    def identity(self) -> dict[str, Any]:
        """The fields a resumed collection must agree on (all but ``samples``)."""
        d = asdict(self)
        d.pop("samples")
        d["policy_mix"] = str(self.mix)
        return d


def episode_seed(seed: int, episode: int) -> int:
    """The env seed of episode ``episode`` of a dataset with seed ``seed``."""
    return derived_seed(seed, episode)


@dataclass(frozen=True)
class ShardPlan:
    index: int
    first_episode: int
    episodes: int

    @property
    def name(self) -> str:
        return shard_name(self.index)


def plan_shards(config: CollectConfig) -> list[ShardPlan]:
    e, n = config.episodes_per_shard, config.episodes
    return [ShardPlan(k, k * e, min(e, n - k * e)) for k in range(math.ceil(n / e))]


class ShardCollector:
    """One env (with its renderer) collecting shards; in-process or as a Ray actor.

    ``loaders`` build the ``agent:RUN_DIR`` policies of the mix (default: the ones registered
    in this process); a Ray actor is handed the driver's, since its process starts empty.
    """

    def __init__(self, config: CollectConfig, loaders: dict[str, PolicyLoader] | None = None) -> None:
        self.config = config
        self.task: TaskSpec = load_task(config.task)
        self.labeller = MotionLabeller(self.task)
        self.mix = config.mix
        self.env = make_env(self.task, episode_steps=config.episode_steps, render=config.render, seed=config.seed)
        self._loaders = policy_loaders() if loaders is None else loaders
        self._agents: dict[str, Policy] = {}
        self.meta = dataset_meta(config, self.task)

    def _policy(self, name: str, rng: np.random.Generator) -> Policy:
        if name.startswith(AGENT_PREFIX):
            if name not in self._agents:
                self._agents[name] = load_policy(name, self.task, self._loaders)
            return self._agents[name]
        return make_policy(name, self.task, rng, self.config.noise)

    def episode(self, index: int) -> EpisodeRecord:
        """Collect episode ``index`` of the dataset (a function of the config and ``index``)."""
        seed = episode_seed(self.config.seed, index)
        name = self.mix.policy_for(index)
        policy = self._policy(name, derived_rng(self.config.seed, index, 1))
        self.env.sim.seed(seed)  # Metaworld picks the reset's variation with this generator
        ep = rollout(policy_env(policy, self.env), policy, seed=None, render=True)  # raw states either way
        assert ep.frames is not None
        labels = self.labeller.labels(ep.obs, ep.next_obs)
        return EpisodeRecord(
            index, seed, name, ep.frames, ep.observations, ep.actions, ep.env_rewards, ep.success, labels
        )

    def collect_shard(self, plan: ShardPlan, out: str, on_episode: Callable[[int], None] | None = None) -> ShardInfo:
        episodes = []
        for j in range(plan.first_episode, plan.first_episode + plan.episodes):
            episodes.append(self.episode(j))
            if on_episode:
                on_episode(len(episodes[-1].actions))
        return write_shard(Path(out) / plan.name, episodes, self.meta)

    def close(self) -> None:
        self.env.close()


def dataset_meta(config: CollectConfig, task: TaskSpec) -> dict[str, Any]:
    """Root attributes of every shard: what produced the frames and the labels."""
    text = spec_text(task)
    return {
        "task": task.name,
        "env_name": task.env_name,
        "spec_sha256": sha256(text),
        "labeller_version": LABELLER_VERSION,
        "image_size": config.image_size,
        "camera": config.camera,
        "episode_steps": config.episode_steps,
        "seed": config.seed,
    }


class CollectionIncomplete(RuntimeError):
    """Some shards failed; rerunning the same command resumes."""


@dataclass
class CollectResult:
    directory: Path
    transitions: int
    episodes: int
    shards: int
    collected_shards: int
    collected_transitions: int
    seconds: float
    failed: list[str] = field(default_factory=list)


def _new_manifest(config: CollectConfig, task: TaskSpec) -> Manifest:
    from clipmotion import __version__

    text = spec_text(task)
    return Manifest(
        format=FORMAT,
        clipmotion_version=__version__,
        config=config.identity(),
        task=task.name,
        env_name=task.env_name,
        spec_toml=text,
        spec_sha256=sha256(text),
        labeller_version=LABELLER_VERSION,
        label_names=tuple(task.label_name(i) for i in range(task.n + 1)),
        image_size=config.image_size,
        camera=config.camera,
        policy_shares=config.mix.shares,
        requested_samples=config.samples,
    )


def _check_resume(manifest: Manifest, config: CollectConfig, task: TaskSpec, path: Path) -> None:
    old, new = manifest.config, config.identity()
    diff = {k: (old.get(k), v) for k, v in new.items() if old.get(k) != v}
    if diff:
        shown = ", ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in diff.items())
        raise ValueError(f"{path} holds a dataset collected with other settings ({shown}); use another --out")
    for key, now in (("spec_sha256", sha256(spec_text(task))), ("labeller_version", LABELLER_VERSION)):
        if getattr(manifest, key) != now:
            raise ValueError(
                f"{path}: dataset {key} {getattr(manifest, key)!r} differs from the current {now!r}; "
                "its labels would mix two labellers; use another --out"
            )


def _done_shards(out: Path, manifest: Manifest, plans: list[ShardPlan]) -> dict[str, ShardInfo]:
    """Shards already collected that match the plan; adopts whole files the manifest missed."""
    entries = {e.name: e for e in manifest.shards}
    done = {}
    for p in plans:
        path, entry = out / p.name, entries.get(p.name)
        if not path.is_file():
            continue
        if (
            entry
            and entry.status == "complete"
            and entry.bytes == path.stat().st_size
            and entry.episodes == p.episodes
            and entry.first_episode == p.first_episode
        ):
            done[p.name] = entry
            continue
        try:  # renamed into place but the driver stopped before recording it
            data, _ = read_shard(path)
        except ShardError as e:
            warnings.warn(f"{e}; collecting it again", stacklevel=3)
            continue
        if len(data.length) == p.episodes and int(data.episode_index[0]) == p.first_episode:
            done[p.name] = ShardInfo(p.name, p.first_episode, p.episodes, data.transitions, path.stat().st_size)
    return done


def collect(
    config: CollectConfig,
    out: str | Path,
    workers: int = 1,
    backend: Literal["inprocess", "ray"] = "inprocess",
    progress: bool = True,
    collector: type[ShardCollector] | None = None,
) -> CollectResult:
    """Collect (or resume collecting) the dataset of ``config`` into folder ``out``.

    ``collector`` is the class each worker instantiates (default :class:`ShardCollector`);
    a subclass can change how episodes are produced.
    """
    collector_cls = collector or ShardCollector
    _check_backend(config, workers, backend)
    start = time.perf_counter()
    out = Path(out)
    task = load_task(config.task)
    manifest = _open_manifest(out, config, task)
    plans = plan_shards(config)
    done = _done_shards(out, manifest, plans)
    todo = [p for p in plans if p.name not in done]
    entries = {e.name: e for e in manifest.shards}
    entries.update(done)
    for p in todo:
        entries[p.name] = ShardInfo(p.name, p.first_episode, p.episodes, 0, 0, status="pending")
    manifest = replace(manifest, requested_samples=max(config.samples, manifest.requested_samples or 0))

    def save() -> None:
        shards = tuple(sorted(entries.values(), key=lambda e: e.first_episode))
        atomic_write_json(out / MANIFEST, replace(manifest, shards=shards).to_dict())

    def finished(info: ShardInfo) -> None:
        entries[info.name] = info
        save()

    save()
    total = sum(p.episodes for p in plans) * config.episode_steps
    have = sum(e.transitions for e in done.values())
    bar = _bar(total, have, f"collect {task.name}", progress)
    failed: list[str] = []
    try:
        if backend == "inprocess":
            worker = collector_cls(config)
            try:
                for p in todo:
                    finished(worker.collect_shard(p, str(out), on_episode=bar.update))
            finally:
                worker.close()
        else:
            failed = _collect_ray(config, out, todo, workers, finished, bar, collector_cls)
    finally:
        bar.close()
    result = _result(out, entries, plans, todo, failed, time.perf_counter() - start)
    if failed:
        raise CollectionIncomplete(
            f"{len(failed)} shard(s) failed ({', '.join(failed)}); {result.transitions} transitions are complete "
            f"in {out}. Rerun the same command to resume."
        )
    return result


def _check_backend(config: CollectConfig, workers: int, backend: str) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if backend == "inprocess" and workers != 1:
        raise ValueError("the in-process backend runs one worker; use --backend ray for --workers > 1")
    if config.camera not in CAMERAS:
        raise ValueError(f"unknown camera {config.camera!r}")


def _open_manifest(out: Path, config: CollectConfig, task: TaskSpec) -> Manifest:
    """The manifest of the dataset in ``out`` (checked against ``config``), or a new one; removes
    the temporary files of writers that died."""
    out.mkdir(parents=True, exist_ok=True)
    if (out / MANIFEST).exists():
        manifest = read_manifest(out)
        _check_resume(manifest, config, task, out)
    else:
        manifest = _new_manifest(config, task)
    for stale in out.glob(".*.tmp"):  # a dead writer's temporary file
        stale.unlink(missing_ok=True)
    return manifest


def _result(out: Path, entries: dict[str, ShardInfo], plans: list[ShardPlan], todo: list[ShardPlan],
            failed: list[str], seconds: float) -> CollectResult:  # fmt: skip
    planned, collected = {p.name for p in plans}, {p.name for p in todo}
    complete = [e for e in entries.values() if e.status == "complete" and e.name in planned]
    return CollectResult(
        directory=out,
        transitions=sum(e.transitions for e in complete),
        episodes=sum(e.episodes for e in complete),
        shards=len(complete),
        collected_shards=len(todo) - len(failed),
        collected_transitions=sum(e.transitions for e in complete if e.name in collected),
        seconds=seconds,
        failed=failed,
    )


def _bar(total: int, initial: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="tr", disable=not enabled, smoothing=0.1)


def _collect_ray(
    config: CollectConfig,
    out: Path,
    todo: list[ShardPlan],
    workers: int,
    finished: Callable[[ShardInfo], None],
    bar: Any,
    collector_cls: type[ShardCollector],
) -> list[str]:
    """Collect ``todo`` with ``workers`` Ray actors, one env each; returns the failed shards."""
    import ray
    from ray.exceptions import RayActorError, RayTaskError

    gl = os.environ.get("MUJOCO_GL", "egl")
    # $RAY_ADDRESS (clipmotion collect --ray-address): an existing cluster, no num_cpus
    init_ray(workers, log_to_driver=False, runtime_env={"env_vars": {"MUJOCO_GL": gl}})
    remote = ray.remote(num_cpus=1, runtime_env={"env_vars": {"MUJOCO_GL": gl}})(collector_cls)
    loaders = policy_loaders()  # pickled by reference: the actor imports the modules that define them
    queue = list(todo)
    tries: dict[str, int] = {}
    failed: list[str] = []
    actors = [remote.remote(config, loaders) for _ in range(min(workers, len(queue)))]
    running: dict[Any, tuple[Any, ShardPlan]] = {}

    def submit(actor: Any) -> None:
        if queue:
            p = queue.pop(0)
            running[actor.collect_shard.remote(p, str(out))] = (actor, p)

    for a in actors:
        submit(a)
    while running:
        ready, _ = ray.wait(list(running), num_returns=1)
        ref = ready[0]
        actor, p = running.pop(ref)
        try:
            info: ShardInfo = ray.get(ref)
        except (RayActorError, RayTaskError) as e:
            tries[p.name] = tries.get(p.name, 0) + 1
            warnings.warn(
                f"worker failed on {out / p.name} (try {tries[p.name]}): {type(e).__name__}: "
                f"{str(e).splitlines()[0] if str(e) else ''}",
                stacklevel=2,
            )
            if tries[p.name] < 2:
                queue.append(p)
            else:
                failed.append(p.name)
            if isinstance(e, RayActorError):  # the actor is gone: start a fresh one
                actor = remote.remote(config, loaders)
                actors.append(actor)
            submit(actor)
            continue
        finished(info)
        bar.update(info.transitions)
        submit(actor)
    for a in actors:
        ray.kill(a)
    return failed
