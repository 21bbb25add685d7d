import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

RAY_MODULES = frozenset({"test_data_ray", "test_grid", "test_grid_ray_cluster", "test_seed_batch", "test_train_ray"})
"""Test modules that start Ray: under pytest-xdist they share one worker, one after another. A local
``ray.init()`` joins a cluster that ``ray start`` left running on the machine, so two of them at once
could meet each other's cluster."""

if os.environ.get("PYTEST_XDIST_WORKER"):  # `make test` runs the suite on every core (pytest -n)
    import torch

    torch.set_num_threads(1)  # one worker per core: a torch pool per worker would oversubscribe them


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """With ``--dist loadgroup``: each test module is one group (its module-scoped fixtures are
    built once), the Ray modules together one more."""
    for item in items:
        module = item.path.stem
        item.add_marker(pytest.mark.xdist_group("ray" if module in RAY_MODULES else module))
