"""``clipmotion collect``: collect a labelled image-pair dataset (resumable, optionally on Ray)."""

from __future__ import annotations

import argparse
import os
import sys

from clipmotion.data.collect import BACKENDS, DEFAULT_IMAGE_SIZE, CollectConfig, CollectionIncomplete
from clipmotion.data.policies import NoiseConfig, PolicyMix
from clipmotion.envs import CAMERAS, DEFAULT_CAMERA, PAPER_EPISODE_STEPS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "collect",
        help="collect labelled image pairs (o, o', motion) from a mix of policies into an HDF5 dataset",
        description="Collect camera-image pairs with the state labeller's motion labels. Rerunning the same "
        "command resumes an interrupted collection (or extends it to a larger --samples).",
    )
    p.add_argument("--task", required=True, help="a shipped task name or the path of a .toml spec")
    p.add_argument("--samples", type=int, required=True, help="transitions to collect (rounded up to whole episodes)")
    p.add_argument("--out", required=True, help="dataset folder (created; resumed when it holds a manifest)")
    p.add_argument(
        "--policy-mix",
        default=str(PolicyMix()),
        help="share of episodes per policy: expert, noisy, random, agent:RUN_DIR[@CKPT] (a training run; "
        "CKPT: a sample count, default the latest) (default: %(default)s)",
    )
    p.add_argument(
        "--noise-sigma",
        type=float,
        default=NoiseConfig.sigma,
        help="noisy expert: Gaussian action noise std (default: %(default)s)",
    )
    p.add_argument(
        "--noise-random-prob",
        type=float,
        default=NoiseConfig.random_prob,
        help="noisy expert: probability of a random action per step (default: %(default)s)",
    )
    p.add_argument(
        "--image-size", type=int, default=DEFAULT_IMAGE_SIZE, help="square image side (default: %(default)s)"
    )
    p.add_argument("--camera", choices=CAMERAS, default=DEFAULT_CAMERA, help="camera (default: %(default)s)")
    p.add_argument(
        "--episode-steps", type=int, default=PAPER_EPISODE_STEPS, help="steps per episode (default: %(default)s)"
    )
    p.add_argument("--episodes-per-shard", type=int, default=10, help="episodes per HDF5 shard (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="parallel workers, one env each (>1 needs --backend ray)")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="inprocess",
        help="inprocess (embedded, default) or ray (one actor per worker)",
    )
    p.add_argument(
        "--ray-address",
        help="--backend ray on an existing Ray cluster (HOST:PORT or auto; default: "
        "$RAY_ADDRESS); --out must be on a filesystem every node mounts at the same path",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from clipmotion.data.collect import collect

    config = CollectConfig(
        task=args.task,
        samples=args.samples,
        image_size=args.image_size,
        camera=args.camera,
        policy_mix=str(PolicyMix.parse(args.policy_mix)),
        noise_sigma=args.noise_sigma,
        noise_random_prob=args.noise_random_prob,
        episode_steps=args.episode_steps,
        episodes_per_shard=args.episodes_per_shard,
        seed=args.seed,
    )
    if args.ray_address:
        os.environ["RAY_ADDRESS"] = args.ray_address  # read by ray.init in the Ray backend
    try:
        r = collect(config, args.out, workers=args.workers, backend=args.backend, progress=not args.no_progress)
    except CollectionIncomplete as e:
        print(f"clipmotion collect: {e}", file=sys.stderr)
        return 1
    rate = r.collected_transitions / max(r.seconds, 1e-9)
    print(
        f"{r.directory}: {r.transitions} transitions in {r.episodes} episodes, {r.shards} shards "
        f"({r.collected_shards} collected now in {r.seconds:.1f} s{f', {rate:.0f} transitions/s' if rate else ''})"
    )
    return 0
