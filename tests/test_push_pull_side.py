"""PUSH and PULL judge the gripper's side of the object at its grip point."""

from __future__ import annotations

import numpy as np

from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import parse_spec
from fake_task import batch, obs, spec_dict


def _task(motion: str, grip_offset: list[float], **thresholds) -> object:
    d = spec_dict(
        [{"motion": "reach", "object": "box"}, {"motion": motion, "object": "box", "target": "goal", **thresholds}],
        {"object": "box", "target": "goal", "within": 0.01, "text": "done"},
    )
    d["entities"]["box"]["grip_offset"] = grip_offset
    return parse_spec(d, "side.toml")


def test_pressing_down_at_a_grip_point_below_the_observed_position_is_a_push():
    # handle-press: the handle's observed position is 4 cm above where the hand presses,
    # and the handle is pressed straight down towards the goal
    task = _task("push", [0.0, 0.0, -0.04])
    goal = (1.0, 0.0, -0.5)
    s = obs(gripper=(1.0, 0.0, -0.04), box=(1.0, 0.0, 0.0), goal=goal)
    s2 = obs(gripper=(1.0, 0.0, -0.05), box=(1.0, 0.0, -0.01), goal=goal)
    labeller = MotionLabeller(task)
    assert labeller.labels(batch(s), batch(s2)).tolist() == [2]
    assert labeller.label_step(s, s2) == 2
    # from below the grip point (more than side_margin) the same object motion is no push
    s_below = obs(gripper=(1.0, 0.0, -0.07), box=(1.0, 0.0, 0.0), goal=goal)
    s2_below = obs(gripper=(1.0, 0.0, -0.08), box=(1.0, 0.0, -0.01), goal=goal)
    assert labeller.labels(batch(s_below), batch(s2_below)).tolist() == [0]


def test_pulling_from_between_the_grip_point_and_the_target_is_a_pull():
    # drawer-open: the gripper hooks the handle and pulls it towards the goal at +x
    task = _task("pull", [-0.03, 0.0, 0.0])
    s = obs(gripper=(0.99, 0.0, 0.0), box=(1.0, 0.0, 0.0))
    s2 = obs(gripper=(1.0, 0.0, 0.0), box=(1.01, 0.0, 0.0))
    assert MotionLabeller(task).labels(batch(s), batch(s2)).tolist() == [2]
    # behind the grip point by more than side_margin it is not
    s = obs(gripper=(0.93, 0.0, 0.0), box=(1.0, 0.0, 0.0))
    s2 = obs(gripper=(0.94, 0.0, 0.0), box=(1.01, 0.0, 0.0))
    assert MotionLabeller(task).labels(batch(s), batch(s2)).tolist() == [0]


def test_side_margin_is_a_threshold_of_the_spec():
    task = _task("push", [0.0, 0.0, -0.04], side_margin=0.0)
    assert task.motions[1].thresholds.side_margin == 0.0
    assert _task("push", [0.0, 0.0, 0.0]).motions[1].thresholds.side_margin == 0.02


def test_push_and_pull_are_identical_on_the_batched_and_per_step_paths():
    rng = np.random.default_rng(1)
    n = 4000
    s = rng.uniform(0.8, 1.2, (n, 10))
    s[:, 3] = rng.uniform(0, 1, n)
    s[:, 7:10] = rng.uniform(0.0, 2.0, (n, 3))
    s2 = s + rng.normal(0, 0.01, (n, 10))
    for motion in ("push", "pull"):
        task = _task(motion, [0.02, -0.03, 0.01], near=0.3)
        labeller = MotionLabeller(task)
        batched = labeller.labels(s, s2)
        per_step = [labeller.label_step(a, b) for a, b in zip(s, s2, strict=True)]
        assert batched.tolist() == per_step
        # the side test is exercised both ways: it rejects some near, effective steps
        wide = MotionLabeller(_task(motion, [0.02, -0.03, 0.01], near=0.3, side_margin=10.0))
        assert 100 < (batched == 2).sum() < (wide.labels(s, s2) == 2).sum()
