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
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--batch-size", type=int, default=256)
    p.set_defaults(func=run)


def evaluate(
    model_path: str | Path,
    data: str | Path,
    split: str = "val",
    val_fraction: float | None = None,
    split_seed: int | None = None,
    batch_size: int = 256,
    agent_data: str | Path | None = None,
) -> dict:
    """The metrics document ``eval-model`` writes (``agent_episodes``: the same on ``agent_data``)."""
    from clipmotion.vision.checkpoint import load_model

    clf = load_model(model_path)
    meta = clf.card.training.get("data", {})
    vf = val_fraction if val_fraction is not None else meta.get("val_fraction", 0.1)
    seed = split_seed if split_seed is not None else meta.get("split_seed", 0)
    out = _scores_on(clf, data, split, vf, seed, batch_size)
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
    if agent_data is not None:
        out["agent_episodes"] = {
            "data": str(agent_data),
            "split": "all",
            **_scores_on(clf, agent_data, "all", vf, seed, batch_size),
        }
    return out


def _scores_on(clf, data: str | Path, split: str, val_fraction: float, split_seed: int, batch_size: int) -> dict:
    """Classification scores, per policy, and the reward agreement of ``clf`` on one dataset split."""
    import numpy as np

    from clipmotion.vision.datasets import read_split
    from clipmotion.vision.metrics import report, reward_agreement

    pairs = read_split(data, clf.task, split, val_fraction, split_seed)
    if pairs.render != clf.card.render:
        raise ValueError(f"{data}: frames are {pairs.render}, the model was trained on {clf.card.render}")
    o, o2 = pairs.pairs(np.arange(len(pairs)))
    frames = (o, o2) if clf.card.model.frames == 2 else (o2,)
    sims = clf.similarities(*frames, batch_size=batch_size)
    y = clf.targets(pairs.labels)
    out = report(y, sims.argmax(1).astype(np.int64), clf.names, pairs.policies)
    tau = float(clf.model.temperature.item())
    out["reward"] = reward_agreement(clf.kind, sims, y, clf.task.n, tau)
    out["episodes"] = int(len(np.unique(pairs.episodes)))
    return out


def print_report(doc: dict) -> None:
    print(f"{doc['kind']} model {doc['model']}; {doc['pretrained']}")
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
        args.model, args.data, args.split, args.val_fraction, args.split_seed, args.batch_size, args.agent_data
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
