"""Issue 15's last goal, task by task: does an image motion reward beat ZSRM and the default reward?

Reads every committed ``config.json`` + ``metrics.csv`` under ``results/image-100k`` and
``results/image-gate`` (the image trials, and the state trials that ``image-100k/state/runs`` holds beside
them with the same agent) that reached ``SAMPLES`` (100K), and takes each trial's success rate at that
evaluation. A *variant* is the reward and the folder its trial ran under (``image-100k/rehearse``,
``image-gate/gate-next``, ...): each folder is one arm of ``results/image-100k/run.sh``.

Per task it writes the default reward's mean, the best ZSRM arm's and the best motion-image arm's
(``motion-image`` or ``motion-image-progress``) among those with at least ``MIN_SEEDS`` seeds, and a
verdict: *motion-image beats both* where that mean is above both others by at least ``MARGIN`` (0.1), *tie*
where it is within ``MARGIN`` of the higher of them, else who is ahead. An evaluation is 10 episodes, so 0.1
is one more success per seed on average: one success in 20 episodes (0.05 over two seeds) is no win.
Taking the best of several arms flatters the image rewards (the table says so); a
second table lists every arm, seed by seed.

``--folders`` reads other folders in place of those two: the 200K board of ``results/image-200k`` (the
push-back trials continued there) reads ``results/image-200k results/progress-300k`` (the state trials of
the same agent, run to 300K).

Usage: python results/image-scoreboard.py OUT [--samples N] [--min-seeds K] [--margin M] [--folders FOLDER...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from committed import committed_runs  # results/committed.py

from clipmotion.experiments.run_dir import read_metrics
from clipmotion.files import atomic_write

FOLDERS = ("results/image-100k", "results/image-gate")
TASKS = ("button-press-v3", "drawer-open-v3", "pick-place-v3", "plate-slide-side-v3", "push-back-v3",
         "window-close-v3")  # fmt: skip
"""The paper's six tasks, in the order of the grid's report."""
MOTION_IMAGE = ("motion-image", "motion-image-progress")


def success_at(run: Path, samples: int) -> float | None:
    """The success rate at the evaluation at ``samples``, or None when the run never got there."""
    for row in read_metrics(run / "metrics.csv", require=("samples", "success_rate")):
        if int(float(row["samples"])) == samples:
            return float(row["success_rate"])
    return None


def collect(root: Path, samples: int, folders: tuple[str, ...] = FOLDERS) -> dict[str, dict[str, dict[int, float]]]:
    """``task -> variant -> seed -> success at samples``; a variant is ``reward (folder)``."""
    table: dict[str, dict[str, dict[int, float]]] = {}
    for run in committed_runs(root, folders):
        config = json.loads((root / run / "config.json").read_text())
        success = success_at(root / run, samples)
        if success is None:
            continue
        arm = str(run).split("/runs/")[0].removeprefix("results/")
        seeds = table.setdefault(config["task"], {}).setdefault(f"{config['reward']} ({arm})", {})
        if config["seed"] in seeds:
            raise ValueError(
                f"{run}: a second trial of {config['task']} {config['reward']} ({arm}) seed {config['seed']}"
            )
        seeds[config["seed"]] = success
    return table


def mean(seeds: dict[int, float]) -> float:
    return sum(seeds.values()) / len(seeds)


def best(variants: dict[str, dict[int, float]], rewards: tuple[str, ...], min_seeds: int) -> tuple[str, dict] | None:
    """The variant of one of ``rewards`` with the highest mean among those with ``min_seeds`` seeds or more."""
    fits = [(v, s) for v, s in variants.items() if v.split(" (")[0] in rewards and len(s) >= min_seeds]
    return max(fits, key=lambda vs: (mean(vs[1]), len(vs[1]))) if fits else None


def cell(found: tuple[str, dict] | None, with_name: bool = True) -> str:
    if found is None:
        return "—"
    name, seeds = found
    where = f" `{name.split(' (')[1][:-1]}`" if with_name else ""
    return f"{mean(seeds):.2f} (n={len(seeds)}){where}"


def _reward(found: tuple[str, dict] | None) -> str:
    return f" {found[0].split(' (')[0]}" if found else ""


MARGIN = 0.1
"""How far above both others the image arm's mean must be to count as a win (one more success per seed)."""


