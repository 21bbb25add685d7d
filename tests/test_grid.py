"""The experiment grid: two tiny trials, in-process and on Ray, killed and restored."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from clipmotion.experiments.grid import GridConfig, Trial, check_models, run_folder, run_grid, trial_state

TINY = {
    "episode_steps": 50, "updates_per_episode": 2, "warmup_samples": 100, "batch_size": 32,
    "eval_episodes": 1, "eval_horizon": 60, "eval_early_steps": 30,
    "agent": {"hidden_dim": 32, "feature_dim": 16, "std_decay_samples": 300},
}  # fmt: skip
STEPS = 300


def grid(**overrides) -> GridConfig:
    values = dict(
        tasks=("button-press-v3",), rewards=("motion-state", "default"), seeds=(0,), steps=STEPS,
        eval_every=150, train=TINY,
    )  # fmt: skip
    values.update(overrides)
    return GridConfig(**values)


def metrics(out: Path, trial: Trial) -> str:
    return (run_folder(out, trial) / "metrics.csv").read_text()


def test_inprocess_grid_runs_and_skips_finished_trials(tmp_path):
    config = grid()
    result = run_grid(config, tmp_path, log=lambda _: None, progress=False)
    assert [t.name for t in result.ran] == ["button-press-v3/motion-state/seed0", "button-press-v3/default/seed0"]
    before = {t: metrics(tmp_path, t) for t in config.trials}
    for t in config.trials:
        rows = before[t].strip().splitlines()
        assert [r.split(",")[0] for r in rows[1:]] == ["0", "150", "300"]
        assert json.loads((run_folder(tmp_path, t) / "config.json").read_text())["reward"] == t.reward
    again = run_grid(config, tmp_path, log=lambda _: None, progress=False)
    assert again.ran == [] and len(again.skipped_finished) == 2
    assert {t: metrics(tmp_path, t) for t in config.trials} == before


def _cli(out: Path, backend: str) -> list[str]:
    return [
        sys.executable, "-m", "clipmotion.cli", "grid", "--tasks", "button-press-v3",
        "--rewards", "motion-state,default", "--seeds", "0", "--steps", str(STEPS), "--eval-every", "150",
        "--out", str(out), "--backend", backend, "--cpus-per-trial", "2", "--ray-num-cpus", "2",
        "--train", json.dumps(TINY),
    ]  # fmt: skip


@pytest.mark.slow  # a subprocess killed and restored; `make test` runs it (no -m filter)
@pytest.mark.parametrize("backend", ["inprocess", "ray"])
def test_killed_grid_restores_without_repeating_a_finished_trial(tmp_path, backend):
    config = grid(backend=backend)
    first, second = config.trials
    proc = subprocess.Popen(_cli(tmp_path, backend), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.time() + 240
        while trial_state(config, tmp_path, first) != "finished" or not run_folder(tmp_path, second).exists():
            assert proc.poll() is None, "the grid ended before it could be interrupted"
            assert time.time() < deadline, "first trial did not finish in time"
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the driver and, for Ray, its workers
        proc.wait()
    assert trial_state(config, tmp_path, second) != "finished"
    finished = metrics(tmp_path, first)
    mtime = (run_folder(tmp_path, first) / "metrics.csv").stat().st_mtime_ns
    done = subprocess.run(_cli(tmp_path, backend), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "1 finished · 1 to run" in done.stdout + done.stderr
    assert metrics(tmp_path, first) == finished
    assert (run_folder(tmp_path, first) / "metrics.csv").stat().st_mtime_ns == mtime
    rows = metrics(tmp_path, second).strip().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == ["0", "150", "300"], "each evaluation exactly once"


def test_missing_image_models_are_listed_before_training(tmp_path):
    config = grid(rewards=("motion-state", "motion-image", "zsrm"), models=str(tmp_path / "models"))
    problems = check_models(config)
    assert set(problems) == {Trial("button-press-v3", "motion-image", 0), Trial("button-press-v3", "zsrm", 0)}
    zsrm = problems[Trial("button-press-v3", "zsrm", 0)]
    assert "no model at" in zsrm and str(tmp_path / "models" / "button-press-v3" / "zsrm.safetensors") in zsrm
    progress = check_models(grid(rewards=("motion-image-progress",), models=str(tmp_path / "models")))
    [why] = progress.values()  # it scores with the task's motion-image checkpoint
    assert str(tmp_path / "models" / "button-press-v3" / "motion-image.safetensors") in why


def test_bad_grids():
    with pytest.raises(ValueError, match="unknown task"):
        grid(tasks=("nope-v3",))
    with pytest.raises(ValueError, match="seeds must not be empty"):
        grid(seeds=())
    with pytest.raises(ValueError, match=r"\['seed'\] are set per trial"):
        grid(train={**TINY, "seed": 3})


def test_a_fresh_clone_skips_committed_finished_trials(tmp_path):
    """A run folder with only config.json + metrics.csv (what git keeps of a trial) reaching
    the grid's samples is finished without any checkpoint; the other trial is trained."""
    done, todo = Trial("button-press-v3", "motion-state", 0), Trial("button-press-v3", "default", 0)
    config = grid()
    committed = run_folder(tmp_path / "clone", done)
    committed.mkdir(parents=True)
    (committed / "config.json").write_text(json.dumps(config._trial_dict(done)))
    (committed / "metrics.csv").write_text("samples,episodes,success_rate\n0,0,0.0\n150,3,0.0\n300,6,1.0\n")
    before = (committed / "metrics.csv").read_text()
    assert trial_state(config, tmp_path / "clone", done) == "finished"
    result = run_grid(config, tmp_path / "clone", log=lambda _: None, progress=False)
    assert result.skipped_finished == [done] and result.ran == [todo]
    assert (committed / "metrics.csv").read_text() == before
    assert sorted(p.name for p in committed.iterdir()) == ["config.json", "metrics.csv"]  # not retrained
    assert [r.split(",")[0] for r in metrics(tmp_path / "clone", todo).strip().splitlines()[1:]] == ["0", "150", "300"]
    # short of the target and without a checkpoint: rerun from scratch, the old folder kept aside
    (committed / "metrics.csv").write_text("samples,episodes,success_rate\n0,0,0.0\n150,3,0.0\n")
    assert trial_state(grid(rewards=("motion-state",)), tmp_path / "clone", done) == "stale"
