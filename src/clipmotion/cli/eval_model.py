"""``clipmotion eval-model``: an image model against the state labels on held-out episodes.

    clipmotion eval-model --model runs/pp.safetensors --data datasets/pick-place-v3

Reports accuracy and macro-F1 overall, per class and per collecting policy, and the mean
per-step reward the model gives against the state labeller's on the same transitions;
writes ``metrics.json`` and ``confusion.png`` to ``--out-dir`` (default: ``CKPT``'s name +
``-eval``). By default it evaluates the validation split the model was trained with
(recorded in the checkpoint); ``--split all`` evaluates every episode of another dataset.

``--agent-data DIR`` (a dataset collected with ``--policy-mix agent:RUN_DIR…``, agents the
model never saw) is evaluated whole next to it, under ``agent_episodes`` in
``metrics.json``: a model is used on the agent's own states, and that is where it has to
hold (on them "always unwanted" can score 0.95 accuracy, hence macro-F1 and the reward gap).

``--min-confidence P`` (motion models) scores the ``motion-image`` reward's option of that name:
a pair whose class probability is below ``P`` is labelled unwanted. ``--min-confidence val``
chooses ``P`` on the evaluated split (by default the model's validation split, never the agent
episodes): the threshold of 0, 0.05 … 0.95 whose reward is closest to the state labeller's
there. Motion models' ``metrics.json`` also has ``confidence_sweep``: accuracy, macro-F1 and
reward gap at every threshold of that grid, on the split and on the agent episodes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval-model", help="accuracy / macro-F1 / confusion matrix of an image model")
    p.add_argument("--model", required=True, help="checkpoint written by finetune or finetune-zsrm")
    p.add_argument("--data", required=True, help="dataset folder written by `clipmotion collect`")
    p.add_argument("--split", choices=("val", "train", "all"), default="val")
    p.add_argument("--val-fraction", type=float, default=None, help="default: the one used in training")
    p.add_argument("--split-seed", type=int, default=None, help="default: the one used in training")
    p.add_argument("--out-dir", default=None, help="where metrics.json and confusion.png go")
    p.add_argument(
        "--agent-data",
        default=None,
        help="a dataset of agent episodes (collect --policy-mix agent:RUN_DIR…), evaluated whole as well",
    )
    p.add_argument(
        "--min-confidence",
        default="0",
        help="motion models: label a pair unwanted below this class probability (the motion-image "
        "reward's min_confidence), or 'val': choose it on the evaluated split (default: 0, the arg-max)",
    )
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--batch-size", type=int, default=256)
    p.set_defaults(func=run)


def _min_confidence(value: str | float) -> str | float:
    """``'val'`` or a threshold in [0, 1), from the command line or the API."""
    if value == "val":
        return "val"
    try:
        threshold = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"--min-confidence must be 'val' or a number in [0, 1), got {value!r}") from None
    if not 0.0 <= threshold < 1.0:
        raise ValueError(f"--min-confidence must be 'val' or a number in [0, 1), got {value!r}")
    return threshold


def evaluate(
    model_path: str | Path,
    data: str | Path,
    split: str = "val",
    val_fraction: float | None = None,
    split_seed: int | None = None,
    batch_size: int = 256,
    agent_data: str | Path | None = None,
    min_confidence: str | float = 0.0,
) -> dict:
    """The metrics document ``eval-model`` writes (``agent_episodes``: the same on ``agent_data``)."""
    from clipmotion.vision.checkpoint import load_model
    from clipmotion.vision.metrics import choose_min_confidence

    min_confidence = _min_confidence(min_confidence)
    clf = load_model(model_path)
    if clf.kind != "motion" and min_confidence != 0.0:
        raise ValueError(f"--min-confidence is an option of motion models; {model_path} is a {clf.kind} model")
    meta = clf.card.training.get("data", {})
    vf = val_fraction if val_fraction is not None else meta.get("val_fraction", 0.1)
    seed = split_seed if split_seed is not None else meta.get("split_seed", 0)
    tau = float(clf.model.temperature.item())
    sets = {"split": _scored(clf, data, split, vf, seed, batch_size)}
    if agent_data is not None:
        sets["agent_episodes"] = _scored(clf, agent_data, "all", vf, seed, batch_size)
    chosen = "given"
    if min_confidence == "val":
        sims, y, _, _ = sets["split"]
        min_confidence, chosen = choose_min_confidence(sims, y, clf.task.n, tau), f"the {split} split of {data}"
    out = _scores(clf, *sets["split"], min_confidence)
    out.update(
        {
            "model": str(model_path),
            "kind": clf.kind,
            "task": clf.task.name,
            "data": str(data),
            "split": split,
            "val_fraction": vf,
            "split_seed": seed,
            "config": clf.card.model.to_dict(),
            "pretrained": clf.card.pretrained.describe(),
        }
    )
    if clf.kind == "motion":
        out["min_confidence"] = {"value": min_confidence, "chosen_on": chosen}
        out["confidence_sweep"] = {name: _sweep(clf, sims, y) for name, (sims, y, _, _) in sets.items()}
    if agent_data is not None:
        out["agent_episodes"] = {
            "data": str(agent_data),
            "split": "all",
            **_scores(clf, *sets["agent_episodes"], min_confidence),
        }
    return out


def _scored(clf, data: str | Path, split: str, val_fraction: float, split_seed: int, batch_size: int) -> tuple:
    """``(similarities, targets, policies, episodes)`` of ``clf`` on one dataset split."""
    import numpy as np

    from clipmotion.vision.datasets import read_split

    pairs = read_split(data, clf.task, split, val_fraction, split_seed)
    if pairs.render != clf.card.render:
        raise ValueError(f"{data}: frames are {pairs.render}, the model was trained on {clf.card.render}")
    o, o2 = pairs.pairs(np.arange(len(pairs)))
    frames = (o, o2) if clf.card.model.frames == 2 else (o2,)
    sims = clf.similarities(*frames, batch_size=batch_size)
    return sims, clf.targets(pairs.labels), pairs.policies, int(len(np.unique(pairs.episodes)))


def _scores(clf, sims, y, policies, episodes: int, min_confidence: float) -> dict:
    """Classification scores, per policy, and the reward agreement of ``clf``'s similarities."""
    from clipmotion.vision.metrics import predicted_labels, report, reward_agreement

    tau = float(clf.model.temperature.item())
    out = report(y, predicted_labels(clf.kind, sims, tau, min_confidence), clf.names, policies)
    out["reward"] = reward_agreement(clf.kind, sims, y, clf.task.n, tau, min_confidence)
    out["episodes"] = episodes
    return out


