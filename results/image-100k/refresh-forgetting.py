"""What on-policy refresh did to the motion model: the refreshed model against the one it started from.

For each `refresh`-arm run folder given (with its final checkpoint, which is git-ignored: a rerun of
the trial makes it), this takes the motion model as the refresh left it at the end of the run (the
`model` weights in `RUN/checkpoints/ckpt-N/reward-0.pt`), writes it to a scratch safetensors with the
starting model's card, and scores both models with `clipmotion eval-model` on three sets:

- the starting model's own held-out split (the 20 validation episodes of `datasets/agents/<task>`:
  expert, noisy, random and recipe-agent episodes, every motion present);
- the held-out recipe agents (`datasets/agents-heldout/<task>`);
- the run's own final agent: 10 episodes of `agent:RUN@N` (`clipmotion collect`, seed 2000).

It also counts the labels in the refresh pool the last fine-tuning drew from. One row per run,
model and set in OUT (markdown), the eval-model metrics under OUT_DIR/<arm>-<task>-seed<S>/.

Usage: .venv/bin/python results/image-100k/refresh-forgetting.py OUT OUT_DIR RUN_DIR...
(CLIPMOTION: the clipmotion command, default .venv/bin/clipmotion; run from the repository root)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

from clipmotion.experiments.run_dir import REWARD_STATE, RunDir, load_reward_state, read_checkpoint_file
from clipmotion.vision.checkpoint import load_model, read_card, save_model

CM = os.environ.get("CLIPMOTION", ".venv/bin/clipmotion")


def final_checkpoint(run: Path) -> tuple[Path, int]:
    """The run's latest checkpoint and its sample count."""
    ckpt = RunDir.open(run).latest_checkpoint()
    if ckpt is None or not (ckpt / REWARD_STATE.format(worker=0)).is_file():
        sys.exit(f"refresh-forgetting: {run} has no checkpoint with its refresh state (rerun the trial)")
    return ckpt, int(ckpt.name.split("-")[1])


def refreshed_model(run: Path, ckpt: Path, samples: int, scratch: Path) -> tuple[Path, Path, dict]:
    """The starting model's path, the refreshed one's (written to scratch), and the pool's label counts."""
    config = json.loads((run / "config.json").read_text())
    base = Path(config["reward_options"]["model"])
    state = read_checkpoint_file(ckpt / REWARD_STATE.format(worker=0), load_reward_state)
    if state.get("model") is None:
        sys.exit(f"refresh-forgetting: {run} did not fine-tune its model (refresh_steps=0)")
    classifier = load_model(base)
    classifier.model.load_state_dict(state["model"])
    card = read_card(base)
    card = card.replace_training(card.training | {"refreshed": f"{run} at {samples} samples"})
    out = scratch / f"{key(run)}-refreshed.safetensors"
    save_model(out, classifier.model, card)
    counts = torch.bincount(state["targets"], minlength=len(classifier.names)).tolist()
    return base, out, dict(zip(classifier.names, counts, strict=True))


def key(run: Path) -> str:
    """``ARM-TASK-seedS`` of a run folder ``results/image-100k/ARM/runs/TASK/REWARD/seedS``."""
    return f"{run.parts[-5]}-{run.parts[-3]}-{run.name}"


def evaluate(model: Path, data: str, agents: str, out_dir: Path) -> dict:
    subprocess.run(
        [CM, "eval-model", "--model", str(model), "--data", data, "--agent-data", agents, "--out-dir", str(out_dir)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return json.loads((out_dir / "metrics.json").read_text())


def row(run: str, which: str, where: str, m: dict, names: list[str]) -> str:
    f1 = " / ".join(f"{m['per_class'][c]['f1']:.2f} ({m['per_class'][c]['support']})" for c in names)
    r = m["reward"]
    return (
        f"| {run} | {which} | {where} | {m['accuracy']:.3f} ({m['majority_rate']:.3f}) | {m['macro_f1']:.3f} | "
        f"{f1} | {r['model']:.3f} / {r['state']:.3f} ({r['gap']:+.3f}) |"
    )


def main(out: str, out_dir: str, *runs: str) -> None:
    lines, pools = [], []
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        for r in map(Path, runs):
            ckpt, samples = final_checkpoint(r)
            task = json.loads((r / "config.json").read_text())["task"]
            base, tuned, pool = refreshed_model(r, ckpt, samples, scratch)
            names = list(pool)
            own = scratch / f"{key(r)}-own"
            mix = f"agent:{r}@{samples}=1"
            cmd = [CM, "collect", "--task", task, "--samples", "1000", "--out", str(own), "--policy-mix", mix]
            subprocess.run([*cmd, "--seed", "2000", "--no-progress"], check=True, stdout=subprocess.DEVNULL)
            name = f"{r.relative_to('results/image-100k')}"
            dest = Path(out_dir) / key(r)
            for which, model in (("start", base), (f"refreshed at {samples // 1000}K", tuned)):
                tag = "start" if which == "start" else "refreshed"
                data, held = f"datasets/agents/{task}", f"datasets/agents-heldout/{task}"
                a = evaluate(model, data, held, dest / f"{tag}-heldout")
                b = evaluate(model, data, str(own), dest / f"{tag}-own")
                for p in (dest / f"{tag}-heldout" / "metrics.json", dest / f"{tag}-own" / "metrics.json"):
                    text = p.read_text().replace(str(model), f"{tag} model").replace(str(scratch), "SCRATCH")
                    p.write_text(text)
                lines.append(row(name, which, "held-out split", a, names))
                lines.append(row(name, which, "held-out agents", a["agent_episodes"], names))
                lines.append(row(name, which, "its own final agent", b["agent_episodes"], names))
            counts = " / ".join(f"{c} {n}" for c, n in pool.items())
            pools.append(f"| {name} | {counts} | {sum(pool.values())} |")
    names_h = " / ".join(names)
    text = "\n".join(
        [
            "# What on-policy refresh did to the motion model (generated by `refresh-forgetting.py`)",
            "",
            "Every model: `small` config, RANDOMLY INITIALISED, trained on the real-agent dataset of its task",
            "(`../vision-agents/`); *refreshed* is the same model as the run's refreshes left it at the end.",
            "Accuracy (majority rate), macro-F1 over the classes in the labels or predictions, per-class F1",
            "(support), and the mean reward per step, model / state labeller (gap). *Its own final agent*: 10",
            "episodes (1,000 pairs, seed 2000) of the run's final agent, labelled by the state labeller.",
            "",
            f"| run | model | set | accuracy (majority) | macro-F1 | F1 per class (support): {names_h} "
            "| reward per step (gap) |",
            "|---|---|---|---|---|---|---|",
            *lines,
            "",
            "The refresh pool at the end of each run (the state labeller's labels of the agent's newest transitions):",
            "",
            f"| run | labels: {names_h} | pairs |",
            "|---|---|---|",
            *pools,
            "",
        ]
    )
    Path(out).write_text(text)
    print(text)


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
