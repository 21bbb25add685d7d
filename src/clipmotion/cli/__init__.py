"""The ``clipmotion`` command line: one module per subcommand.

Each module in :data:`COMMANDS` defines ``register(subparsers)``, which adds its parser
and sets ``func`` (``args -> exit code``). Errors a user can fix (unknown task, bad
spec, bad argument: :class:`~clipmotion.errors.UserError`, ``ValueError``,
``FileNotFoundError``) are printed as one line and exit with status 2; any other exception
is a bug and keeps its traceback. Output piped into a reader that stops early
(``clipmotion dataset info DIR | head``) ends the command quietly.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from clipmotion.errors import UserError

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
    "clipmotion.cli.train_potential",
    "clipmotion.cli.infer_spec",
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
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before anything imports mujoco
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a reader that closed the pipe shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        # the Python docs' recipe (library/signal.html, "Note on SIGPIPE"): no more output,
        # and nothing left to flush at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except (UserError, ValueError, FileNotFoundError) as e:
        print(f"clipmotion {args.command}: error: {e}", file=sys.stderr)
        return 2
