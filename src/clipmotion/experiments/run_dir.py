"""The run folder: resolved config, metrics CSV, TensorBoard scalars, atomic checkpoints.

::

    RUN_DIR/
      config.json                  the resolved TrainConfig (repeat the run from it)
      metrics.csv                  one row per evaluation
      tb/                          TensorBoard scalars (charts/…, losses/…)
      checkpoints/
        latest                     name of the newest complete checkpoint
        ckpt-000050000/
          agent.pt                 networks, optimisers, torch RNG (torch.load(weights_only=True))
          state.json               step counters, metrics rows, numpy RNG states
          replay.npz               the replay buffer (only in the newest ``keep_replay``)
          reward-<worker>.pt       an image reward's on-policy refresh state (fine-tuned weights,
                                   pool …; only for a refreshing reward, and only where replay.npz is)

Every file is written to a temporary name and renamed into place, and a checkpoint folder
is renamed into place only when complete, so a ``kill -9`` leaves either the old or the
new checkpoint, never half of one.
"""

from __future__ import annotations

import csv
import io
import json
import os
import pickle
import shutil
import tempfile
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import torch

from clipmotion.errors import UserError
from clipmotion.files import atomic_write, atomic_write_json

CONFIG = "config.json"
METRICS = "metrics.csv"
CHECKPOINTS = "checkpoints"
LATEST = "latest"
AGENT, STATE, REPLAY = "agent.pt", "state.json", "replay.npz"
REWARD_STATE = "reward-{worker}.pt"
"""A sampler worker's refresh state (:meth:`clipmotion.vision.refresh.Refresher.state_dict`)."""
T = TypeVar("T")


class NotARunError(ValueError):
    """A path that is not a clipmotion run folder."""


class CheckpointError(UserError):
    """A checkpoint file that is missing or cannot be read; the message names the file and the fault."""


# what a damaged file raises: torch's zip reader (RuntimeError), pickle, json, numpy's npz
_READ_ERRORS = (OSError, EOFError, ValueError, KeyError, TypeError, RuntimeError, zipfile.BadZipFile,
                pickle.UnpicklingError, zlib.error)  # fmt: skip


def read_checkpoint_file(path: Path, read: Callable[[Path], T]) -> T:
    """``read(path)`` of one file of a checkpoint; any failure is a :class:`CheckpointError` naming it."""
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return read(path)
    except _READ_ERRORS as e:
        detail = str(e).strip().splitlines()[0] if str(e).strip() else "no detail"
        raise CheckpointError(f"{path}: damaged, cannot be read ({type(e).__name__}: {detail})") from e


