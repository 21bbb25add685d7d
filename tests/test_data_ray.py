"""The Ray backend collects a small dataset end to end, survives a dying worker, equals in-process."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clipmotion.data.collect import CollectConfig, ShardCollector, ShardPlan, collect
from clipmotion.data.dataset import PairDataset, read_manifest, read_shard

CONFIG = CollectConfig(task="drawer-open-v3", samples=80, image_size=32, episode_steps=20, episodes_per_shard=1, seed=3)


class DiesOnceCollector(ShardCollector):
    """Kills its own worker process the first time it is asked for shard 1."""

    marker = ""

    def collect_shard(self, plan: ShardPlan, out: str, on_episode=None):  # noqa: ANN001, ANN201
        import os

        if plan.index == 1 and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            self.episode(plan.first_episode)  # some work, then the process dies mid-shard
            os._exit(1)
        return super().collect_shard(plan, out, on_episode)


@pytest.fixture(scope="module")
def local_ray():  # noqa: ANN201
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"MUJOCO_GL": "egl"}})
    yield ray
    ray.shutdown()


def test_ray_backend_collects_the_same_dataset(local_ray, tmp_path: Path) -> None:  # noqa: ANN001
    """Two actors, one of which dies in shard 1: a fresh actor redoes it; same data as in-process."""
    import sys

    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    DiesOnceCollector.marker = str(tmp_path / "died")
    with pytest.warns(UserWarning, match=r"worker failed on .*shard-00001\.h5 \(try 1\): .*ActorDiedError"):
        result = collect(
            CONFIG, tmp_path / "ray", workers=2, backend="ray", progress=False, collector=DiesOnceCollector
        )
    assert (tmp_path / "died").exists()
    assert (result.transitions, result.episodes, result.shards, result.failed) == (80, 4, 4, [])
    manifest = read_manifest(tmp_path / "ray")
    assert [e.status for e in manifest.shards] == ["complete"] * 4
    collect(CONFIG, tmp_path / "local", progress=False)
    for entry in manifest.shards:
        a, fa = read_shard(tmp_path / "ray" / entry.name, frames=True)
        b, fb = read_shard(tmp_path / "local" / entry.name, frames=True)
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(a.observations, b.observations)
        np.testing.assert_array_equal(a.labels, b.labels)
        assert a.policy == b.policy
    ds = PairDataset(tmp_path / "ray", split="all")
    assert len(ds) == 80 and ds[79].next_frame.shape == (3, 32, 32)
    # the driver resumes with Ray too: nothing left to do
    assert collect(CONFIG, tmp_path / "ray", workers=2, backend="ray", progress=False).collected_shards == 0
