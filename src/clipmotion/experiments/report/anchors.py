"""Published success curves (TD-MPC2 and SAC, Metaworld v2) to draw and table ours against."""

from __future__ import annotations

import csv
from collections import defaultdict
from importlib import resources
from pathlib import Path

import numpy as np

ANCHOR_ALGOS = ("tdmpc2", "sac")
ANCHOR_LABEL = {"tdmpc2": "TD-MPC2", "sac": "SAC"}


def anchor_curve(algo: str, task: str, anchors: Path | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """Mean published success over seeds against *environment* steps (agent steps x 2)."""
    base = task.removesuffix("-v3").removesuffix("-v2")
    root = anchors or Path(str(resources.files("clipmotion.experiments") / "anchors"))
    path = root / f"{algo}-{base}.csv"
    if not path.is_file():
        return None
    by_step: dict[int, list[float]] = defaultdict(list)
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            by_step[int(float(row["step"]))].append(float(row["success"]))
    steps = np.array(sorted(by_step))
    return steps * 2, np.array([np.mean(by_step[s]) for s in steps])
