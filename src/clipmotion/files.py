"""The one atomic file writer: every file the package writes goes through :func:`atomic_write`.

The data go to a temporary file in the target's folder (``.NAME.XXXXXXXX.tmp``, or the
given suffix for writers that choose the format by it), are fsync'd to disk, and the file
is renamed over the target. A crash or ``kill -9`` mid-write leaves the old file or the
new one, never half of one; a writer that raises leaves no temporary file behind.

Any layer may use it: this module imports nothing of the package.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

MODE = 0o644
"""Permissions of a written file (``mkstemp`` makes its file private)."""


@contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed over ``path`` when the block ends.

    >>> with atomic_path("shard.h5") as tmp:                       # doctest: +SKIP
    ...     with h5py.File(tmp, "w") as f: ...
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, MODE)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write(path: str | Path, data: bytes | str | Callable[[Path], Any], suffix: str = ".tmp") -> None:
    """Write ``path`` atomically: ``bytes``, text (UTF-8), or ``write(tmp_path)`` for writers
    that need a path of their own (h5py, safetensors, ``torch.save``, PIL)."""
    with atomic_path(path, suffix) as tmp:
        if callable(data):
            data(tmp)
        elif isinstance(data, str):
            tmp.write_text(data, encoding="utf-8")
        else:
            tmp.write_bytes(data)


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """``obj`` as indented JSON with a final newline, written with :func:`atomic_write`."""
    atomic_write(path, json.dumps(obj, indent=1) + "\n")
