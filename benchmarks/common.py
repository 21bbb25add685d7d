"""Small timing helpers shared by the benchmarks: medians over interleaved repeats."""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("MUJOCO_GL", "egl")

OBS_DIM, ACTION_DIM = 39, 4
"""The agent benchmarks' state and action sizes (Metaworld's)."""


def filled_buffer(n: int, seed: int):  # noqa: ANN201 - a ReplayBuffer; imported late (MUJOCO_GL first)
    """A replay buffer of ``n`` random transitions (never done), for timing updates."""
    import numpy as np

    from clipmotion.experiments.replay import ReplayBuffer

    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(n, OBS_DIM, ACTION_DIM)
    buf.add(
        obs=rng.normal(size=(n, OBS_DIM)),
        action=rng.uniform(-1, 1, (n, ACTION_DIM)),
        next_obs=rng.normal(size=(n, OBS_DIM)),
        env_reward=rng.random(n),
        reward=rng.random(n),
        terminated=np.zeros(n, bool),
        truncated=np.zeros(n, bool),
    )
    return buf


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median time of each function, alternating them so that machine noise hits all alike."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def add_update_flags(p: argparse.ArgumentParser, repeats: int, updates: int) -> None:
    """The flags of the agent-update benchmarks: threads, repeats, updates per repeat and the
    agent's shape (batch, hidden width, depth) and replay buffer size."""
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=repeats)
    p.add_argument("--updates", type=int, default=updates)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--depth", type=int, default=2)
    p.add_argument("--buffer", type=int, default=20_000)
