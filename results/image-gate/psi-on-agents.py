"""ψ̂ where the training agents go: image potentials scored on datasets of the image-reward agents' own episodes.

`potential-metrics.json` checks a potential on the held-out split and on held-out *recipe* agents
(`datasets/agents-heldout`); the image-reward agents drive themselves into other states. This scores each
checkpoint on each dataset (`clipmotion collect --policy-mix agent:RUN_DIR=1,...` of those agents, every
episode) with `potential_metrics`: the frame level (MAE, R² against ψ of the states, the potential's own
training targets) and the shaping it pays, over all transitions and over those that stay in one state stage.

Usage: PYTHONPATH=src python results/image-gate/psi-on-agents.py OUT.md TASK --data DIR... --models CKPT...
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from clipmotion.files import atomic_write
from clipmotion.tasks import load_task
from clipmotion.vision.potential import card_targets, load_potential, potential_metrics, read_frames


def _num(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("task")
    parser.add_argument("--data", nargs="+", required=True, help="dataset folders of agent episodes")
    parser.add_argument("--models", nargs="+", required=True, help="potential checkpoints")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    task = load_task(args.task)
    lines = [
        f"# ψ̂ on the image-reward agents' own episodes, {task.name} (`results/image-gate/psi-on-agents.py`)",
        "",
        "Every potential here is RANDOMLY INITIALISED and trained on this machine. *Level*: ψ̂ against ψ of the "
        "frames' states over every stage output. *Shaping*: Φ(o′, k′) − Φ(o, k) at the state labeller's stage "
        "(w = 1) from ψ̂ against the same from ψ, all transitions; *within a stage*: the transitions that stay "
        "in one stage, whose reward is the ψ term alone (means per step: state / image).",
        "",
        "| potential | data | frames | level: MAE, R² | shaping: \\|diff\\|, corr | within a stage: state / image, "
        "\\|diff\\|, corr |",
        "|---|---|---|---|---|---|",
    ]
    for data_dir in args.data:
        data = read_frames(data_dir, task, "all")
        for ckpt in args.models:
            model, card = load_potential(ckpt, task)
            m = potential_metrics(model, data, task, card_targets(card))
            sh, wi = m["shaping"], m["within"]
            lines.append(
                f"| `{ckpt}` | `{data_dir}` | {m['frames']} | {m['mae']:.3f}, {_num(m['r2'], '.2f')} "
                f"| {sh['mae']:.4f}, {_num(sh['corr'], '.2f')} "
                f"| {wi['mean_state']:+.4f} / {wi['mean_image']:+.4f}, {wi['mae']:.4f}, {_num(wi['corr'], '.2f')} |"
            )
            print(lines[-1])
    atomic_write(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
