"""The geometric predicates for one transition, on plain floats and 3-tuples.

Same names and meaning as :mod:`clipmotion.motions.predicates`, which works on batches.
The motion vocabulary is written once against either module; this one serves the
per-step path (a gymnasium wrapper labelling each step as it happens), where numpy's
per-call overhead on 3-element arrays would cost more than the simulator step. The
labeller's tests check that both paths give identical labels.
"""

from __future__ import annotations

import math

Vec = tuple[float, float, float]


def norm(v: Vec) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def distance(a: Vec, b: Vec) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def near(a: Vec, b: Vec, within: float) -> bool:
    return distance(a, b) <= within


def moved(p: Vec, p_next: Vec, min_disp: float) -> bool:
    return distance(p_next, p) > min_disp


def approaching(p: Vec, p_next: Vec, target: Vec, cos_min: float, min_disp: float) -> bool:
    s0, s1, s2 = p_next[0] - p[0], p_next[1] - p[1], p_next[2] - p[2]
    t0, t1, t2 = target[0] - p[0], target[1] - p[1], target[2] - p[2]
    step_len = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    dot = s0 * t0 + s1 * t1 + s2 * t2
    return step_len > min_disp and dot > cos_min * step_len * math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)


def closing(openness: float, openness_next: float, min_delta: float) -> bool:
    return openness_next < openness - min_delta


def closed(openness: float, level: float) -> bool:
    return openness < level


def level_motion(p: Vec, p_next: Vec, max_rise: float) -> bool:
    return abs(p_next[2] - p[2]) <= max_rise


def behind(gripper: Vec, at: Vec, obj: Vec, target: Vec, margin: float = 0.0) -> bool:
    t0, t1, t2 = target[0] - obj[0], target[1] - obj[1], target[2] - obj[2]
    dot = (at[0] - gripper[0]) * t0 + (at[1] - gripper[1]) * t1 + (at[2] - gripper[2]) * t2
    return dot >= -margin * math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)


def between(gripper: Vec, at: Vec, obj: Vec, target: Vec, margin: float = 0.0) -> bool:
    t0, t1, t2 = target[0] - obj[0], target[1] - obj[1], target[2] - obj[2]
    dot = (gripper[0] - at[0]) * t0 + (gripper[1] - at[1]) * t1 + (gripper[2] - at[2]) * t2
    return dot >= -margin * math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)


def both(a: bool, b: bool) -> bool:
    return a and b


def negate(a: bool) -> bool:
    return not a
