"""A step that approaches and closes at once: the labeller's rule picks the later motion
when both tests hold, and reach's "not yet near" keeps the two apart otherwise."""

from __future__ import annotations

from clipmotion.rewards import MotionLabeller
from fake_task import batch, fake_task, obs

TASK = fake_task(
    {"motion": "reach", "object": "box"},
    {"motion": "grasp", "object": "box"},
    {"motion": "move", "object": "box", "target": "goal"},
    object="box",
    target="goal",
    within=0.01,
    text="done",
)


def _label(s, s2) -> int:
    labeller = MotionLabeller(TASK)
    batched = int(labeller.labels(batch(s), batch(s2))[0])
    assert labeller.label_step(s, s2) == batched
    return batched


def test_closing_while_approaching_inside_near_is_a_grasp():
    # 4 cm from the box (near = 5 cm), moving 1 cm towards it and closing
    s = obs(gripper=(0.96, 0.0, 0.0), openness=1.0)
    s2 = obs(gripper=(0.97, 0.0, 0.0), openness=0.9)
    assert _label(s, s2) == 2  # grasp: the later motion, even though the hand also approaches


def test_closing_while_approaching_outside_near_is_a_reach():
    # 8 cm from the box: reach holds; grasp's precondition (near the box) does not
    s = obs(gripper=(0.92, 0.0, 0.0), openness=1.0)
    s2 = obs(gripper=(0.93, 0.0, 0.0), openness=0.9)
    assert _label(s, s2) == 1


def test_a_per_motion_near_lets_an_early_close_count_as_grasp():
    # a spec whose expert closes on the way down widens grasp's near
    task = fake_task(
        {"motion": "reach", "object": "box"},
        {"motion": "grasp", "object": "box", "near": 0.1},
        object="box",
        target="goal",
        within=0.01,
        text="done",
    )
    s = obs(gripper=(0.92, 0.0, 0.0), openness=1.0)
    s2 = obs(gripper=(0.93, 0.0, 0.0), openness=0.9)
    assert MotionLabeller(task).labels(batch(s), batch(s2)).tolist() == [2]
