"""The sections of a per-run report (``stage-trace.md``, ``gripper-probe.md``): one ``## RUN_DIR …``
section per run, made from the run's git-ignored checkpoints where it still has them, and kept from
the report as committed where it does not (a fresh clone, or a machine that lost them): a section
is all that is left of those checkpoints, and the same final agent would give it again.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from clipmotion.files import atomic_write


def committed_sections(path: Path) -> dict[str, list[str]]:
    """``RUN_DIR -> lines`` of every ``## RUN_DIR …`` section of ``path`` (none if it does not exist)."""
    sections: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in path.read_text().splitlines() if path.is_file() else []:
        if line.startswith("## "):
            current = sections.setdefault(line[3:].split(" ", 1)[0], [])
        if current is not None:
            current.append(line)
    for lines in sections.values():  # each as the script made it: ending with an empty line
        if lines[-1]:
            lines.append("")
    return sections


def run_sections(out: Path, runs: list[Path], make: Callable[[Path], list[str]]) -> list[str]:
    """The sections of ``runs`` in order: ``make(run)`` where the run has checkpoints, else its
    section of ``out`` as it is; a run with neither is left out, with a note on stderr."""
    old = committed_sections(out)
    body: list[str] = []
    for run in runs:
        if (run / "checkpoints").is_dir():
            body += make(run)
        elif str(run) in old:
            body += old[str(run)]
        else:
            print(f"{out.name}: {run} has no checkpoints and no section yet: left out", file=sys.stderr)
    return body


def write(out: Path, head: list[str], body: list[str]) -> None:
    """``out`` = ``head`` + ``body``, written atomically (:func:`clipmotion.files.atomic_write`)."""
    atomic_write(out, "\n".join(head + body) + "\n")
    print(f"wrote {out}")
