"""``ray.init`` for a local Ray or an existing cluster, the one way every Ray user here starts it.

Connecting to a cluster (``address``, else ``$RAY_ADDRESS``) must not pass ``num_cpus``:
Ray refuses it ("When connecting to an existing cluster, num_cpus and num_gpus must not be
provided"), since the cluster brings its own resources. A Ray already initialised in this
process (a Ray Tune trial, a test) is left as it is.
"""

from __future__ import annotations

import os
from typing import Any


def init_ray(num_cpus: int | None, address: str | None = None, **kwargs: Any) -> str | None:
    """Start (or join) Ray once per process; returns the cluster address used (None: local)."""
    import ray

    if ray.is_initialized():
        return None
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address, **kwargs)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, **kwargs)
    return address
