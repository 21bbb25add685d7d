"""The stage gate of a task's image potential: where ψ̂ says each motion has really begun.

Runs :func:`clipmotion.vision.potential.gate_thresholds` (the quantile of ψ̂_k(o') over the pairs where
the state labeller first calls motion k + 1 in each episode) on the training split of the dataset the
potential was trained on — what ``clipmotion train-potential`` now writes into a new potential's
metrics as ``gate`` — for a potential trained before it did. Writes OUT (JSON) with the thresholds of
each quantile asked for.

Usage: PYTHONPATH=src python results/image-gate/calibrate.py TASK POTENTIAL DATA OUT [QUANTILE...]
"""

from __future__ import annotations

import json
import sys

import torch

from clipmotion.files import atomic_write_json
from clipmotion.tasks import load_task
from clipmotion.vision.potential import gate_thresholds, load_potential, read_frames


def main() -> None:
    task_name, checkpoint, data, out, *quantiles = sys.argv[1:]
    torch.set_num_threads(1)
    task = load_task(task_name)
    model, _ = load_potential(checkpoint, task=task)
    frames = read_frames(data, task, "train")  # train_potential's split (val_fraction 0.1, seed 0)
    result = {"task": task.name, "potential": checkpoint, "data": data, "split": "train",
              "gates": [gate_thresholds(model, frames, task, float(q)) for q in (quantiles or ["0.05"])]}  # fmt: skip
    atomic_write_json(out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
