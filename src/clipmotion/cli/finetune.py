"""``clipmotion finetune`` and ``clipmotion finetune-zsrm``: fine-tune an image model.

    clipmotion finetune --task pick-place-v3 --data datasets/pick-place-v3 --out runs/pp.safetensors
    clipmotion finetune-zsrm --task pick-place-v3 --data datasets/pick-place-v3 --out runs/pp-zsrm.safetensors

The held-out split is by episode (the data package's, ``--val-fraction``/``--split-seed``);
``--resume`` continues from ``OUT.resume.pt`` after the last finished epoch.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from clipmotion.tasks import load_task

_FROM_CONFIG = "(default: FinetuneConfig's)"
"""Help suffix of the flags that fill a ``FinetuneConfig`` field: the default is written
once, in the dataclass (importing it here would load torch for every CLI start)."""


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="a shipped task name or the path of a .toml spec")
    p.add_argument("--data", required=True, help="dataset folder written by `clipmotion collect`")
    p.add_argument("--out", required=True, help="checkpoint to write (safetensors + model card)")
    p.add_argument("--config", dest="arch", help=f"image-model config: small or RN50-quickgelu {_FROM_CONFIG}")
    p.add_argument(
        "--pretrained",
        default="auto",
        help="open_clip tag (e.g. openai), a local weights file, or none; "
        "auto = openai for RN50-quickgelu, none (random init) for small",
    )
    p.add_argument("--image-size", type=int, help=f"network input side, 0 = the config's {_FROM_CONFIG}")
    p.add_argument("--epochs", type=int, help=_FROM_CONFIG)
    p.add_argument("--batch-size", type=int, help=_FROM_CONFIG)
    p.add_argument("--lr", type=float, help=f"0 = 1e-3 from random init, 1e-5 from pretrained {_FROM_CONFIG}")
    p.add_argument("--pairs-per-epoch", type=int, help=f"pairs drawn per epoch, 0 = the training split {_FROM_CONFIG}")
    p.add_argument("--no-balance", action="store_true", help="uniform instead of class-balanced sampling")
    p.add_argument(
        "--reversed-pairs",
        action="store_true",
        help="also train on every pair played backwards (o', o), labelled by the state labeller on (s', s)",
    )
    p.add_argument("--val-fraction", type=float, default=0.1, help="share of episodes held out (default 0.1)")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the episode split (default 0)")
    p.add_argument("--seed", type=int, help=_FROM_CONFIG)
    p.add_argument("--threads", type=int, help=f"torch CPU threads {_FROM_CONFIG}")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help=_FROM_CONFIG)
    p.add_argument(
        "--precision",
        choices=("auto", "fp32", "bf16"),
        help="bf16: forward pass under bf16 autocast, also on the CPU (its matrix units); "
        f"auto: bf16 on a GPU, fp32 on the CPU {_FROM_CONFIG}",
    )
    p.add_argument("--resume", action="store_true", help="continue from OUT.resume.pt")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")


_CONFIG_FLAGS = (
    "arch",
    "image_size",
    "epochs",
    "batch_size",
    "lr",
    "pairs_per_epoch",
    "seed",
    "threads",
    "device",
    "precision",
)
"""Flags that are ``FinetuneConfig`` fields of the same name; unset ones keep the dataclass default."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("finetune", help="fine-tune the 6-channel CLIP-Motion image model on labelled pairs")
    _add_common(p)
    p.set_defaults(func=run, kind="motion")
    z = sub.add_parser("finetune-zsrm", help="fine-tune the ZSRM baseline (3-channel CLIP, goal vs not, frame o')")
    _add_common(z)
    z.set_defaults(func=run, kind="zsrm")


def run(args: argparse.Namespace) -> int:
    from clipmotion.vision.datasets import read_split
    from clipmotion.vision.model import resolve_arch
    from clipmotion.vision.train import FinetuneConfig, finetune

    task = load_task(args.task)
    given = {k: getattr(args, k) for k in _CONFIG_FLAGS if getattr(args, k) is not None}
    arch = resolve_arch(given.get("arch", FinetuneConfig.arch))
    pretrained = args.pretrained
    if pretrained == "auto":
        pretrained = "openai" if arch == "RN50-quickgelu" else "none"
    given.update(
        arch=arch,
        kind=args.kind,
        pretrained=pretrained,
        balanced=not args.no_balance,
        reversed_pairs=args.reversed_pairs,
    )
    config = FinetuneConfig(**given)
    data = Path(args.data)
    train = read_split(data, task, "train", args.val_fraction, args.split_seed, reversed_pairs=config.reversed_pairs)
    val = read_split(data, task, "val", args.val_fraction, args.split_seed)
    finetune(
        task,
        train,
        val,
        args.out,
        config,
        resume=args.resume,
        progress=not args.no_progress,
        data_meta={"dir": str(data.resolve()), "val_fraction": args.val_fraction, "split_seed": args.split_seed},
    )
    print(f"wrote {args.out}")
    return 0
