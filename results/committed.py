"""The run folders that git tracks, for the results scripts that rebuild a table from what is committed
(``seed-table.py``, ``image-scoreboard.py``): a folder counts when git tracks both its ``metrics.csv``
and its ``config.json``, so a trial that only ran here (its files ignored or never added) is never
counted, whatever ``ls`` shows.
"""

from __future__ import annotations

import subprocess
from pathlib import Path


def committed_runs(root: Path, folders: tuple[str, ...], task: str | None = None) -> list[Path]:
    """Run folders (``…/runs/TASK/…``, relative to ``root``) under ``folders`` with a tracked
    ``metrics.csv`` and ``config.json``; only ``task``'s where it is given."""
    out = subprocess.run(["git", "ls-files", "-z", "--", *folders], cwd=root, capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    files = set(out.split("\0"))
    marker = f"/runs/{task}/" if task else "/runs/"
    runs = sorted({Path(f).parent for f in files if f.endswith("/metrics.csv") and marker in f})
    return [r for r in runs if str(r / "config.json") in files]
