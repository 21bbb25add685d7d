"""``clipmotion report RUNS_DIR``: REPORT.md with success curves, IQM and tables."""

from __future__ import annotations

import argparse

from clipmotion.experiments.report import SUCCESS_METRICS, write_report


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="write REPORT.md and plots for a folder of training runs")
    p.add_argument("runs", help="a folder holding run folders (config.json + metrics.csv) at any depth")
    p.add_argument("--out", help="where to write REPORT.md and the PNGs (default: the runs folder)")
    p.add_argument("--metric", choices=SUCCESS_METRICS, default="success_rate",
                   help="success at the 500-step horizon (default) or within the first 100 steps")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default %(default)s)")
    p.add_argument("--anchors", help="folder of published curves <algo>-<task>.csv (default: the shipped ones)")
    p.add_argument("--bootstrap", type=int, default=1000, help="bootstrap replicates (rliable; default %(default)s)")
    p.add_argument("--split", type=_fields, default=(),
                   help="comma-separated config fields (e.g. agent.precision,agent.compile) whose values "
                        "split each (task, reward) into groups shown side by side")  # fmt: skip
    p.add_argument("--baseline", default="default",
                   help="the group the others are compared with (probability of improvement); with --split "
                        "a labelled one, e.g. 'motion-state (precision=fp32)' (default %(default)s)")  # fmt: skip
    p.add_argument("--include-unfinished", action="store_true",
                   help="also report runs evaluated short of their config's steps (still running or stopped); "
                        "by default they are left out and listed")  # fmt: skip
    p.set_defaults(func=run)


def _fields(text: str) -> tuple[str, ...]:
    fields = tuple(f.strip() for f in text.split(",") if f.strip())
    if not fields:
        raise argparse.ArgumentTypeError("--split needs at least one config field, e.g. agent.precision")
    return fields


def run(args: argparse.Namespace) -> int:
    left_out: list = []
    path = write_report(args.runs, args.out, args.metric, args.anchors, seed=args.seed, reps=args.bootstrap,
                        split=args.split, baseline=args.baseline,
                        include_unfinished=args.include_unfinished, left_out=left_out)  # fmt: skip
    for c in left_out:
        print(f"left out (unfinished, {c.progress()}): {c.source}")
    print(f"wrote {path} and its plots in {path.parent}")
    return 0
