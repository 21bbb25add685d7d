"""``clipmotion train-potential``: train the one-frame image potential ψ̂ of a task.

    clipmotion train-potential --task plate-slide-side-v3 --data datasets/agents/plate-slide-side-v3 \\
        --heldout datasets/agents-heldout/plate-slide-side-v3 \\
        --out models/agents/plate-slide-side-v3/potential.safetensors

The targets are ``motion-progress``'s within-stage terms ``ψ_k(s)`` of each frame's stored state,
for every stage ``k`` (:mod:`clipmotion.vision.potential`). The checkpoint goes to ``--out``, its
metrics (ψ̂ against ψ on the validation split and on ``--heldout``) to ``<out stem>-metrics.json``;
``motion-image-progress`` uses it with ``--reward-option potential=OUT``.
"""

from __future__ import annotations

import argparse

from clipmotion.rewards import option_value
from clipmotion.tasks import load_task


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train-potential", help="train the one-frame image potential (psi of each stage) of a task")
    p.add_argument("--task", required=True, help="a shipped task name or the path of a .toml spec")
    p.add_argument("--data", required=True, help="dataset folder written by `clipmotion collect` (frames + states)")
    p.add_argument("--heldout", help="another dataset folder of the task to evaluate on as well (e.g. held-out agents)")
    p.add_argument("--out", required=True, help="checkpoint to write (safetensors + model card)")
    p.add_argument("--config", dest="arch", default="small", help="image tower: small or RN50-quickgelu (small)")
    p.add_argument("--pretrained", default="none", help="open_clip tag, a local weights file, or none (default)")
    p.add_argument("--image-size", type=int, default=64, help="network input side (64)")
    p.add_argument("--epochs", type=int, default=6, help="passes over the training frames (6)")
    p.add_argument("--batch-size", type=int, default=64, help="frames per step (64)")
    p.add_argument("--lr", type=float, default=1e-3, help="AdamW learning rate, cosine decay (1e-3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the initialisation and the batches (0)")
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    p.add_argument(
        "--pair-weight",
        type=float,
        default=0.0,
        help="weight of the step term: batches of consecutive frame pairs, their psi-hat differences fitted "
        "to psi's, normalised by its mean square (0: frames only, the default)",
    )
    p.add_argument(
        "--target-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a motion-progress option of the targets (scale, grasp_closing, grip_gated, reach_open); repeatable",
    )
    p.add_argument("--val-fraction", type=float, default=0.1, help="share of episodes held out (default 0.1)")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the episode split (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from clipmotion.vision.model import resolve_arch, resolve_pretrained
    from clipmotion.vision.potential import PotentialConfig, describe_metrics, metrics_path, train_potential

    task = load_task(args.task)
    targets = {}
    for text in args.target_option:
        key, sep, value = text.partition("=")
        if not sep or not key:
            raise ValueError(f"--target-option must be KEY=VALUE, got {text!r}")
        targets[key.strip()] = option_value(value.strip())
    arch = resolve_arch(args.arch)
    config = PotentialConfig(
        arch=arch,
        image_size=args.image_size,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        threads=args.threads,
        targets=targets,
        pair_weight=args.pair_weight,
    )
    metrics = train_potential(
        task,
        args.data,
        args.out,
        config,
        pretrained=resolve_pretrained(args.pretrained, arch),
        heldout_dir=args.heldout,
        val_fraction=args.val_fraction,
        split_seed=args.split_seed,
        progress=not args.no_progress,
    )
    print(describe_metrics(metrics))
    print(f"wrote {args.out} and {metrics_path(args.out)}")
    return 0
