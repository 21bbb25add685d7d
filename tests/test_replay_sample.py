"""ReplayBuffer.sample gives bit for bit the batches of the original (O(capacity)) n-step code."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from clipmotion.experiments.replay import ReplayBuffer


def reference_sample(buf: ReplayBuffer, batch_size: int, rng: np.random.Generator, n_step: int, discount: float):
    """The n-step sampling as first written (``ended`` ORed over the whole buffer each call)."""
    idx = rng.integers(0, buf.size, batch_size)
    reward, last, steps = buf.reward[idx], idx, np.ones(batch_size, np.int64)
    if n_step > 1:
        reward = reward.astype(np.float64)
        ended = buf.terminated | buf.truncated
        newest = (buf.pos - 1) % buf.capacity
        alive = np.ones(batch_size, bool)
        for k in range(1, n_step):
            alive &= ~ended[last] & (last != newest)
            nxt = (last + 1) % buf.capacity
            reward = reward + np.where(alive, discount**k * buf.reward[nxt], 0.0)
            last = np.where(alive, nxt, last)
            steps += alive
        reward = reward.astype(np.float32)
    return {
        "obs": buf.obs[idx], "action": buf.action[idx], "reward": np.ascontiguousarray(reward),
        "next_obs": buf.next_obs[last], "not_done": 1.0 - buf.terminated[last].astype(np.float32),
        "discount": None if n_step == 1 else (discount**steps).astype(np.float32),
    }  # fmt: skip


def filled_buffer(capacity: int, added: int, seed: int) -> ReplayBuffer:
    """A buffer after ``added`` transitions of random-length episodes (wrapping when added > capacity)."""
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(capacity, 5, 2)
    while added > 0:
        t = int(min(rng.integers(1, 12), added, capacity))
        term = np.zeros(t, bool)
        trunc = np.zeros(t, bool)
        if rng.random() < 0.3:
            term[-1] = True
        else:
            trunc[-1] = rng.random() < 0.8  # some episodes cut off without a flag (the newest, or a sampler's)
        buf.add(
            rng.normal(size=(t, 5)), rng.uniform(-1, 1, (t, 2)), rng.normal(size=(t, 5)), rng.normal(size=t),
            term, trunc, reward=rng.normal(size=t).astype(np.float32),
        )  # fmt: skip
        added -= t
    return buf


@pytest.mark.parametrize("capacity,added", [(50, 30), (50, 50), (50, 173), (7, 40)])
@pytest.mark.parametrize("n_step", [1, 2, 3, 5])
def test_sample_matches_the_original_code_bit_for_bit(capacity: int, added: int, n_step: int) -> None:
    buf = filled_buffer(capacity, added, seed=capacity + added + n_step)
    rng_new, rng_ref = np.random.default_rng(3), np.random.default_rng(3)
    for _ in range(20):
        batch = buf.sample(64, rng_new, n_step=n_step, discount=0.97)
        ref = reference_sample(buf, 64, rng_ref, n_step, 0.97)
        for name, want in ref.items():
            got = getattr(batch, name)
            if want is None:
                assert got is None
                continue
            assert got.dtype == torch.float32
            np.testing.assert_array_equal(got.numpy(), want, err_msg=name)
