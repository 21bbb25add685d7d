"""Resume after a real ``kill -9``: every evaluation appears exactly once, and the run
continues exactly as an uninterrupted one."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from clipmotion.experiments.run_dir import RunDir
from clipmotion.experiments.trainer import Trainer
from test_train_loop import rows_without_time, tiny_config

CFG = dict(steps=600, eval_every=100, updates_per_episode=20)


@pytest.mark.slow  # a subprocess killed and resumed; `make test` runs it (no -m filter)
def test_resume_after_sigkill_has_each_evaluation_exactly_once(tmp_path: Path) -> None:
    cfg = tiny_config(**CFG)
    run_dir = tmp_path / "killed"
    RunDir.create(run_dir, cfg.to_dict())  # the child resumes this fresh run folder
    code = "import sys; from clipmotion.cli import main; sys.exit(main(sys.argv[1:]))"
    child = subprocess.Popen(
        [sys.executable, "-c", code, "train", "--resume", str(run_dir), "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    metrics = run_dir / "metrics.csv"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and child.poll() is None:
            if metrics.exists() and len(metrics.read_text().splitlines()) >= 1 + 3:  # rows at 0, 100, 200
                break
            time.sleep(0.02)
        assert child.poll() is None, f"the run ended before it could be killed: {child.stderr.read().decode()}"
        child.send_signal(signal.SIGKILL)
    finally:
        child.wait(30)
    assert child.returncode == -signal.SIGKILL
    rows_at_kill = len(metrics.read_text().splitlines()) - 1
    assert 3 <= rows_at_kill < 7  # killed mid-run

    leftover = run_dir / "checkpoints" / ".tmp-leftover"  # as a kill during a checkpoint write leaves it
    leftover.mkdir()
    (leftover / "agent.pt").write_bytes(b"half a file")
    trainer = Trainer.resume(run_dir)
    assert not leftover.exists()
    resumed_from = json.loads((trainer.run.latest_checkpoint() / "state.json").read_text())["samples"]
    assert 0 < resumed_from < 600
    trainer.train()
    trainer.close()
    samples = [int(r["samples"]) for r in RunDir.open(run_dir).read_metrics()]
    assert samples == list(range(0, 601, 100))  # each evaluation exactly once, none lost

    straight = Trainer.create(cfg, tmp_path / "straight")
    expected = straight.train()
    straight.close()
    got = RunDir.open(run_dir).read_metrics()
    assert [r["updates"] for r in got] == [str(r["updates"]) for r in expected]
    for mine, theirs in zip(rows_without_time(got), rows_without_time(expected), strict=True):
        for k, v in theirs.items():  # the CSV holds text; the resumed run repeats the uninterrupted one
            assert mine[k] == ("" if v is None else str(v)), (k, mine, theirs)


def test_an_extended_run_keeps_every_sample_like_an_uninterrupted_one(tmp_path: Path) -> None:
    # buffer_size 0 keeps every sample: a run extended from 300 to 400 samples must not
    # drop its oldest 100 to a 300-transition ring, and then equals a 400-sample run
    short = Trainer.create(tiny_config(steps=300), tmp_path / "short")
    short.train()
    short.close()
    extended = Trainer.resume(tmp_path / "short", steps=400)
    assert extended.buffer.capacity == 400 and len(extended.buffer) == 300
    extended_rows = extended.train()
    extended.close()
    whole = Trainer.create(tiny_config(steps=400), tmp_path / "whole")
    whole_rows = whole.train()
    whole.close()
    assert len(extended.buffer) == len(whole.buffer) == 400
    for column in ("obs", "action", "reward", "next_obs"):
        np.testing.assert_array_equal(getattr(extended.buffer, column), getattr(whole.buffer, column))
    assert rows_without_time(extended_rows) == rows_without_time(whole_rows)


@pytest.mark.parametrize("reward", ["motion-state", "motion-progress"])
def test_evaluating_more_often_does_not_change_training(tmp_path: Path, reward: str) -> None:
    # an evaluation acts in its own env with the deterministic policy: it must not draw on the
    # exploration noise, the replay RNG or the update generator, so the rows that two runs share
    # (and the final weights) are the same however often they evaluate
    runs = {}
    for every in (100, 300):
        trainer = Trainer.create(tiny_config(steps=600, eval_every=every, reward=reward), tmp_path / f"every{every}")
        rows = trainer.train()
        runs[every] = ({r["samples"]: r for r in rows_without_time(rows)}, trainer.agent.actor_state())
        trainer.close()
    often, rare = runs[100], runs[300]
    assert sorted(rare[0]) == [0, 300, 600] and len(often[0]) == 7
    for samples, row in rare[0].items():
        assert often[0][samples] == row, samples
    for name, weight in rare[1].items():
        assert np.array_equal(often[1][name].numpy(), weight.numpy()), name