def _sweep(clf, sims, y) -> list[dict]:
    """Accuracy, macro-F1 and reward gap of a motion model at every threshold of the grid."""
    from clipmotion.vision.metrics import CONFIDENCE_GRID, motion_labels, reward_agreement, scores

    tau = float(clf.model.temperature.item())
    rows = []
    for t in CONFIDENCE_GRID:
        s = scores(y, motion_labels(sims, tau, t), clf.names)
        gap = reward_agreement("motion", sims, y, clf.task.n, tau, t)["gap"]
        rows.append({"min_confidence": t, "accuracy": s["accuracy"], "macro_f1": s["macro_f1"], "gap": gap})
    return rows


def print_report(doc: dict) -> None:
    print(f"{doc['kind']} model {doc['model']}; {doc['pretrained']}")
    if doc.get("min_confidence", {}).get("value"):
        c = doc["min_confidence"]
        print(f"labels: unwanted below class probability {c['value']:.2f} (min_confidence, {c['chosen_on']})")
    _print_scores(doc, f"{doc['data']} ({doc['split']} split)")
    if "agent_episodes" in doc:
        agent = doc["agent_episodes"]
        _print_scores(agent, f"agent episodes {agent['data']} (all)")


def _print_scores(doc: dict, where: str) -> None:
    r = doc["reward"]
    print(f"-- {where}: {doc['episodes']} episodes, {doc['n']} pairs")
    print(
        f"accuracy {doc['accuracy']:.3f}   macro-F1 {doc['macro_f1']:.3f}   (majority-class rate "
        f"{doc['majority_rate']:.3f})"
    )
    print(f"mean reward per step: model {r['model']:.3f}, state labeller {r['state']:.3f} (gap {r['gap']:+.3f})")
    print(f"{'class':<12}{'precision':>10}{'recall':>8}{'F1':>7}{'support':>9}")
    for name, c in doc["per_class"].items():
        print(f"{name:<12}{c['precision']:>10.3f}{c['recall']:>8.3f}{c['f1']:>7.3f}{c['support']:>9d}")
    print(f"{'policy':<12}{'accuracy':>10}{'macro-F1':>10}{'pairs':>8}")
    for name, c in doc["per_policy"].items():
        print(f"{name:<12}{c['accuracy']:>10.3f}{c['macro_f1']:>10.3f}{c['n']:>8d}")


def run(args: argparse.Namespace) -> int:
    import torch

    from clipmotion.vision.metrics import plot_confusion

    torch.set_num_threads(args.threads)
    doc = evaluate(
        args.model,
        args.data,
        args.split,
        args.val_fraction,
        args.split_seed,
        args.batch_size,
        args.agent_data,
        args.min_confidence,
    )
    model = Path(args.model)
    out_dir = Path(args.out_dir) if args.out_dir else model.with_name(model.stem + "-eval")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(doc, indent=1) + "\n")
    names = list(doc["per_class"])
    title = (
        f"{doc['task']} {doc['kind']} ({doc['split']}, {doc['n']} pairs): acc {doc['accuracy']:.3f}, "
        f"macro-F1 {doc['macro_f1']:.3f}"
    )
    plot_confusion(doc["confusion"], names, out_dir / "confusion.png", title)
    print_report(doc)
    print(f"wrote {out_dir / 'metrics.json'} and {out_dir / 'confusion.png'}")
    return 0
