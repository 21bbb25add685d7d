"""Exact tests of the geometric predicates on hand-built points."""

import numpy as np
import pytest

from clipmotion.motions import predicates as P


def pts(*rows):
    return np.array(rows, dtype=float)


def test_distance_and_near_are_exact():
    a = pts([0, 0, 0], [1, 2, 2])
    b = pts([3, 4, 0], [1, 2, 2])
    assert P.distance(a, b).tolist() == [5.0, 0.0]
    assert P.near(a, b, 5.0).tolist() == [True, True]
    assert P.near(a, b, 4.999).tolist() == [False, True]


def test_approaching_towards_away_sideways_and_below_noise_floor():
    p = pts([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    p_next = pts(
        [0.01, 0, 0],  # straight towards the target
        [-0.01, 0, 0],  # straight away
        [0, 0.01, 0],  # sideways: cosine 0
        [0.001, 0, 0],  # towards, but below the 2 mm noise floor
        [0.01, 0.01, 0],  # 45 degrees: cosine 0.707
    )
    target = np.tile([1.0, 0, 0], (5, 1))
    got = P.approaching(p, p_next, target, cos_min=0.5, min_disp=0.002)
    assert got.tolist() == [True, False, False, False, True]
    # a stricter cone rejects the 45-degree step
    assert P.approaching(p, p_next, target, cos_min=0.8, min_disp=0.002).tolist() == [True, False, False, False, False]


def test_closing_and_closed():
    opened = np.array([1.0, 1.0, 0.5, 0.5])
    opened_next = np.array([0.9, 1.0, 0.6, 0.496])
    assert P.closing(opened, opened_next, 0.005).tolist() == [True, False, False, False]
    assert P.closed(np.array([0.3, 0.79, 0.8, 1.0]), 0.8).tolist() == [True, True, False, False]


def test_moved_and_level_motion():
    p = pts([0, 0, 0], [0, 0, 0], [0, 0, 0])
    p_next = pts([0.001, 0, 0], [0.01, 0, 0], [0.01, 0, 0.01])
    assert P.moved(p, p_next, 0.002).tolist() == [False, True, True]
    assert P.level_motion(p, p_next, 0.002).tolist() == [True, True, False]


@pytest.mark.parametrize(
    "gripper, expected",
    [([-0.1, 0, 0], True), ([0.05, 0.0, 0], False), ([0, 0.1, 0], True)],
    ids=["behind", "between-object-and-target", "beside"],
)
def test_behind(gripper, expected):
    obj, target = pts([0, 0, 0]), pts([1, 0, 0])
    assert P.behind(pts(gripper), obj, obj, target).tolist() == [expected]


def test_behind_and_between_are_judged_at_the_grip_point_with_a_margin():
    # the object moves along +x; its grip point is 5 cm behind its observed position
    obj, at, target = pts([0, 0, 0]), pts([-0.05, 0, 0]), pts([1, 0, 0])
    # hands 3 cm behind the grip point, 1 cm past it, 3 cm past it (still behind obj)
    hands = pts([-0.08, 0, 0], [-0.04, 0, 0], [-0.02, 0, 0])
    ones = np.ones((3, 1))
    args = (hands, at * ones, obj * ones, target * ones)
    assert P.behind(*args).tolist() == [True, False, False]
    assert P.behind(*args, margin=0.02).tolist() == [True, True, False]
    assert P.between(*args).tolist() == [False, True, True]
    assert P.between(*args, margin=0.02).tolist() == [False, True, True]
    assert P.between(*args, margin=0.04).tolist() == [True, True, True]
    # judged at the observed position, every one of these hands would be behind
    assert P.behind(hands, obj * ones, obj * ones, target * ones).tolist() == [True, True, True]
