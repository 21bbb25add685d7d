"""The command line, run as a user would."""

import json
import subprocess
import sys

import pytest

from clipmotion.cli import main


def test_tasks_lists_the_six_with_their_motions(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    assert "drawer-open-v3         reach the drawer handle → hook the drawer handle → pull the drawer handle" in out
    assert len([line for line in out.splitlines() if line.strip()]) >= 6


def test_label_text_shows_timeline_and_summary(capsys):
    assert main(["label", "--task", "pick-place-v3", "--policy", "expert", "--episodes", "1", "--seed", "0"]) == 0
    out = capsys.readouterr().out
    assert "reach×" in out and "→ grasp×" in out and "→ move×" in out and "→ goal×" in out
    assert "agreement 100.0%" in out


def test_label_json_document_fields(capsys):
    assert main(["label", "--task", "window-close-v3", "--policy", "random", "--episodes", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["task"]["motions"] == ["reach", "push", "goal"]
    assert len(doc["episodes"]) == 2
    for ep in doc["episodes"]:
        assert len(ep["labels"]) == len(ep["success"]) == len(ep["reward"]) == 100
        assert all(0 <= x <= 3 for x in ep["labels"])
        assert ep["reward"] == [round(x / 3, 6) for x in ep["labels"]]
        assert set(ep["success"]) <= {0, 1}
    s = doc["summary"]
    for key in ("goal_success_agreement", "goal_precision", "goal_recall"):
        assert 0.0 <= s[key] <= 1.0
    assert abs(sum(s["label_fractions"].values()) - 1.0) < 1e-9


@pytest.mark.parametrize(
    "argv, message",
    [
        (["label", "--task", "fly-v3"], "unknown task 'fly-v3'; known tasks: basketball-v3, bin-picking-v3, box-close"),
        (["label", "--task", "pick-place-v3", "--episodes", "0"], "episodes must be >= 1"),
        (["label", "--task", "pick-place-v3", "--policy", "scripted"], "neither expert, noisy, random nor a training"),
    ],
)
def test_bad_input_is_one_clear_line_and_status_2(argv, message):
    proc = subprocess.run([sys.executable, "-m", "clipmotion.cli", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_label_a_trained_agent_from_its_run_folder(tmp_path, capsys):
    """``--policy RUN_DIR`` labels the episodes of the agent saved in that run."""
    from clipmotion.agents import DDPGAgent, DDPGConfig
    from clipmotion.experiments.run_dir import RunDir
    from clipmotion.experiments.trainer import TrainConfig

    cfg = TrainConfig(task="button-press-v3", agent=DDPGConfig(hidden_dim=16, feature_dim=8))
    run = RunDir.create(tmp_path / "run", cfg.to_dict())
    agent = DDPGAgent(39, 4, cfg.agent, seed=0)
    run.save_checkpoint(100, agent.state_dict(), {"samples": 100}, lambda p: p.write_bytes(b""))
    argv = ["label", "--task", "button-press-v3", "--policy", str(tmp_path / "run"), "--episodes", "1", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["policy"] == f"agent:{tmp_path / 'run'}"
    assert len(doc["episodes"][0]["labels"]) == 100


def test_reward_options_from_the_command_line_arrive_typed():
    from clipmotion.cli import build_parser
    from clipmotion.cli.train import config_from_args

    args = build_parser().parse_args(
        ["train", "--task", "pick-place-v3", "--reward", "motion-progress", "--out", "r",
         "--reward-option", "scale=0.1", "--reward-option", "grip_gated=true", "--reward-option", "refresh_every=500",
         "--reward-option", "model=runs/pp.safetensors", "--reward-option", "note=two words"]
    )  # fmt: skip
    options = config_from_args(args).reward_options
    assert options == {"scale": 0.1, "grip_gated": True, "refresh_every": 500, "model": "runs/pp.safetensors",
                       "note": "two words"}  # fmt: skip
    assert type(options["refresh_every"]) is int
