"""The trial scripts under ``results/`` build the command their README quotes.

``results/image-100k/run.sh`` composes each arm's reward options from parts (threshold, stage rule,
fine-tuning); a fake CLIPMOTION that prints its arguments and fails stands in for the real one, so
the script stops before it trains, writes a wall time or commits anything.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def fake_cli(tmp_path) -> Path:
    cli = tmp_path / "clipmotion"
    cli.write_text('#!/bin/bash\nprintf "%s\\n" "$@"\nexit 1\n')
    cli.chmod(0o755)
    return cli


def run_sh(fake_cli: Path, results: Path, task: str, reward: str, arm: str, seed: int = 0):
    return subprocess.run(
        ["bash", "results/image-100k/run.sh", str(fake_cli), task, reward, arm, str(seed)],
        cwd=REPO, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin", "RESULTS": str(results)},
    )  # fmt: skip


def options(stdout: str) -> dict[str, str]:
    """The ``--reward-option key=value`` pairs of the printed command line, and ``--out``."""
    args = stdout.splitlines()
    found = dict(a.split("=", 1) for p, a in zip(args[:-1], args[1:], strict=True) if p == "--reward-option")
    return {**found, "out": args[args.index("--out") + 1]}


def test_gate_confirm_arms_take_the_streak_from_their_name(fake_cli, tmp_path):
    """gate-confirm3-refresh: the gate of the committed calibration, advance=next, 3 in a row, the
    motion model fine-tuned; in its own folder. Nothing is written when the trial fails."""
    done = run_sh(fake_cli, tmp_path / "res", "drawer-open-v3", "motion-image-progress", "gate-confirm3-refresh", 2)
    assert done.returncode == 1, done.stderr
    got = options(done.stdout)
    gate = json.loads((REPO / "results/image-gate/drawer-open-v3-gate.json").read_text())["gates"][0]["thresholds"]
    chosen = REPO / "results/vision-agents/drawer-open-v3/confident-motion-image-eval/metrics.json"
    assert json.loads(got["gate"]) == gate
    assert float(got["min_confidence"]) == json.loads(chosen.read_text())["min_confidence"]["value"]
    assert (got["confirm"], got["advance"], got["refresh_steps"], got["refresh_lr"]) == ("3", "next", "100", "1e-4")
    assert got["potential"] == "models/agents/drawer-open-v3/potential.safetensors"
    assert got["out"] == f"{tmp_path}/res/gate-confirm3-refresh/runs/drawer-open-v3/motion-image-progress/seed2"
    assert not (tmp_path / "res").exists()  # no wall time for a trial that did not finish

    plain = options(run_sh(fake_cli, tmp_path, "drawer-open-v3", "motion-image-progress", "gate-confirm").stdout)
    assert (plain["confirm"], plain["refresh_steps"]) == ("5", "0") and "refresh_lr" not in plain


def test_pairs_arms_read_the_potential_trained_with_the_step_term(fake_cli, tmp_path):
    """gate-confirm-pairs: gate-confirm's options on potential-pairs, with the gate that its training
    wrote (committed), not the plain potential's; in its own folder. A -pairs arm needs a potential."""
    task = "push-back-v3"
    got = options(run_sh(fake_cli, tmp_path, task, "motion-image-progress", "gate-confirm-pairs", 1).stdout)
    folder = REPO / "results/vision-agents" / task
    pairs, plain = (json.loads((folder / f"{n}-metrics.json").read_text()) for n in ("potential-pairs", "potential"))
    assert json.loads(got["gate"]) == pairs["gate"]["thresholds"] != plain["gate"]["thresholds"]
    assert got["potential"] == f"models/agents/{task}/potential-pairs.safetensors"
    chosen = json.loads((folder / "confident-motion-image-eval/metrics.json").read_text())["min_confidence"]["value"]
    assert float(got["min_confidence"]) == chosen
    assert (got["confirm"], got["advance"], got["refresh_steps"]) == ("5", "next", "0")
    assert got["out"] == f"{tmp_path}/gate-confirm-pairs/runs/{task}/motion-image-progress/seed1"
    bad = run_sh(fake_cli, tmp_path, task, "motion-image", "measure-pairs")
    assert bad.returncode == 2 and "with -pairs" in bad.stderr


def test_psi_arms_fine_tune_the_potential_too(fake_cli, tmp_path):
    """gate-confirm3-refresh-pairs-psi: gate-confirm3-refresh-pairs's options (the step-term potential and
    its gate, the motion model fine-tuned) plus psi-hat's refresh; without -psi there is none. -psi is a
    potential or gate arm's suffix only."""
    task = "push-back-v3"
    psi = options(run_sh(fake_cli, tmp_path, task, "motion-image-progress", "gate-confirm3-refresh-pairs-psi").stdout)
    plain = options(run_sh(fake_cli, tmp_path, task, "motion-image-progress", "gate-confirm3-refresh-pairs").stdout)
    assert (psi["potential_refresh_steps"], psi["potential_refresh_lr"]) == ("100", "1e-4")
    assert {k: v for k, v in psi.items() if not k.startswith("potential_refresh_") and k != "out"} == {
        k: v for k, v in plain.items() if k != "out"}  # fmt: skip
    assert psi["potential"] == f"models/agents/{task}/potential-pairs.safetensors" and psi["refresh_steps"] == "100"
    assert psi["out"] == f"{tmp_path}/gate-confirm3-refresh-pairs-psi/runs/{task}/motion-image-progress/seed0"
    assert not any(k.startswith("potential_refresh_") for k in plain)
    bad = run_sh(fake_cli, tmp_path, task, "motion-image", "measure-psi")
    assert bad.returncode == 2 and "-pairs and/or -psi" in bad.stderr


