"""Task specs: the shipped six, clear errors for malformed files, a seventh task from a file alone."""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from clipmotion.data import make_policy, rollout
from clipmotion.envs import make_env
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import PAPER_TASKS, SpecError, UnknownTaskError, known_tasks, load_spec, load_task, parse_spec
from fake_task import spec_dict


def test_the_six_paper_tasks_ship():
    assert set(PAPER_TASKS) <= set(known_tasks())
    for name in PAPER_TASKS:
        spec = load_task(name)
        assert spec.name == name and spec.obs_dim == 39
        assert spec.motions[0].kind == "reach"
        assert len(spec.descriptions) == spec.n


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(UnknownTaskError, match="known tasks: .*drawer-open-v3.*window-close-v3"):
        load_task("drawer-close-v9")
    with pytest.raises(UnknownTaskError, match="not found: .*missing.toml"):
        load_task("missing.toml")


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "task.toml"
    p.write_text(text)
    return p


def good() -> dict:
    return spec_dict([{"motion": "reach", "object": "box"}, {"motion": "move", "object": "box", "target": "goal"}])


def broken(edit) -> dict:
    d = copy.deepcopy(good())
    edit(d)
    return d


BAD = {
    "missing-goal": (lambda d: d.pop("goal"), r"missing field 'goal'"),
    "missing-within": (lambda d: d["goal"].pop("within"), r"missing field 'goal.within'"),
    "unknown-motion": (
        lambda d: d["motions"][0].update(motion="teleport"),
        r"field 'motions\[0\].motion': expected one of \[.*'grasp'.*\], found 'teleport'",
    ),
    "unknown-entity": (
        lambda d: d["motions"][1].update(target="shelf"),
        r"field 'motions\[1\].target': expected an entity name, one of \['box', 'goal'\], found 'shelf'",
    ),
    "wrong-type-within": (
        lambda d: d["goal"].update(within="close"),
        r"field 'goal.within': expected a number, found 'close'",
    ),
    "wrong-type-position": (
        lambda d: d["entities"]["box"].update(position=[4, 8]),
        r"field 'entities.box.position': expected \[start, stop\] with stop - start = 3",
    ),
    "bool-is-not-a-number": (
        lambda d: d["motions"][0].update(near=True),
        r"field 'motions\[0\].near': expected a number, found True",
    ),
    "missing-target": (
        lambda d: d["motions"][1].pop("target"),
        r"missing field 'motions\[1\].target'",
    ),
    "target-on-reach": (
        lambda d: d["motions"][0].update(target="goal"),
        r"field 'motions\[0\].target': expected no target",
    ),
    "unknown-field": (lambda d: d.update(colour="red"), r"unknown field\(s\) \['colour'\]"),
    "no-motions": (lambda d: d.update(motions=[]), r"field 'motions': expected at least one"),
    "bad-axes": (lambda d: d["goal"].update(axes="xw"), r"goal axes must be distinct letters"),
    "openness-outside": (
        lambda d: d["gripper"].update(openness=12),
        r"field 'gripper.openness': expected an observation index in 0..9",
    ),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_malformed_spec_names_file_and_field(case):
    edit, message = BAD[case]
    with pytest.raises(SpecError, match=message) as info:
        parse_spec(broken(edit), "my-task.toml")
    assert str(info.value).startswith("my-task.toml: ")


def test_not_toml_and_unreadable_files(tmp_path):
    with pytest.raises(SpecError, match=r"task.toml: not valid TOML"):
        load_spec(write(tmp_path, "name = [unclosed"))
    with pytest.raises(SpecError, match="cannot read task spec"):
        load_spec(tmp_path / "nope.toml")


def test_good_spec_parses():
    spec = parse_spec(good(), "ok.toml")
    assert spec.motion_names == ("reach", "move", "goal")


PUSH_V3 = """
# push-v3, added without code: push the puck along the table to the goal
name = "my-push-v3"
env = "push-v3"
summary = "push the puck to the goal"

[gripper]
position = [0, 3]
openness = 3
offset = [0.0, 0.0, -0.045]

[entities.puck]
position = [4, 7]
text = "the puck"

[entities.goal]
position = [36, 39]
text = "the goal"

[[motions]]
motion = "reach"
object = "puck"

[[motions]]
motion = "grasp"
object = "puck"

[[motions]]
motion = "move"
object = "puck"
target = "goal"

[goal]
object = "puck"
target = "goal"
within = 0.05
text = "the puck is at the goal"
"""


def test_a_seventh_task_from_a_spec_file_alone(tmp_path):
    path = write(tmp_path, PUSH_V3)
    assert tomllib.loads(PUSH_V3)["name"] == "my-push-v3"
    spec = load_task(str(path))
    assert spec.name == "my-push-v3" and "my-push-v3" not in known_tasks()
    env = make_env(spec, seed=0)
    labeller = MotionLabeller(spec)
    expert = make_policy("expert", spec, np.random.default_rng(0))
    agree = []
    for seed in range(3):
        ep = rollout(env, expert, seed=seed)
        labels = labeller.labels(ep.obs, ep.next_obs)
        agree.append((labels == spec.n) == ep.success)
        visited = labels[labels > 0]
        assert ep.success.any(), "push-v3's expert succeeds within 100 steps"
        assert set(visited.tolist()) == {1, 2, 3, 4}
        assert np.all(np.diff(visited) >= 0), f"out of order: {visited.tolist()}"
    assert np.concatenate(agree).all()
