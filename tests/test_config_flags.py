"""CLI flags generated from the config dataclasses: one flag per field, help from its docstring, defaults once."""

from __future__ import annotations

import argparse
from dataclasses import MISSING, fields

import pytest

from clipmotion.cli import build_parser
from clipmotion.cli.config_flags import field_docs
from clipmotion.cli.train import config_from_args
from clipmotion.experiments.grid import GridConfig
from clipmotion.experiments.trainer import TrainConfig


def _sub(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def test_field_docs_reads_the_docstring_under_each_field() -> None:
    docs = field_docs(TrainConfig)
    assert docs["steps"] == "Environment samples to collect."
    assert docs["render_size"].startswith("Frame size for image reward models") and "(128)." in docs["render_size"]
    assert set(docs) == {f.name for f in fields(TrainConfig)}  # every field has one


def test_every_scalar_train_field_is_a_flag_with_its_docstring_and_default_in_the_help() -> None:
    p = _sub("train")
    by_dest = {a.dest: a for a in p._actions}
    for f in fields(TrainConfig):
        if f.name in ("reward_options", "agent"):
            continue
        action = by_dest[f.name]
        assert action.default is None, f.name  # the dataclass supplies the default
        if f.default not in (MISSING, None):
            assert f"(default: {f.default})" in action.help, f.name
    assert by_dest["warmup_samples"].option_strings == ["--warmup"]
    assert by_dest["backend"].choices == ("inprocess", "ray")


def test_train_flags_give_the_dataclass_defaults_and_override_only_what_is_given(tmp_path) -> None:
    p = build_parser()
    args = p.parse_args(["train", "--task", "button-press-v3", "--out", str(tmp_path), "--warmup", "7", "--seed", "3"])
    cfg = config_from_args(args)
    assert cfg == TrainConfig(task="button-press-v3", warmup_samples=7, seed=3)
    args = p.parse_args(["train", "--task", "drawer-open-v3", "--reward", "motion-progress", "--out", str(tmp_path),
                         "--counterfactual-stages"])  # fmt: skip
    assert config_from_args(args).counterfactual_stages is True
    args = p.parse_args(["train", "--task", "drawer-open-v3", "--out", str(tmp_path), "--no-counterfactual-stages"])
    assert config_from_args(args).counterfactual_stages is False


@pytest.mark.parametrize("name", ["steps", "eval_every", "backend", "cpus_per_trial", "ray_num_cpus"])
def test_grid_flags_leave_the_defaults_to_gridconfig(name: str) -> None:
    action = next(a for a in _sub("grid")._actions if a.dest == name)
    assert action.default is None
    default = next(f.default for f in fields(GridConfig) if f.name == name)
    assert f"(default: {default})" in action.help