@pytest.mark.parametrize(
    ("arm", "present", "absent"),
    [
        ("measure", {"refresh_steps": "0"}, ("min_confidence", "potential", "gate")),
        ("refresh-often", {"refresh_steps": "20", "refresh_every": "2000"}, ("min_confidence",)),
        ("adaptive-refresh", {"refresh_steps": "100", "refresh_confidence": "true"}, ("potential", "advance")),
        ("stages-next", {"advance": "next", "refresh_steps": "0"}, ("potential", "gate", "confirm")),
        ("gate-next-refresh", {"advance": "next", "refresh_steps": "100"}, ("confirm",)),
    ],
)
def test_each_arm_gets_its_own_options(fake_cli, tmp_path, arm, present, absent):
    reward = "motion-image-progress" if arm.startswith(("stages", "gate")) else "motion-image"
    got = options(run_sh(fake_cli, tmp_path, "drawer-open-v3", reward, arm).stdout)
    assert {k: got.get(k) for k in present} == present
    assert not set(absent) & set(got)


def test_unknown_arms_and_mismatched_rewards_are_refused(fake_cli, tmp_path):
    bad = run_sh(fake_cli, tmp_path, "drawer-open-v3", "motion-image", "gate-confirm-often")
    assert bad.returncode == 2 and "ARM must be measure," in bad.stderr and "gate-confirmM-refresh" in bad.stderr
    wrong = run_sh(fake_cli, tmp_path, "drawer-open-v3", "motion-image", "gate-next")
    assert wrong.returncode == 2 and "motion-image-progress reward's arm" in wrong.stderr


def test_continuing_a_trial_needs_its_checkpoint(fake_cli, tmp_path):
    """results/image-200k/continue.sh refuses a folder outside the image results and one whose
    checkpoints are gone, before it copies anything."""
    cont = ["bash", "results/image-200k/continue.sh", str(fake_cli)]
    outside = subprocess.run([*cont, str(tmp_path)], cwd=REPO, capture_output=True, text=True)
    assert outside.returncode == 2 and "must be a run folder under results/image-100k" in outside.stderr
    gone = "results/image-100k/measure/runs/drawer-open-v3/zsrm/seed0"  # committed; its checkpoints are not
    assert (REPO / gone / "metrics.csv").exists() and not (REPO / gone / "checkpoints").exists()
    missing = subprocess.run([*cont, gone], cwd=REPO, capture_output=True, text=True)
    assert missing.returncode == 2 and "no checkpoints/latest" in missing.stderr
    assert not (REPO / "results/image-200k/measure/runs/drawer-open-v3").exists()


def option_trial(fake_cli: Path, out: Path, option: str, reward: str = "motion-progress") -> list[str]:
    """The train command ``results/option-trial.sh`` builds (the fake CLI prints it and fails: no commit)."""
    done = subprocess.run(
        ["bash", "results/option-trial.sh", str(out), option, "pick-place-v3", "0", "500000", reward],
        cwd=REPO, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin", "CLIPMOTION": str(fake_cli)},
    )  # fmt: skip
    assert done.returncode == 1 and done.stdout.startswith("train\n"), done.stderr
    return done.stdout.splitlines()


def flag_values(args: list[str], flag: str) -> list[str]:
    return [a for p, a in zip(args[:-1], args[1:], strict=True) if p == flag]


def test_option_trial_keeps_the_grid_agent_unless_an_option_replaces_it(fake_cli, tmp_path):
    """results/option-trial.sh: reward options pass through; an agent option replaces the grid's value of
    that field (results/width-500k: hidden 256) rather than being given beside it."""
    plain = option_trial(fake_cli, tmp_path, "stage_pay=1")
    assert flag_values(plain, "--reward-option") == ["stage_pay=1"]
    assert sorted(flag_values(plain, "--agent")) == ["hidden_dim=128", "n_step=3", "std_decay_samples=100000"]
    assert flag_values(plain, "--buffer-size") == ["100000"] and "--counterfactual-stages" not in plain
    wide = option_trial(fake_cli, tmp_path, "agent.hidden_dim=256", "default")
    assert sorted(flag_values(wide, "--agent")) == ["hidden_dim=256", "n_step=3", "std_decay_samples=100000"]
    assert flag_values(wide, "--reward") == ["default"]


def test_option_trial_counterfactual_stages_keep_the_grid_window_per_lane(fake_cli, tmp_path):
    """results/crm-500k: the buffer holds the newest 100K samples once per stage, 5 lanes on pick-place."""
    crm = option_trial(fake_cli, tmp_path, "counterfactual_stages=true")
    assert "--counterfactual-stages" in crm and flag_values(crm, "--buffer-size") == ["500000"]
    assert flag_values(crm, "--reward-option") == []


def test_option_trial_takes_a_scripted_warm_up(fake_cli, tmp_path):
    """results/warmup-500k: ``warmup_policy=noisy`` is the trainer's flag, not a reward option."""
    warm = option_trial(fake_cli, tmp_path, "warmup_policy=noisy", "default")
    assert flag_values(warm, "--warmup-policy") == ["noisy"] and flag_values(warm, "--reward-option") == []
    assert flag_values(warm, "--buffer-size") == ["100000"] and flag_values(warm, "--warmup") == ["5000"]
