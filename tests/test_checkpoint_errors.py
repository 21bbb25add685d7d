"""Errors for people: a damaged checkpoint file is named, ``--resume`` falls back past it,
``evaluate`` says it in one line; piped output that is cut short ends quietly; only
UserError (and ValueError) are exit 2, a KeyError is a bug with its traceback."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from clipmotion.cli import main
from clipmotion.errors import UserError
from clipmotion.experiments.run_dir import AGENT, REPLAY, STATE, CheckpointError, RunDir, checkpoint_name
from clipmotion.experiments.trainer import LoadedCheckpoint, Trainer
from test_train_loop import tiny_config


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished tiny run with checkpoints at 0, 100 and 200 samples, each with its replay buffer."""
    out = tmp_path_factory.mktemp("trained") / "run"
    trainer = Trainer.create(tiny_config(steps=200, keep_replay=3), out)
    trainer.train()
    trainer.close()
    assert [p.name for p in RunDir.open(out).list_checkpoints()] == [checkpoint_name(s) for s in (0, 100, 200)]
    return out


def damaged_copy(trained: Path, tmp_path: Path, name: str, samples: int = 200) -> tuple[Path, Path]:
    """A copy of the run whose checkpoint at ``samples`` has file ``name`` cut to half its size."""
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    path = run / "checkpoints" / checkpoint_name(samples) / name
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return run, path


@pytest.mark.parametrize("name", [AGENT, STATE, REPLAY])
def test_a_truncated_checkpoint_file_is_a_named_error(trained: Path, tmp_path: Path, name: str) -> None:
    run, path = damaged_copy(trained, tmp_path, name)
    with pytest.raises(CheckpointError, match=rf"^{path}: damaged, cannot be read \(\w+") as info:
        LoadedCheckpoint.read(path.parent)
    assert isinstance(info.value, UserError)


@pytest.mark.parametrize("name", [AGENT, STATE, REPLAY])
def test_resume_skips_a_damaged_checkpoint_for_the_newest_that_loads(trained: Path, tmp_path: Path, name: str) -> None:
    run, _ = damaged_copy(trained, tmp_path, name)
    with pytest.warns(UserWarning, match=rf"skipping checkpoint {checkpoint_name(200)}: .*{name}: damaged"):
        trainer = Trainer.resume(run)
    try:
        assert trainer.samples == 100 and [int(r["samples"]) for r in trainer.rows] == [0, 100]
    finally:
        trainer.close()


def test_a_state_without_a_key_is_named(trained: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    state = run / "checkpoints" / checkpoint_name(200) / STATE
    state.write_text(state.read_text().replace('"agent_noise"', '"agent_noize"'))
    with pytest.raises(CheckpointError, match=rf"^{state}: no 'agent_noise' \(it has samples, "):
        LoadedCheckpoint.read(state.parent)


def test_resume_when_no_checkpoint_loads(trained: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    for ckpt in RunDir.open(run).list_checkpoints():
        (ckpt / AGENT).write_bytes(b"")
    with pytest.warns(UserWarning, match="skipping checkpoint"):  # noqa: PT031
        with pytest.raises(CheckpointError, match=rf"run {run}: no checkpoint can be resumed from: .*{AGENT}"):
            Trainer.resume(run)


def test_evaluate_on_a_damaged_agent_says_so_in_one_line(
    trained: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run, path = damaged_copy(trained, tmp_path, AGENT)
    assert main(["evaluate", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"clipmotion evaluate: error: {path}: damaged, cannot be read (")
    assert err.count("\n") == 1 and "Traceback" not in err


def test_a_key_error_is_a_bug_not_a_user_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import clipmotion.cli.tasks as tasks_cli

    def broken(args: object) -> int:
        return {}["missing"]

    monkeypatch.setattr(tasks_cli, "run", broken)
    with pytest.raises(KeyError, match="missing"):
        main(["tasks"])


def test_output_into_a_closed_pipe_ends_quietly() -> None:
    """``clipmotion tasks | head -0``: the reader is gone before the first write."""
    code = "import sys; from clipmotion.cli import main; sys.exit(main(['tasks']))"
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert child.stdout is not None and child.stderr is not None
    child.stdout.close()  # before the child has imported anything, let alone printed
    err = child.stderr.read().decode()
    child.wait(60)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert child.returncode == 1
