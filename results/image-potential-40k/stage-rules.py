"""How well the image stage follows the state stage under each ``advance`` rule, offline.

No agent is trained: the motion model labels every pair of a dataset's episodes (with its
``min_confidence``), the stage is tracked from those labels by each rule of
``motion-image-progress`` — ``any`` (the running maximum) and ``next`` (one stage at a time) — and
compared, step by step, with the state labeller's stage (the running maximum of the stored state
labels). Per policy group and overall: the fraction of steps where the image stage equals / is
ahead of / is behind the state stage, and the share of episodes whose image stage reaches the goal
stage although the state stage never does.

Usage: PYTHONPATH=src python results/image-potential-40k/stage-rules.py MODEL DATA_DIR MIN_CONFIDENCE OUT.md
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from clipmotion.rewards import StageTracker
from clipmotion.vision import load_model
from clipmotion.vision.datasets import read_split
from clipmotion.vision.metrics import motion_labels
from clipmotion.vision.progress import advance_stage


def stages(labels: np.ndarray, rule: str) -> np.ndarray:
    out = [0]
    for label in labels:
        out.append(advance_stage(out[-1], int(label), rule))
    return np.asarray(out)


def group(policy: str) -> str:
    if policy.startswith("agent:"):
        return "agents (" + policy.rsplit("/", 3)[-2] + ")"  # the reward the agent was trained on
    return policy.split("(")[0]


def main() -> None:
    model_path, data_dir, min_conf, out = sys.argv[1], Path(sys.argv[2]), float(sys.argv[3]), Path(sys.argv[4])
    torch.set_num_threads(1)
    clf = load_model(model_path, kind="motion")
    pairs = read_split(data_dir, clf.task, "all")
    tau = float(clf.model.temperature.item())
    image = motion_labels(clf.similarities(*pairs.pairs(np.arange(len(pairs)))), tau, min_conf)
    tracker = StageTracker(clf.task)
    n = clf.task.n
    counts: dict[tuple[str, str], np.ndarray] = defaultdict(lambda: np.zeros(5))  # same, ahead, behind, eps, false goal
    for ep in np.unique(pairs.episodes):
        rows = np.flatnonzero(pairs.episodes == ep)
        truth = tracker.stages(pairs.labels[rows])[1:]
        for rule in ("any", "next"):
            k = stages(image[rows], rule)[1:]
            for g in (group(str(pairs.policies[rows[0]])), "all"):
                c = counts[(g, rule)]
                c[:3] += [(k == truth).sum(), (k > truth).sum(), (k < truth).sum()]
                c[3] += 1
                c[4] += bool((k == n).any() and not (truth == n).any())
    lines = [
        "# The image stage against the state stage, offline (`results/image-potential-40k/stage-rules.py`)",
        "",
        f"Model `{model_path}` ({clf.card.pretrained.describe()}), min_confidence {min_conf}, on every pair of "
        f"`{data_dir}` ({len(pairs)} pairs). Per step: the image stage (from the model's labels, by each rule) "
        "equals / is ahead of / is behind the state labeller's stage; *false goal*: episodes whose image stage "
        "reaches the goal stage although the state stage never does.",
        "",
        "| policies | episodes | `advance=any` (running max): same / ahead / behind | false goal | "
        "`advance=next`: same / ahead / behind | false goal |",
        "|---|---|---|---|---|---|",
    ]
    for g in sorted({g for g, _ in counts}, key=lambda g: (g == "all", g)):
        cells = []
        for rule in ("any", "next"):
            c = counts[(g, rule)]
            steps = c[:3].sum()
            cells.append(f"{c[0] / steps:.2f} / {c[1] / steps:.2f} / {c[2] / steps:.2f} | {int(c[4])} of {int(c[3])}")
        lines.append(f"| {g} | {int(counts[(g, 'any')][3])} | " + " | ".join(cells) + " |")
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
