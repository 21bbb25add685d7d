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


# --------------------------------------------------------------------------- goal scale and one-sided goals

SCALED_GOAL = {"object": "box", "target": "goal", "within": 0.08, "scale": [1.0, 1.0, 2.0], "text": "in the hoop"}
ABOVE_GOAL = {"object": "box", "target": "goal", "axes": "z", "above": 0.0, "text": "off the peg"}


def test_goal_scale_weighs_the_axes_as_the_success_test_does():
    """basketball-v3: success is |(ball - hoop) * [1, 1, 2]| <= 0.08."""
    task = parse_spec(_spec(SCALED_GOAL), "a.toml")
    assert task.goal.scale == (1.0, 1.0, 2.0) and parse_spec(_spec(), "a.toml").goal.scale == (1.0, 1.0, 1.0)
    target = (1.0, 0.5, 0.2)
    start = obs(gripper=(0.5, 0.5, 0.5), box=(1.5, 0.5, 0.5), goal=target)
    # 6 cm off in x: inside 0.08; 6 cm off in z counts 12 cm: outside
    nxt = batch(obs(box=(1.06, 0.5, 0.2), goal=target), obs(box=(1.0, 0.5, 0.26), goal=target))
    labeller = MotionLabeller(task)
    assert labeller.labels(batch(start, start), nxt).tolist()[0] == task.n
    assert labeller.labels(batch(start, start), nxt).tolist()[1] != task.n
    np.testing.assert_allclose(task.goal.distance(task.scene(nxt)), [0.06, 0.12], atol=1e-9)


def test_a_one_sided_goal_holds_above_the_target_and_measures_its_shortfall():
    """disassemble-v3: success is nut_z > goal_z, however far away in x and y."""
    task = parse_spec(_spec(ABOVE_GOAL), "a.toml")
    assert task.goal.above == 0.0
    target = (1.0, 0.5, 0.2)
    states = [obs(box=(0.3, 0.9, 0.25), goal=target), obs(box=(1.0, 0.5, 0.15), goal=target)]
    scene = task.scene(batch(*states))
    assert task.goal.holds(scene).tolist() == [True, False]
    np.testing.assert_allclose(task.goal.distance(scene), [0.0, 0.05], atol=1e-9)
    rng = np.random.default_rng(1)
    s = rng.uniform(0.0, 0.4, size=(500, 10))
    s2 = s + rng.normal(0.0, 0.01, size=s.shape)
    labeller = MotionLabeller(task)
    batched = labeller.labels(s, s2)
    assert 0 < (batched == task.n).sum() < len(s)
    assert batched.tolist() == [labeller.label_step(a, b) for a, b in zip(s, s2, strict=True)]


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ({**ABOVE_GOAL, "within": 0.05}, r"field 'goal\.within': expected no 'within' next to 'above'"),
        ({**SCALED_GOAL, "scale": [1.0, 0.0, 2.0]}, r"'scale' must be three numbers > 0, got \[1\.0, 0\.0, 2\.0\]"),
        ({**SCALED_GOAL, "scale": [1.0, 2.0]}, r"field 'goal\.scale': expected a list of 3 numbers"),
        ({**ABOVE_GOAL, "above": "up"}, r"field 'goal\.above'"),
    ],
)
def test_malformed_goal_scale_and_above_name_the_field(goal, message):
    with pytest.raises(SpecError, match=message):
        parse_spec(_spec(goal), "a.toml")


def test_the_basketball_and_disassemble_specs_use_them():
    assert load_task("basketball-v3").goal.scale == (1.0, 1.0, 2.0)
    goal = load_task("disassemble-v3").goal
    assert goal.above == 0.0 and goal.axes == "z"
