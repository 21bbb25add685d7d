"""The one atomic writer: whole files or none, on disk before the rename, no leftovers."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from clipmotion import files
from clipmotion.files import atomic_path, atomic_write, atomic_write_json


def test_writes_bytes_text_json_and_through_a_writer(tmp_path: Path) -> None:
    atomic_write(tmp_path / "a.bin", b"\x00\x01")
    atomic_write(tmp_path / "b.txt", "grüß\n")
    atomic_write_json(tmp_path / "c.json", {"k": [1, 2]})
    atomic_write(tmp_path / "d.gif", lambda tmp: tmp.write_bytes(tmp.suffix.encode()), suffix=".gif")
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "b.txt").read_text(encoding="utf-8") == "grüß\n"
    assert (tmp_path / "c.json").read_text() == '{\n "k": [\n  1,\n  2\n ]\n}\n'
    assert json.loads((tmp_path / "c.json").read_text()) == {"k": [1, 2]}
    assert (tmp_path / "d.gif").read_bytes() == b".gif"  # the writer saw the suffix it asked for
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.txt", "c.json", "d.gif"]
    assert all(stat.S_IMODE(p.stat().st_mode) == files.MODE for p in tmp_path.iterdir())


def test_the_data_are_synced_before_the_rename(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    events: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(files.os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(files.os, "replace", lambda a, b: (events.append("replace"), real_replace(a, b))[1])
    atomic_write(tmp_path / "x", b"data")
    assert events == ["fsync", "replace"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "manifest.json"
    atomic_write(target, "old")

    def half_then_fail(tmp: Path) -> None:
        tmp.write_text("ne")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, half_then_fail)
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_text("new")
        raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.json"]
