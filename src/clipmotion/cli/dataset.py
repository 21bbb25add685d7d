"""``clipmotion dataset info DIR``: counts per label and per policy, and a montage of pairs."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dataset", help="inspect a collected image-pair dataset")
    dsub = p.add_subparsers(dest="dataset_command", required=True, metavar="ACTION")
    info = dsub.add_parser("info", help="print counts per label and policy; write a PNG montage of sample pairs")
    info.add_argument("directory", help="a dataset folder written by `clipmotion collect`")
    info.add_argument("--montage", help="PNG path of the montage (default: DIR/montage.png)")
    info.add_argument("--per-label", type=int, default=3, help="pairs per label in the montage (default: 3)")
    info.add_argument("--no-montage", action="store_true")
    info.add_argument("--seed", type=int, default=0, help="which pairs the montage shows")
    info.set_defaults(func=run_info)


def format_summary(s) -> str:  # noqa: ANN001  (a DatasetSummary)
    m = s.manifest
    c = m.config
    lines = [
        f"dataset {s.directory}  ({m.format})",
        f"task {m.task} · image {m.image_size}x{m.image_size} camera {m.camera} · "
        f"{c['episode_steps']} steps/episode · seed {c['seed']}",
        f"labels by {m.labeller_version} from spec sha256 {m.spec_sha256[:12]}",
        f"policy mix {c['policy_mix']} (noisy: sigma {c['noise_sigma']}, random prob {c['noise_random_prob']})",
        f"{s.transitions} transitions · {s.episodes} episodes · {s.frames} frames · {s.shards} shards"
        + (f" ({s.skipped_shards} incomplete, skipped)" if s.skipped_shards else ""),
        f"{s.bytes / 2**20:.1f} MiB on disk · {s.bytes_per_transition:.0f} bytes/transition · "
        f"compression ratio {s.compression_ratio:.2f} (raw {s.raw_bytes / 2**20:.1f} MiB)",
        "",
        "transitions per label:",
    ]
    width = max(len(n) for n in s.label_names)
    for k, name in enumerate(s.label_names):
        n = s.label_counts[name]
        lines.append(f"  {k} {name:<{width}} {n:>8} {n / max(s.transitions, 1):6.1%}")
    lines.append("")
    lines.append("transitions per policy (episodes, episodes with success):")
    pw = max(len(p) for p in s.policy_counts) if s.policy_counts else 6
    for pol, n in s.policy_counts.items():
        lines.append(
            f"  {pol:<{pw}} {n:>8} {n / max(s.transitions, 1):6.1%}   ({s.policy_episodes[pol]} episodes, "
            f"{s.policy_success[pol]:.0%} success)"
        )
    lines.append("")
    lines.append("label x policy:")
    head = f"  {'':<{pw}} " + " ".join(f"{n:>{max(len(n), 7)}}" for n in s.label_names)
    lines.append(head)
    for pol, row in s.crosstab.items():
        lines.append(f"  {pol:<{pw}} " + " ".join(f"{row[n]:>{max(len(n), 7)}}" for n in s.label_names))
    return "\n".join(lines)


def run_info(args: argparse.Namespace) -> int:
    from clipmotion.data.dataset import PairDataset, summarize
    from clipmotion.data.montage import write_montage

    s = summarize(args.directory)
    print(format_summary(s))
    if not args.no_montage:
        ds = PairDataset(args.directory, split="all")
        path = write_montage(ds, args.montage or Path(args.directory) / "montage.png", args.per_label, args.seed)
        print(f"\nmontage of sample pairs: {path}")
    return 0
