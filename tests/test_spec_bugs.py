"""Spec validation and goal-format fixes: target = object, goal offset, threshold and env-name errors."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from clipmotion.envs import make_env
from clipmotion.motions import Thresholds
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import SpecError, load_task, parse_spec
from fake_task import batch, obs, spec_dict

MOTIONS = [{"motion": "reach", "object": "box"}, {"motion": "move", "object": "box", "target": "goal"}]


def _spec(goal: dict | None = None, **top) -> dict:
    d = spec_dict(copy.deepcopy(MOTIONS), goal)
    d.update(top)
    return d


def test_goal_whose_target_is_its_object_is_rejected():
    goal = {"object": "box", "target": "box", "within": 0.01, "text": "the box is at the box"}
    message = r"my\.toml: field 'goal\.target': expected an entity other than the object, found 'box'"
    with pytest.raises(SpecError, match=message):
        parse_spec(_spec(goal), "my.toml")


def test_motion_whose_target_is_its_object_is_still_rejected():
    d = _spec()
    d["motions"][1]["target"] = "box"
    with pytest.raises(SpecError, match=r"field 'motions\[1\]\.target': expected an entity other than the object"):
        parse_spec(d, "my.toml")


@pytest.mark.parametrize(
    ("where", "edit"),
    [
        ("thresholds", lambda d: d.update(thresholds={"near": -0.05})),
        ("motions[0]", lambda d: d["motions"][0].update(near=-0.05)),
    ],
)
def test_a_negative_near_names_its_value(where, edit):
    d = _spec()
    edit(d)
    with pytest.raises(SpecError, match=rf"my\.toml: {re_escape(where)}: threshold 'near' must be > 0, got -0\.05"):
        parse_spec(d, "my.toml")


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


@pytest.mark.parametrize(("name", "value"), [("near", 0.0), ("min_disp", -1e-3), ("close_delta", -0.5)])
def test_threshold_errors_show_the_value(name, value):
    with pytest.raises(ValueError, match=rf"threshold '{name}' must be .* got {value}"):
        Thresholds(**{name: value})


# --------------------------------------------------------------------------- goal offset

OFFSET_GOAL = {"object": "box", "target": "goal", "within": 0.03, "offset": [-0.04, 0.0, 0.03], "text": "done"}


def test_goal_offset_parses_and_defaults_to_zero():
    assert parse_spec(_spec(), "a.toml").goal.offset == (0.0, 0.0, 0.0)
    assert parse_spec(_spec(OFFSET_GOAL), "a.toml").goal.offset == (-0.04, 0.0, 0.03)


@pytest.mark.parametrize("bad", [[0.1, 0.2], "up", [0, 0, True]])
def test_a_malformed_goal_offset_names_the_field(bad):
    with pytest.raises(SpecError, match=r"field 'goal\.offset': expected a list of 3 numbers"):
        parse_spec(_spec({**OFFSET_GOAL, "offset": bad}), "a.toml")


def test_goal_offset_moves_the_point_the_goal_tests():
    with_offset = parse_spec(_spec(OFFSET_GOAL), "a.toml")
    plain = parse_spec(_spec({k: v for k, v in OFFSET_GOAL.items() if k != "offset"}), "a.toml")
    target = (1.0, 0.5, 0.2)
    start = obs(gripper=(0.5, 0.5, 0.5), box=(1.5, 0.5, 0.5), goal=target)
    prev = batch(start, start)
    # box + offset on the target (the box itself 5 cm away), and the box itself on the target
    nxt = batch(obs(box=(1.04, 0.5, 0.17), goal=target), obs(box=target, goal=target))
    n = with_offset.n
    for task, expected in ((with_offset, [n, 0]), (plain, [0, n])):
        labeller = MotionLabeller(task)
        assert labeller.labels(prev, nxt).tolist() == expected
        assert [labeller.label_step(a, b) for a, b in zip(prev, nxt, strict=True)] == expected


def test_goal_offset_agrees_between_batched_and_scalar_paths_on_random_states():
    task = parse_spec(_spec({**OFFSET_GOAL, "within": 0.3}), "a.toml")
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, 0.4, size=(2000, 10))
    s2 = s + rng.normal(0.0, 0.01, size=s.shape)
    labeller = MotionLabeller(task)
    batched = labeller.labels(s, s2)
    assert 0 < (batched == task.n).sum() < len(s)  # both outcomes occur
    assert batched.tolist() == [labeller.label_step(a, b) for a, b in zip(s, s2, strict=True)]


# --------------------------------------------------------------------------- env name


def test_a_misspelt_env_name_suggests_the_closest():
    d = tomllib_shipped("button-press-v3")
    d["env"] = "buton-press-v3"
    spec = parse_spec(d, "typo.toml")
    message = (
        r"env 'buton-press-v3' is not a Metaworld v3 environment \(did you mean env = \"button-press-v3\"\?\); known: "
    )
    with pytest.raises(ValueError, match=message):
        make_env(spec)


def test_an_unrelated_env_name_lists_the_known_ones_without_a_guess():
    d = tomllib_shipped("button-press-v3")
    d["env"] = "zzzzzzzz"
    with pytest.raises(ValueError, match=r"is not a Metaworld v3 environment; known: .*window-close-v3") as info:
        make_env(parse_spec(d, "typo.toml"))
    assert "did you mean" not in str(info.value)


def tomllib_shipped(name: str) -> dict:
    import tomllib
    from pathlib import Path

    return tomllib.loads(Path(load_task(name).source).read_text())
