"""``clipmotion infer-spec``: propose a task spec for a Metaworld v3 env from expert demonstrations."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from clipmotion.files import atomic_write


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "infer-spec",
        help="propose a task spec (TOML) for a Metaworld v3 env from scripted-expert rollouts",
    )
    p.add_argument("--task", required=True, metavar="ENV", help="a Metaworld v3 env name, e.g. drawer-open-v3")
    p.add_argument("--episodes", type=int, default=8, help="scripted-expert episodes (default: %(default)s)")
    p.add_argument("--random-episodes", type=int, default=3, help="random-action episodes (default: %(default)s)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="expert episodes have seeds SEED, SEED+1, ...; random ones SEED+10000, ... (default: %(default)s)",
    )
    p.add_argument(
        "--episode-steps",
        type=int,
        default=None,
        help="steps per expert episode (default: 100, or 200 for envs whose expert needs longer)",
    )
    p.add_argument("--runners-up", type=int, default=5, help="runner-up candidates written as comments")
    p.add_argument("--out", required=True, help="where to write the spec (.toml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from clipmotion.data.infer_spec import check_env_name, infer_spec, spec_toml
    from clipmotion.tasks import load_task

    check_env_name(args.task)  # before any rollout
    inference = infer_spec(
        args.task,
        args.episodes,
        args.random_episodes,
        args.seed,
        args.episode_steps,
        progress=lambda line: print(f"  {line}", file=sys.stderr),
    )
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise FileNotFoundError(f"--out {out}: folder {out.parent} does not exist")
    atomic_write(out, spec_toml(inference, args.runners_up))
    spec = load_task(out)  # what was written loads
    best = inference.best
    print(
        f"{args.task}: {' → '.join(spec.motion_names)} · "
        f"{len(inference.candidates)} candidates in {inference.seconds:.1f} s"
    )
    print(f"  best: {best.summary()}")
    print(f"  wrote {out}")
    return 0
