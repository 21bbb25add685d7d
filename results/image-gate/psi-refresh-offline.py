"""psi-hat's on-policy refresh, replayed offline: tuned on one set of agents' episodes, scored on another's.

The datasets are those of `psi-on-agents.py` (`clipmotion collect --policy-mix agent:...`, 4000 transitions
each; their headers are committed as psi-on-agents-data-A.txt / -B.txt). Each setting starts from the
potential CKPT, and three times in a row hands all of A's pairs to a `PotentialRefresher` (as the reward does
with one window) and refreshes: the row is A's window measured before that tuning, and B (agents it never
saw) after it.

    PYTHONPATH=src python results/image-gate/psi-refresh-offline.py OUT.md TASK CKPT DATA_A DATA_B
"""

from __future__ import annotations

import sys

import torch

from clipmotion.tasks import load_task
from clipmotion.vision.potential import card_targets, load_potential, potential_metrics, read_frames
from clipmotion.vision.potential_refresh import PotentialRefreshConfig, PotentialRefresher

SETTINGS = ((100, 1e-4, None), (100, 1e-4, 0.0), (300, 1e-4, None))
"""(steps, lr, pair weight; None: the potential's own) of each replayed refresh."""


def _cells(m: dict) -> str:
    return f"{m['mae']:.3f} | {m['r2']:.2f} | {m['within']['corr']:.3f} | {m['within']['mae']:.4f}"


def main(out: str, task_name: str, ckpt: str, data_a: str, data_b: str) -> None:
    torch.set_num_threads(1)
    task = load_task(task_name)
    a, b = read_frames(data_a, task, "all"), read_frames(data_b, task, "all")
    t = a.pairs()
    lines = [
        f"# psi-hat refreshed offline on {task_name}: tuned on agents A, scored on agents B",
        "",
        f"`PYTHONPATH=src python results/image-gate/psi-refresh-offline.py {out} {task_name} {ckpt} {data_a} {data_b}`",
        "",
        f"A: {data_a} ({len(a)} frames), B: {data_b} ({len(b)} frames); both RANDOMLY INITIALISED models' agents,",
        "and psi-hat too was trained from scratch here. Each refresh hands all of A's pairs to the refresher and",
        "tunes (`vision/potential_refresh.py`); *A before*: the window measured before that tuning (from the 2nd",
        "refresh on, A has been tuned on already); *B after*: agents it never saw, after the tuning. *within*: the",
        "pairs that stay in their stage, psi-hat's step against the states' (the within-stage reward).",
        "",
        "| steps | lr | pair weight | refresh | A before: psi mae / within corr "
        "| B: psi mae | B: R² | B: within corr | B: within mae |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for steps, lr, weight in SETTINGS:
        model, card = load_potential(ckpt, task)
        weight = float(card.training["config"].get("pair_weight", 0.0)) if weight is None else weight
        lines.append(f"| {steps} | {lr:g} | {weight:g} | before | — | {_cells(potential_metrics(model, b, task))} |")
        config = PotentialRefreshConfig(every=10**9, steps=steps, lr=lr)
        refresher = PotentialRefresher(model, task, config, card_targets(card), weight)
        for rep in range(3):
            refresher.observe(a.states[t], a.states[t + 1], a.frames[t], a.frames[t + 1], a.stages[t], a.stages[t + 1])
            row = refresher.refresh()
            before = f"{row['psi_mae']:.3f} / {row['within_corr']:.3f}"
            after = _cells(potential_metrics(model, b, task))
            lines.append(f"| {steps} | {lr:g} | {weight:g} | {rep + 1} | {before} | {after} |")
            print(lines[-1], flush=True)
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 6:
        sys.exit(__doc__)
    main(*sys.argv[1:])