def verdict(
    image: tuple | None, zsrm: tuple | None, default: tuple | None, tried: bool, min_seeds: int, margin: float = MARGIN
) -> str:
    if image is None or default is None:
        return f"image arms with fewer than {min_seeds} seeds" if tried and default is not None else "not run"
    if zsrm is None:
        return "no ZSRM trial"
    x, top = mean(image[1]), max(mean(zsrm[1]), mean(default[1]))
    if x > top and x - top >= margin - 1e-9:  # a lead, and at least the margin (1e-9: float sums)
        return "**motion-image beats both**"
    if x == top:
        return "tie"
    if abs(x - top) < margin:
        return f"tie (within {margin:g})"
    return "default ahead" if mean(default[1]) >= mean(zsrm[1]) else "ZSRM ahead"


def table(
    root: Path, samples: int = 100_000, min_seeds: int = 2, folders: tuple[str, ...] = FOLDERS, margin: float = MARGIN
) -> str:
    rows = collect(root, samples, folders)
    k = f"{samples // 1000}K"
    command = f"--samples {samples} --min-seeds {min_seeds}" + ("" if margin == MARGIN else f" --margin {margin:g}")
    if folders != FOLDERS:
        command += f" --folders {' '.join(folders)}"
    where = " and ".join(f"`{f}`" for f in folders)
    lines = [
        f"# Image rewards against ZSRM and the default reward, task by task, at {k} samples",
        "",
        f"Generated by `python results/image-scoreboard.py OUT {command}` from "
        f"the committed `config.json` + `metrics.csv` files under {where}. "
        f"Each number: the mean over seeds of the success rate at {k}. *Best* arm: the highest mean among "
        f"the arms with at least {min_seeds} seeds, so the image columns are each the best of several tries "
        "(the default's is one), which flatters them. *Beats both*: that mean at least "
        f"{margin:g} above both others (an evaluation is 10 episodes: {margin:g} is one more success per seed); "
        f"*tie (within {margin:g})*: closer than that. Every image model is RANDOMLY INITIALISED (no "
        "pretrained CLIP weights could be downloaded here).",
        "",
        "| task | default | best ZSRM arm | best motion-image arm | state motion reward | verdict |",
        "|---|---|---|---|---|---|",
    ]
    wins = 0
    for task in TASKS:
        variants = rows.get(task, {})
        default = best(variants, ("default",), 1)
        zsrm, image = best(variants, ("zsrm",), min_seeds), best(variants, MOTION_IMAGE, min_seeds)
        state = best(variants, ("motion-progress",), 1) or best(variants, ("motion-state",), 1)
        tried = any(name.split(" (")[0] in MOTION_IMAGE for name in variants)
        v = verdict(image, zsrm, default, tried, min_seeds, margin)
        wins += v.startswith("**")
        lines.append(
            f"| {task} | {cell(default, False)} | {cell(zsrm)} | {cell(image)} | {cell(state, False)}{_reward(state)} "
            f"| {v} |"
        )
    lines += [
        "",
        f"motion-image beats both on **{wins} of {len(TASKS)}** tasks (issue 15 asks for at least three).",
        "",
    ]
    lines += ["## Every arm, seed by seed", "", "| task | reward (folder) | seeds | mean |", "|---|---|---|---|"]
    for task in TASKS:
        for name, seeds in sorted(rows.get(task, {}).items()):
            by_seed = " / ".join(f"{seeds[s]:.1f}" for s in sorted(seeds))
            lines.append(
                f"| {task} | {name} | {by_seed} (seeds {', '.join(map(str, sorted(seeds)))}) | {mean(seeds):.2f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--min-seeds", type=int, default=2)
    parser.add_argument("--margin", type=float, default=MARGIN, help="a win's least lead over both others (0.1)")
    parser.add_argument("--folders", nargs="+", default=list(FOLDERS), help="run folders' folders, from the repo root")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parent.parent
    folders = tuple(f.rstrip("/") for f in args.folders)
    atomic_write(args.out, table(root, args.samples, args.min_seeds, folders, args.margin))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
