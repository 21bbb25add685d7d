"""The abstract motion vocabulary of CLIP-Motion, STRIPS style.

A motion is a parameterised action schema: ``REACH x``, ``GRASP x``, ``MOVE x TO y``,
``HOOK x``, ``PUSH x TO y``, ``PULL x TO y``, ``SLIDE x TO y``. Each has
*preconditions* on the state ``s`` before the action and an *effect* test on the
transition ``(s, s')``; a transition follows the motion when both hold.

Motions see the world through a :class:`Scene`: the gripper's grip point and openness,
and for each named entity its observed position and the point where the gripper acts on
it. This module knows nothing of Metaworld; :mod:`clipmotion.tasks` binds observation
slices to entity names.

=========  ======================================  =========================================
motion     preconditions on s                      effect on (s, s')
=========  ======================================  =========================================
REACH x    gripper not yet near x                  gripper approaches x
GRASP x    gripper near x                          gripper closes
MOVE x→y   gripper near x and closed (x held)      x approaches y
HOOK x     gripper near x                          gripper approaches x while x stays still
PUSH x→y   gripper near x, on x's far side from y  x approaches y
PULL x→y   gripper near x, between x and y         x approaches y
SLIDE x→y  gripper near x                          x approaches y, staying at its height
=========  ======================================  =========================================

"near" is within ``near`` metres of the entity's grip point, and the side of x that PUSH
and PULL ask for is judged at the grip point too; "approaches" is
:func:`~clipmotion.motions.predicates.approaching` with ``cos_min`` and ``min_disp``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from types import ModuleType
from typing import Any

import numpy as np

from clipmotion.motions import predicates as P
from clipmotion.motions import scalar

Array = np.ndarray


@dataclass(frozen=True)
class Thresholds:
    """Named thresholds of the motion predicates (metres, per environment step)."""

    near: float = 0.05
    """The gripper is *at* an entity when its grip point is within this distance."""
    cos_min: float = 0.5
    """Moving *towards* a target: cosine between displacement and direction above this
    (0.5 = within 60 degrees)."""
    min_disp: float = 0.002
    """Noise floor: a displacement shorter than this in one step is no movement."""
    close_delta: float = 0.005
    """Closing: the gripper's openness (1 = open) drops by more than this in one step."""
    closed_level: float = 0.8
    """Closed: openness below this. An empty closed gripper reads about 0.3, one
    holding a puck about 0.45-0.7, an open one 1.0."""
    side_margin: float = 0.02
    """PUSH / PULL: the gripper may be this far on the wrong side of the grip point (along
    the object's way to its target) and still count as behind / between: a pushing
    gripper presses into its contact point (window-close's expert sits ~1 cm past it)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value):
                raise ValueError(f"threshold {f.name!r} must be a finite number, got {value!r}")
        if not self.near > 0:
            raise ValueError(f"threshold 'near' must be > 0, got {self.near!r}")
        for name in ("min_disp", "close_delta", "side_margin"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"threshold {name!r} must be >= 0, got {getattr(self, name)!r}")
        if not -1.0 <= self.cos_min < 1.0:
            raise ValueError(f"threshold cos_min must be in [-1, 1), got {self.cos_min}")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def updated(self, overrides: Mapping[str, float]) -> Thresholds:
        unknown = set(overrides) - set(self.names())
        if unknown:
            raise ValueError(f"unknown thresholds {sorted(unknown)}; allowed: {list(self.names())}")
        return replace(self, **{k: float(v) for k, v in overrides.items()})


@dataclass(frozen=True)
class Scene:
    """One batch of states seen through a task's entity bindings.

    ``gripper`` is the grip point ``(B, 3)``, ``openness`` the gripper openness ``(B,)``
    (1 = open), ``positions[name]`` an entity's observed position ``(B, 3)`` and
    ``grip_points[name]`` the point where the gripper acts on it ``(B, 3)``. For one
    transition (the per-step path) the same fields hold floats and 3-tuples.
    """

    gripper: Array
    openness: Array
    positions: Mapping[str, Array]
    grip_points: Mapping[str, Array]
    memo: dict = field(default_factory=dict, compare=False, repr=False)
    """Results shared by several motions of one labelling call (e.g. "gripper near x")."""


# Each test is written once against a predicates module ``P``: the batched numpy one
# (:mod:`~clipmotion.motions.predicates`) or the one-transition one
# (:mod:`~clipmotion.motions.scalar`). Use P.both / P.negate, never ``&`` / ``~``.


def _near_pre(m: Motion, s: Scene, P: ModuleType) -> Any:
    key = ("near", m.object, m.thresholds.near)
    if key not in s.memo:  # reach, grasp and move of one object all ask this
        s.memo[key] = P.near(s.gripper, s.grip_points[m.object], m.thresholds.near)
    return s.memo[key]


def _reach_pre(m: Motion, s: Scene, P: ModuleType) -> Any:
    return P.negate(_near_pre(m, s, P))


def _held_pre(m: Motion, s: Scene, P: ModuleType) -> Any:
    return P.both(_near_pre(m, s, P), P.closed(s.openness, m.thresholds.closed_level))


def _side_args(m: Motion, s: Scene) -> tuple[Any, Any, Any, Any, float]:
    # judged at the grip point, not the observed position: on handle-press the hand
    # presses on a grip point away from the handle's observed position, and from that
    # position a hand pressing at the grip point would count as "between"
    return s.gripper, s.grip_points[m.object], s.positions[m.object], s.positions[m.target], m.thresholds.side_margin


def _push_pre(m: Motion, s: Scene, P: ModuleType) -> Any:
    return P.both(_near_pre(m, s, P), P.behind(*_side_args(m, s)))


def _pull_pre(m: Motion, s: Scene, P: ModuleType) -> Any:
    return P.both(_near_pre(m, s, P), P.between(*_side_args(m, s)))


def _gripper_approaches(m: Motion, s: Scene, s2: Scene, P: ModuleType) -> Any:
    t = m.thresholds
    return P.approaching(s.gripper, s2.gripper, s.grip_points[m.object], t.cos_min, t.min_disp)


def _object_approaches(m: Motion, s: Scene, s2: Scene, P: ModuleType) -> Any:
    t = m.thresholds
    x, x2 = s.positions[m.object], s2.positions[m.object]
    return P.approaching(x, x2, s.positions[m.target], t.cos_min, t.min_disp)


def _grasp_eff(m: Motion, s: Scene, s2: Scene, P: ModuleType) -> Any:
    return P.closing(s.openness, s2.openness, m.thresholds.close_delta)


def _hook_eff(m: Motion, s: Scene, s2: Scene, P: ModuleType) -> Any:
    x, x2 = s.positions[m.object], s2.positions[m.object]
    return P.both(_gripper_approaches(m, s, s2, P), P.negate(P.moved(x, x2, m.thresholds.min_disp)))


def _slide_eff(m: Motion, s: Scene, s2: Scene, P: ModuleType) -> Any:
    x, x2 = s.positions[m.object], s2.positions[m.object]
    return P.both(_object_approaches(m, s, s2, P), P.level_motion(x, x2, m.thresholds.min_disp))


Pre = Callable[["Motion", Scene, ModuleType], Any]
Eff = Callable[["Motion", Scene, Scene, ModuleType], Any]


@dataclass(frozen=True)
class MotionKind:
    """One schema of the vocabulary: its name, arity, tests and description template."""

    name: str
    needs_target: bool
    template: str
    pre: Pre
    eff: Eff


KINDS: dict[str, MotionKind] = {
    k.name: k
    for k in (
        MotionKind("reach", False, "reach {x}", _reach_pre, _gripper_approaches),
        MotionKind("grasp", False, "grasp {x}", _near_pre, _grasp_eff),
        MotionKind("move", True, "move {x} to {y}", _held_pre, _object_approaches),
        MotionKind("hook", False, "hook {x}", _near_pre, _hook_eff),
        MotionKind("push", True, "push {x} to {y}", _push_pre, _object_approaches),
        MotionKind("pull", True, "pull {x} to {y}", _pull_pre, _object_approaches),
        MotionKind("slide", True, "slide {x} to {y}", _near_pre, _slide_eff),
    )
}


@dataclass(frozen=True)
class Motion:
    """A motion schema bound to entity names, e.g. ``MOVE puck TO goal``."""

    kind: str
    object: str
    target: str | None = None
    object_text: str = ""
    target_text: str = ""
    thresholds: Thresholds = field(default_factory=Thresholds)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown motion {self.kind!r}; allowed: {sorted(KINDS)}")
        needs = KINDS[self.kind].needs_target
        if needs and self.target is None:
            raise ValueError(f"motion {self.kind!r} needs a target (MOVE x TO y)")
        if not needs and self.target is not None:
            raise ValueError(f"motion {self.kind!r} takes no target, got {self.target!r}")

    @property
    def description(self) -> str:
        """Text for the image model, e.g. ``"move the puck to the goal"``."""
        x = self.object_text or self.object
        y = self.target_text or (self.target or "")
        return KINDS[self.kind].template.format(x=x, y=y)

    def preconditions(self, s: Scene) -> Array:
        return KINDS[self.kind].pre(self, s, P)

    def effect(self, s: Scene, s_next: Scene) -> Array:
        return KINDS[self.kind].eff(self, s, s_next, P)

    def holds(self, s: Scene, s_next: Scene) -> Array:
        """Boolean ``(B,)``: the transition follows this motion."""
        return self.preconditions(s) & self.effect(s, s_next)

    def holds_one(self, s: Scene, s_next: Scene) -> bool:
        """The same test for one transition, on a scene of floats and 3-tuples."""
        kind = KINDS[self.kind]
        return kind.pre(self, s, scalar) and kind.eff(self, s, s_next, scalar)


AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class GoalState:
    """The goal-state predicate on ``s'``, with ``d = (object + offset - target) * scale``:

    * ``|d[axes]| <= within`` (the default: a sphere, or a cylinder with ``axes="xy"``);
    * with ``above`` set, ``d[a] > above`` on every axis ``a`` of ``axes`` instead (one-sided:
      disassemble-v3's success is ``nut_z > goal_z``; ``within`` is then unused).

    ``offset`` moves the object's observed position to the point whose distance the
    environment's success test measures (faucet-open-v3: the handle plus
    ``[-0.04, 0, 0.03]``); ``scale`` weighs the axes as that test does (basketball-v3:
    ``|(ball - hoop) * [1, 1, 2]|``).
    """

    object: str
    target: str
    within: float
    axes: str = "xyz"
    text: str = ""
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    above: float | None = None

    def __post_init__(self) -> None:
        if self.object == self.target:
            raise ValueError(f"goal target must be an entity other than the object, both are {self.object!r}")
        if not self.axes or any(a not in AXES for a in self.axes) or len(set(self.axes)) != len(self.axes):
            raise ValueError(f"goal axes must be distinct letters of 'xyz', got {self.axes!r}")
        if self.above is None and not self.within > 0:
            raise ValueError(f"goal 'within' must be > 0, got {self.within}")
        if len(self.scale) != 3 or not all(v > 0 for v in self.scale):
            raise ValueError(f"goal 'scale' must be three numbers > 0, got {list(self.scale)}")

    def _diff(self, x: Array, y: Array) -> Array:
        diff = x - y
        if any(self.offset):
            diff = diff + np.asarray(self.offset)
        if tuple(self.scale) != (1.0, 1.0, 1.0):
            diff = diff * np.asarray(self.scale)
        return diff[..., [AXES[a] for a in self.axes]] if self.axes != "xyz" else diff

    def distance(self, s_next: Scene) -> Array:
        """``(B,)`` how far ``s'`` is from the goal: ``|d[axes]|`` for a radius goal (0 at the
        target), the shortfall ``max_a(above - d[a])`` clipped at 0 for a one-sided one."""
        diff = self._diff(s_next.positions[self.object], s_next.positions[self.target])
        if self.above is not None:
            return np.maximum(self.above - diff, 0.0).max(axis=-1)
        return P.norm(diff)

    def holds(self, s_next: Scene) -> Array:
        diff = self._diff(s_next.positions[self.object], s_next.positions[self.target])
        if self.above is not None:
            return np.all(diff > self.above, axis=-1)
        return P.norm(diff) <= self.within

    def holds_one(self, s_next: Scene) -> bool:
        """The same test for one state, on a scene of floats and 3-tuples."""
        x, y, d, k = s_next.positions[self.object], s_next.positions[self.target], self.offset, self.scale
        diff = [(x[AXES[a]] - y[AXES[a]] + d[AXES[a]]) * k[AXES[a]] for a in self.axes]
        if self.above is not None:
            return all(v > self.above for v in diff)
        return math.sqrt(sum(v * v for v in diff)) <= self.within
