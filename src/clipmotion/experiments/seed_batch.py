"""Several seeds of one (task, reward) trained in one process, their updates as one batched network.

>>> configs = [TrainConfig(task="button-press-v3", seed=s, steps=100_000) for s in (0, 1, 2)]   # doctest: +SKIP
>>> SeedBatchTrainer.create(configs, ["runs/s0", "runs/s1", "runs/s2"]).train()               # doctest: +SKIP

Every seed is a whole :class:`~clipmotion.experiments.trainer.Trainer` — its own run folder,
sampler and envs, replay buffer and replay RNG, evaluator, metrics and checkpoints, all
exactly as a run of that seed alone — and only the update is shared: the seeds' agents
live in one :class:`~clipmotion.agents.batched.BatchedDDPG`, each round every seed samples
its own batch and one batched update trains all of them. The seeds run in lockstep (the
same samples, episodes and updates at every round), so a run folder written here is the
same as the separate run's up to float rounding, its checkpoints are ordinary single-seed
checkpoints (``clipmotion evaluate``, ``label --policy`` and ``train --resume`` read them),
and a batch resumes when all its seeds' latest checkpoints are at the same sample count.
``wall_s`` in each seed's ``metrics.csv`` is the batch's wall time.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from clipmotion.agents.batched import BatchedDDPG, stack_batches
from clipmotion.experiments.trainer import Callback, Round, TrainConfig, Trainer, progress_bar

SHARED_FIELDS = ("task", "reward", "steps", "episode_steps", "warmup_samples", "eval_every", "workers")
"""Config fields the seeds of a batch must share (they run in lockstep); ``agent`` too."""


class SeedBatchError(ValueError):
    """Runs that cannot be trained as one batch; the message says which field differs."""


def _check_lockstep(trainers: Sequence[Trainer]) -> None:
    first = trainers[0]
    for t in trainers[1:]:
        for name in SHARED_FIELDS:
            if getattr(t.config, name) != getattr(first.config, name):
                raise SeedBatchError(
                    f"seeds of a batch must share {name}: {first.run.path} has {getattr(first.config, name)!r}, "
                    f"{t.run.path} has {getattr(t.config, name)!r}"
                )
        if t.config.agent != first.config.agent:
            raise SeedBatchError(
                f"seeds of a batch must share the agent config: {first.run.path} and {t.run.path} differ"
            )
        if t.samples != first.samples:
            raise SeedBatchError(
                f"seeds of a batch must resume from the same sample count: {first.run.path} is at {first.samples}, "
                f"{t.run.path} at {t.samples}"
            )
    seeds = [t.config.seed for t in trainers]
    if len(set(seeds)) != len(seeds):
        raise SeedBatchError(f"seeds of a batch must differ, got {seeds}")


class SeedBatchTrainer:
    """N :class:`Trainer` s of one (task, reward) whose agents are trained as one :class:`BatchedDDPG`."""

    def __init__(self, trainers: Sequence[Trainer]) -> None:
        if not trainers:
            raise SeedBatchError("a seed batch needs at least one run")
        _check_lockstep(trainers)
        self.trainers = list(trainers)
        self.seeds = [t.config.seed for t in self.trainers]
        self.agent = BatchedDDPG.from_agents([t.agent for t in self.trainers], self.seeds)

    @classmethod
    def create(cls, configs: Sequence[TrainConfig], outs: Sequence[str | Path]) -> SeedBatchTrainer:
        """New runs, one per config (configs that differ only in ``seed``), in ``outs``."""
        return cls([Trainer.create(c, o) for c, o in zip(configs, outs, strict=True)])

    @classmethod
    def resume(cls, paths: Sequence[str | Path], steps: int | None = None) -> SeedBatchTrainer:
        """Continue the runs in ``paths`` from their latest checkpoints (all at the same samples);
        ``steps`` extends them."""
        return cls([Trainer.resume(p, steps=steps) for p in paths])

    @property
    def samples(self) -> int:
        return self.trainers[0].samples

    def train(self, progress: bool = False, callbacks: Sequence[Callback | None] | None = None) -> list[list[dict]]:
        """Run every seed to ``config.steps`` samples; returns each seed's metrics rows."""
        lead = self.trainers[0]
        callbacks = list(callbacks) if callbacks is not None else [None] * len(self.trainers)
        torch.set_num_threads(lead.config.torch_threads)
        bar = progress_bar(lead.config.steps, lead.samples) if progress else None
        start = time.perf_counter() - max(t.wall_s for t in self.trainers)
        try:
            for t, cb in zip(self.trainers, callbacks, strict=True):
                if not t.rows:
                    t._emit(t._evaluate(), cb)
            while lead.samples < lead.config.steps:
                self._round(start, callbacks, bar)
        finally:
            if bar is not None:
                bar.close()
            for t in self.trainers:
                t.writer.flush()
        return [t.rows for t in self.trainers]

    def _round(self, start: float, callbacks: list[Callback | None], bar: Any) -> None:
        lead = self.trainers[0]
        actor_states = [None] * len(self.trainers) if lead.warming_up else self.agent.actor_states()
        collected = [t.collect_round(a) for t, a in zip(self.trainers, actor_states, strict=True)]
        n_updates = lead.updates_due(collected[0][1])
        metrics: list[dict[str, float]] = [{} for _ in self.trainers]
        t1 = time.perf_counter()
        for _ in range(n_updates):
            metrics = self.agent.update(stack_batches([t.sample_batch() for t in self.trainers]), lead.samples)
        t_update = time.perf_counter() - t1
        if lead.evaluation_due:  # each seed is evaluated and checkpointed as the plain agent it is
            for t, single in zip(self.trainers, self.agent.split(), strict=True):
                t.agent = single
        wall = time.perf_counter() - start
        for i, (t, (n_new, _, t_collect)) in enumerate(zip(self.trainers, collected, strict=True)):
            r = Round(n_new, n_updates, t_collect, t_update, metrics[i])
            t.finish_round(r, wall, callbacks[i], bar if i == 0 else None)

    def close(self) -> None:
        for t in self.trainers:
            t.close()


__all__ = ["SHARED_FIELDS", "SeedBatchError", "SeedBatchTrainer"]