def load_reward_state(path: Path) -> dict[str, Any]:
    """One ``reward-<worker>.pt``: the refresh state of an image reward (read with ``weights_only``)."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: holds a {type(state).__name__}, not a refresh state")
    return state


def load_refreshed_weights(model: Any, checkpoint: Path) -> None:
    """Give an image reward that fine-tunes itself in training (``refresh_steps > 0``) the weights its
    sampler scored with when ``checkpoint`` was written (worker 0's ``reward-0.pt``), in place of the
    ones it started from: the stage its agent observes came from them. Anything else is left as it is;
    a missing or damaged file is a :class:`CheckpointError` that names it."""
    if not getattr(model, "fine_tunes", False):
        return
    file = Path(checkpoint) / REWARD_STATE.format(worker=0)
    state = read_checkpoint_file(file, load_reward_state)
    try:
        model.load_refreshed_weights(state)
    except ValueError as e:
        raise CheckpointError(f"{file}: {e}") from None


class MetricsError(ValueError):
    """A ``metrics.csv`` that cannot be read; the message names the file (and the line)."""


def read_metrics(path: str | Path, require: tuple[str, ...] = ()) -> list[dict[str, str]]:
    """The rows of a ``metrics.csv`` as dicts of strings; ``[]`` when the file does not exist.

    The one reader of metrics files (:class:`RunDir`, the grid, the report and the demo call
    it). ``require`` names columns the header must have; a row with more or fewer fields
    than the header is a :class:`MetricsError` naming the file and line.
    """
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        columns = reader.fieldnames or []
        missing = [c for c in require if c not in columns]
        if missing:
            need = " and ".join(repr(c) for c in require)
            raise MetricsError(f"{path}: needs columns {need}, has {columns}")
        rows = []
        for row in reader:
            if None in row or None in row.values():
                raise MetricsError(
                    f"{path}: line {reader.line_num}: {len(columns)} columns in the header, another number in this row"
                )
            rows.append(row)
    return rows


def checkpoint_name(samples: int) -> str:
    return f"ckpt-{samples:09d}"


class RunDir:
    """Paths and atomic writes of one run folder."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    @property
    def config_path(self) -> Path:
        return self.path / CONFIG

    @property
    def metrics_path(self) -> Path:
        return self.path / METRICS

    @property
    def tb_path(self) -> Path:
        return self.path / "tb"

    @property
    def checkpoints(self) -> Path:
        return self.path / CHECKPOINTS

    @classmethod
    def create(cls, path: str | Path, config: dict[str, Any]) -> RunDir:
        run = cls(path)
        if run.config_path.exists():
            raise ValueError(
                f"{run.path} already holds a run; resume it with --resume {run.path} or choose another --out"
            )
        run.checkpoints.mkdir(parents=True, exist_ok=True)
        atomic_write_json(run.config_path, config)
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        run = cls(path)
        if not run.path.is_dir():
            raise NotARunError(f"run folder {run.path} does not exist")
        if not run.config_path.is_file():
            raise NotARunError(f"{run.path} is not a clipmotion run folder (it has no {CONFIG})")
        return run

    def read_config(self) -> dict[str, Any]:
        try:
            return json.loads(self.config_path.read_text())
        except json.JSONDecodeError as e:
            raise NotARunError(f"{self.config_path} is not valid JSON: {e}") from e

    # ---------------------------------------------------------------- metrics
    def write_metrics(self, rows: list[dict[str, Any]]) -> None:
        """Rewrite the whole CSV atomically (a few dozen rows): it always equals ``rows``."""
        if not rows:
            self.metrics_path.unlink(missing_ok=True)
            return
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write(self.metrics_path, buf.getvalue().encode())

    def read_metrics(self) -> list[dict[str, str]]:
        return read_metrics(self.metrics_path)

    # ------------------------------------------------------------ checkpoints
    def save_checkpoint(
        self,
        samples: int,
        agent_state: dict,
        state: dict[str, Any],
        save_replay: Any,
        keep_replay: int = 1,
        reward_states: list[dict[str, Any] | None] | None = None,
    ) -> Path:
        """Write ``ckpt-<samples>/`` atomically, point ``latest`` at it, prune old replay buffers.

        ``save_replay(path)`` writes the replay buffer; ``reward_states`` (one per sampler worker,
        ``None`` for a worker without one) go to ``reward-<worker>.pt`` and are pruned with it.
        """
        final = self.checkpoints / checkpoint_name(samples)
        tmp = Path(tempfile.mkdtemp(dir=self.checkpoints, prefix=".tmp-"))
        try:
            torch.save(agent_state, tmp / AGENT)
            (tmp / STATE).write_text(json.dumps(state))
            save_replay(tmp / REPLAY)
            for worker, reward_state in enumerate(reward_states or []):
                if reward_state is not None:
                    torch.save(reward_state, tmp / REWARD_STATE.format(worker=worker))
            for f in tmp.iterdir():
                with open(f, "rb") as fh:
                    os.fsync(fh.fileno())
            if final.exists():  # a checkpoint of the same step from a run killed before `latest` moved
                shutil.rmtree(final)
            os.rename(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        atomic_write(self.checkpoints / LATEST, final.name.encode())
        for old in self.list_checkpoints()[:-keep_replay] if keep_replay > 0 else self.list_checkpoints():
            (old / REPLAY).unlink(missing_ok=True)
            for reward_file in old.glob(REWARD_STATE.format(worker="*")):
                reward_file.unlink()
        return final

    def remove_partial_checkpoints(self) -> list[Path]:
        """Delete temporary folders of checkpoints a killed run did not finish writing."""
        partial = sorted(self.checkpoints.glob(".tmp-*")) if self.checkpoints.is_dir() else []
        for p in partial:
            shutil.rmtree(p, ignore_errors=True)
        return partial

    def list_checkpoints(self) -> list[Path]:
        """Complete checkpoints, oldest first."""
        if not self.checkpoints.is_dir():
            return []
        return sorted(p for p in self.checkpoints.glob("ckpt-*") if (p / STATE).is_file() and (p / AGENT).is_file())

    def latest_checkpoint(self) -> Path | None:
        pointer = self.checkpoints / LATEST
        if pointer.is_file():
            path = self.checkpoints / pointer.read_text().strip()
            if (path / STATE).is_file():
                return path
        found = self.list_checkpoints()
        return found[-1] if found else None

    def resolve_checkpoint(self, which: str | None) -> Path:
        """``None`` → latest; a sample count (``50000``) or a checkpoint folder name."""
        if which is None:
            path = self.latest_checkpoint()
            if path is None:
                raise ValueError(f"run {self.path} has no checkpoint yet")
            return path
        name = checkpoint_name(int(which)) if which.isdigit() else which
        path = self.checkpoints / name
        if not (path / AGENT).is_file():
            known = ", ".join(p.name for p in self.list_checkpoints()) or "none"
            raise ValueError(f"run {self.path} has no checkpoint {which!r}; checkpoints: {known}")
        return path


def load_checkpoint(path: Path, require: tuple[str, ...] = ("samples",)) -> tuple[dict, dict[str, Any]]:
    """``(agent_state, state)`` of a checkpoint folder, without unpickling arbitrary objects.

    A damaged or missing ``agent.pt`` or ``state.json``, or a ``state.json`` without one of
    the keys ``require``, is a :class:`CheckpointError` that names the file.
    """
    agent_state = read_checkpoint_file(path / AGENT, lambda p: torch.load(p, map_location="cpu", weights_only=True))
    if not isinstance(agent_state, dict):
        raise CheckpointError(f"{path / AGENT}: holds a {type(agent_state).__name__}, not the agent's state dict")
    state = read_checkpoint_file(path / STATE, lambda p: json.loads(p.read_text()))
    if not isinstance(state, dict):
        raise CheckpointError(f"{path / STATE}: holds a {type(state).__name__}, not a JSON object")
    missing = [k for k in require if k not in state]
    if missing:
        has = ", ".join(state) or "nothing"
        raise CheckpointError(f"{path / STATE}: no {', '.join(map(repr, missing))} (it has {has})")
    return agent_state, state
