"""Geometric predicates over batches of positions.

Every function takes arrays whose last axis is xyz (shape ``(B, 3)``) or scalars per row
(shape ``(B,)``) and returns a boolean or float array of shape ``(B,)``. They are the
building blocks of the motion vocabulary (:mod:`clipmotion.motions.vocabulary`) and are
written so that a whole batch of transitions is one numpy expression: no Python loop per
transition.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def norm(v: Array) -> Array:
    """Euclidean length along the last axis, ``(B, 3) -> (B,)``."""
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def distance(a: Array, b: Array) -> Array:
    """Distance between two batches of points, ``(B, 3), (B, 3) -> (B,)``."""
    return norm(a - b)


def near(a: Array, b: Array, within: float) -> Array:
    """``a`` is within ``within`` metres of ``b``."""
    return distance(a, b) <= within


def moved(p: Array, p_next: Array, min_disp: float) -> Array:
    """The point moved by more than the noise floor ``min_disp`` in one step."""
    return distance(p_next, p) > min_disp


def approaching(p: Array, p_next: Array, target: Array, cos_min: float, min_disp: float) -> Array:
    """The point moves towards ``target``.

    True when the displacement ``p_next - p`` is longer than the noise floor ``min_disp``
    and its cosine with the direction ``target - p`` is above ``cos_min``. The target is
    taken at the start of the step.
    """
    step = p_next - p  # (B, 3)
    to_target = target - p  # (B, 3)
    step_len = norm(step)
    dot = np.einsum("...i,...i->...", step, to_target)
    return (step_len > min_disp) & (dot > cos_min * step_len * norm(to_target))


def closing(openness: Array, openness_next: Array, min_delta: float) -> Array:
    """The gripper closes: its openness drops by more than ``min_delta`` in one step."""
    return openness_next < openness - min_delta


def closed(openness: Array, level: float) -> Array:
    """The gripper counts as closed: its openness is below ``level`` (1 = fully open)."""
    return openness < level


def level_motion(p: Array, p_next: Array, max_rise: float) -> Array:
    """The point stays at its height: ``|dz| <= max_rise`` (sliding on a surface)."""
    return np.abs(p_next[..., 2] - p[..., 2]) <= max_rise


def behind(gripper: Array, at: Array, obj: Array, target: Array, margin: float = 0.0) -> Array:
    """The gripper is on the far side of the object from the target (it can push it).

    ``at`` is the point where the gripper acts on the object (its grip point) and
    ``target - obj`` the way the object is to move. True when the gripper is at most
    ``margin`` past ``at`` along that way: ``(at - gripper) · u >= -margin`` with ``u``
    the unit direction (a pushing gripper presses into its contact point).
    """
    to_target = target - obj  # (B, 3)
    dot = np.einsum("...i,...i->...", at - gripper, to_target)
    return dot >= -margin * norm(to_target)


def between(gripper: Array, at: Array, obj: Array, target: Array, margin: float = 0.0) -> Array:
    """The gripper is between the object and the target (it can pull it): the mirror of
    :func:`behind`, ``(gripper - at) · u >= -margin``."""
    to_target = target - obj  # (B, 3)
    dot = np.einsum("...i,...i->...", gripper - at, to_target)
    return dot >= -margin * norm(to_target)


def both(a: Array, b: Array) -> Array:
    """Element-wise and."""
    return a & b


def negate(a: Array) -> Array:
    """Element-wise not."""
    return ~a
