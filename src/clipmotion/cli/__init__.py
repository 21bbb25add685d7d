"""The ``clipmotion`` command line: one module per subcommand.

Each module in :data:`COMMANDS` defines ``register(subparsers)``, which adds its parser
and sets ``func`` (``args -> exit code``). Errors a user can fix (unknown task, bad
spec, bad argument) are printed as one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

COMMANDS = (
    "clipmotion.cli.tasks",
    "clipmotion.cli.label",
    "clipmotion.cli.demo",
    "clipmotion.cli.report",
    "clipmotion.cli.render_episode",
    "clipmotion.cli.grid",
    "clipmotion.cli.train",
    "clipmotion.cli.evaluate",
    "clipmotion.cli.collect",
    "clipmotion.cli.dataset",
    "clipmotion.cli.finetune",
    "clipmotion.cli.eval_model",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clipmotion",
        description="CLIP-Motion: reward robot actions by the abstract motion they follow.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    import clipmotion.experiments.agent_policy  # noqa: F401  (agent:RUN_DIR policies for collect, label, ...)

    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as e:
        message = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"clipmotion {args.command}: error: {message}", file=sys.stderr)
        return 2

