"""Task specs: a task is one TOML file, validated on load.

A spec binds entity names to slices of the state observation, lists the task's ordered
motion sequence and states its goal predicate. See the README ("Task spec format") for a
complete example. Every error names the file, the field, what was found and what is
allowed, and is raised as :class:`SpecError`.
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clipmotion.motions import KINDS, GoalState, Motion, Scene, Thresholds

GOAL_NAME = "goal"
"""Display name of the goal state: index ``n`` of a task with ``n - 1`` motions."""
UNWANTED_NAME = "unwanted"
"""Display name of label 0."""


class SpecError(ValueError):
    """A task spec is malformed. The message names the file and the field."""


@dataclass(frozen=True)
class EntityBinding:
    """Where an entity lives in the observation and where the gripper acts on it."""

    name: str
    start: int
    stop: int
    grip_offset: tuple[float, float, float]
    text: str


@dataclass(frozen=True)
class GripperBinding:
    """The gripper: hand position slice, openness index and hand-to-grip-point offset."""

    start: int
    stop: int
    openness: int
    offset: tuple[float, float, float]


@dataclass(frozen=True)
class TaskSpec:
    """A validated task: entity bindings, motion sequence and goal state."""

    name: str
    env_name: str
    summary: str
    obs_dim: int
    gripper: GripperBinding
    entities: Mapping[str, EntityBinding]
    motions: tuple[Motion, ...]
    goal: GoalState
    source: str

    @property
    def n(self) -> int:
        """Number of labels above 0: the motions plus the goal state (index ``n``)."""
        return len(self.motions) + 1

    @property
    def motion_names(self) -> tuple[str, ...]:
        """Short names in sequence order, the goal last: index ``I`` is ``names[I-1]``.

        A motion kind used twice in one task is disambiguated by its object
        (``reach:puck``).
        """
        kinds = [m.kind for m in self.motions]
        names = [m.kind if kinds.count(m.kind) == 1 else f"{m.kind}:{m.object}" for m in self.motions]
        return (*names, GOAL_NAME)

    def label_name(self, label: int) -> str:
        if label == 0:
            return UNWANTED_NAME
        if not 1 <= label <= self.n:
            raise ValueError(f"label {label} out of range 0..{self.n} for task {self.name}")
        return self.motion_names[label - 1]

    @property
    def descriptions(self) -> tuple[str, ...]:
        """Text of each label 1..n: motion descriptions, then the goal text."""
        return (*(m.description for m in self.motions), self.goal.text)

    def scene(self, obs: np.ndarray) -> Scene:
        """Bind a batch of observations ``(B, obs_dim)`` (or one ``(obs_dim,)``) to entities."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.obs_dim:
            raise ValueError(
                f"task {self.name}: observations must have shape (B, {self.obs_dim}) or "
                f"({self.obs_dim},), got {obs.shape}"
            )
        # Gather the columns the task uses into one compact (B, k) copy (k ~ 10 of 39):
        # predicates on views of it stream through a quarter of the memory.
        columns, where = self._columns
        sub = np.take(obs, columns, axis=-1)
        g = self.gripper
        hand = sub[..., where[g.start] : where[g.start] + 3]
        positions = {e.name: sub[..., where[e.start] : where[e.start] + 3] for e in self.entities.values()}
        grip_points = {
            e.name: positions[e.name] + np.asarray(e.grip_offset) if any(e.grip_offset) else positions[e.name]
            for e in self.entities.values()
        }
        return Scene(
            gripper=hand + np.asarray(g.offset) if any(g.offset) else hand,
            openness=sub[..., where[g.openness]],
            positions=positions,
            grip_points=grip_points,
        )

    @functools.cached_property
    def _columns(self) -> tuple[np.ndarray, dict[int, int]]:
        """Observation indices the bindings read, and where each span starts among them."""
        starts = [self.gripper.start, *(e.start for e in self.entities.values())]
        cols: list[int] = []
        where: dict[int, int] = {}
        for start in dict.fromkeys(starts):
            where[start] = len(cols)
            cols.extend(range(start, start + 3))
        where[self.gripper.openness] = len(cols)
        cols.append(self.gripper.openness)
        return np.array(cols), where

    def scene_one(self, obs: Sequence[float]) -> Scene:
        """Bind one observation (a list of floats) for the per-step path: 3-tuples, floats."""
        g = self.gripper
        ox, oy, oz = g.offset
        gripper = (obs[g.start] + ox, obs[g.start + 1] + oy, obs[g.start + 2] + oz)
        positions: dict[str, tuple[float, float, float]] = {}
        grip_points: dict[str, tuple[float, float, float]] = {}
        for e in self.entities.values():
            p = (obs[e.start], obs[e.start + 1], obs[e.start + 2])
            positions[e.name] = p
            dx, dy, dz = e.grip_offset
            grip_points[e.name] = (p[0] + dx, p[1] + dy, p[2] + dz)
        return Scene(gripper=gripper, openness=obs[g.openness], positions=positions, grip_points=grip_points)


# --------------------------------------------------------------------------- loading


class _Fields:
    """Typed access to one TOML table with errors that name file and field."""

    def __init__(self, table: Mapping[str, Any], where: str, source: str) -> None:
        self.table, self.where, self.source = table, where, source

    def fail(self, key: str, expected: str, found: Any) -> SpecError:
        return SpecError(f"{self.source}: field '{self._path(key)}': expected {expected}, found {found!r}")

    def _path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def get(self, key: str, kind: type | tuple[type, ...], expected: str, default: Any = ...) -> Any:
        if key not in self.table:
            if default is ...:
                raise SpecError(f"{self.source}: missing field '{self._path(key)}' ({expected})")
            return default
        value = self.table[key]
        if isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
            raise self.fail(key, expected, value)
        if not isinstance(value, kind):
            raise self.fail(key, expected, value)
        return value

    def string(self, key: str, default: Any = ...) -> str:
        value = self.get(key, str, "a string", default)
        if isinstance(value, str) and not value.strip():
            raise self.fail(key, "a non-empty string", value)
        return value

    def number(self, key: str, default: Any = ...) -> float:
        return float(self.get(key, (int, float), "a number", default))

    def vector3(self, key: str, default: Any = ...) -> tuple[float, float, float]:
        value = self.get(key, list, "a list of 3 numbers", default)
        if len(value) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise self.fail(key, "a list of 3 numbers", value)
        return (float(value[0]), float(value[1]), float(value[2]))

    def span(self, key: str, obs_dim: int) -> tuple[int, int]:
        value = self.get(key, list, "[start, stop] observation indices")
        ok = len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        if not ok or not (0 <= value[0] and value[1] - value[0] == 3 and value[1] <= obs_dim):
            raise self.fail(key, f"[start, stop] with stop - start = 3 inside 0..{obs_dim}", value)
        return value[0], value[1]

    def only(self, allowed: set[str]) -> None:
        unknown = sorted(set(self.table) - allowed)
        if unknown:
            where = f"table '{self.where}'" if self.where else "the top level"
            raise SpecError(f"{self.source}: unknown field(s) {unknown} in {where}; allowed: {sorted(allowed)}")


def _thresholds(f: _Fields, base: Thresholds, keys: set[str]) -> Thresholds:
    overrides = {k: f.number(k) for k in keys & set(Thresholds.names()) if k in f.table}
    try:
        return base.updated(overrides)
    except ValueError as e:
        raise SpecError(f"{f.source}: {f.where or 'thresholds'}: {e}") from None


def parse_spec(data: Mapping[str, Any], source: str) -> TaskSpec:
    """Validate a parsed TOML document and build the :class:`TaskSpec`.

    The tables are checked in the order of the file's usual layout (top level, gripper,
    entities, thresholds, motions, goal); the first bad field is the one reported.
    """
    top = _Fields(data, "", source)
    top.only({"name", "env", "summary", "obs_dim", "gripper", "entities", "thresholds", "motions", "goal"})
    name = top.string("name")
    obs_dim = int(top.get("obs_dim", int, "an integer", 39))
    if obs_dim < 3:
        raise top.fail("obs_dim", "an integer >= 3", obs_dim)
    gripper = _gripper(top, obs_dim)
    entities = _entities(top, obs_dim)
    base = _thresholds(
        _Fields(top.get("thresholds", dict, "a table [thresholds]", {}), "thresholds", source),
        Thresholds(),
        set(Thresholds.names()),
    )
    if "thresholds" in data:
        _Fields(data["thresholds"], "thresholds", source).only(set(Thresholds.names()))
    motions = _motions(top, entities, base)
    goal = _goal(top, entities)
    return TaskSpec(
        name=name,
        env_name=top.string("env", name),
        summary=top.string("summary", goal.text),
        obs_dim=obs_dim,
        gripper=gripper,
        entities=entities,
        motions=motions,
        goal=goal,
        source=source,
    )


def _gripper(top: _Fields, obs_dim: int) -> GripperBinding:
    g = _Fields(top.get("gripper", dict, "a table [gripper]"), "gripper", top.source)
    g.only({"position", "openness", "offset"})
    g_start, g_stop = g.span("position", obs_dim)
    openness = g.get("openness", int, "an observation index")
    if not 0 <= openness < obs_dim:
        raise g.fail("openness", f"an observation index in 0..{obs_dim - 1}", openness)
    return GripperBinding(g_start, g_stop, openness, g.vector3("offset", [0.0, 0.0, 0.0]))


def _entities(top: _Fields, obs_dim: int) -> dict[str, EntityBinding]:
    ent_table = top.get("entities", dict, "a table of [entities.NAME] tables")
    if not ent_table:
        raise top.fail("entities", "at least one entity", ent_table)
    entities: dict[str, EntityBinding] = {}
    for ename, etable in ent_table.items():
        if not isinstance(etable, dict):
            raise SpecError(f"{top.source}: field 'entities.{ename}': expected a table, found {etable!r}")
        e = _Fields(etable, f"entities.{ename}", top.source)
        e.only({"position", "grip_offset", "text"})
        start, stop = e.span("position", obs_dim)
        entities[ename] = EntityBinding(
            ename, start, stop, e.vector3("grip_offset", [0.0, 0.0, 0.0]), e.string("text", ename)
        )
    return entities


def _entity(f: _Fields, key: str, entities: Mapping[str, EntityBinding]) -> str:
    """The entity name in field ``key``; it must be one of ``entities``."""
    value = f.string(key)
    if value not in entities:
        raise f.fail(key, f"an entity name, one of {sorted(entities)}", value)
    return value


def _motions(top: _Fields, entities: Mapping[str, EntityBinding], base: Thresholds) -> tuple[Motion, ...]:
    motion_list = top.get("motions", list, "a list of [[motions]] tables")
    if not motion_list:
        raise top.fail("motions", "at least one [[motions]] entry", motion_list)
    return tuple(_motion(i, mtable, top.source, entities, base) for i, mtable in enumerate(motion_list))


def _motion(i: int, mtable: Any, source: str, entities: Mapping[str, EntityBinding], base: Thresholds) -> Motion:
    if not isinstance(mtable, dict):
        raise SpecError(f"{source}: field 'motions[{i}]': expected a table, found {mtable!r}")
    m = _Fields(mtable, f"motions[{i}]", source)
    m.only({"motion", "object", "target", *Thresholds.names()})
    kind = m.string("motion")
    if kind not in KINDS:
        raise m.fail("motion", f"one of {sorted(KINDS)}", kind)
    obj = _entity(m, "object", entities)
    target = _entity(m, "target", entities) if KINDS[kind].needs_target else None
    if not KINDS[kind].needs_target and "target" in mtable:
        raise m.fail("target", f"no target ('{kind}' takes only an object)", mtable["target"])
    if KINDS[kind].needs_target and target == obj:
        raise m.fail("target", "an entity other than the object", target)
    return Motion(
        kind=kind,
        object=obj,
        target=target,
        object_text=entities[obj].text,
        target_text=entities[target].text if target else "",
        thresholds=_thresholds(m, base, set(Thresholds.names())),
    )


def _goal(top: _Fields, entities: Mapping[str, EntityBinding]) -> GoalState:
    gt = _Fields(top.get("goal", dict, "a table [goal]"), "goal", top.source)
    gt.only({"object", "target", "within", "axes", "text", "offset", "scale", "above"})
    axes = gt.string("axes", "xyz")
    above = gt.number("above") if "above" in gt.table else None
    if above is not None and "within" in gt.table:
        raise gt.fail("within", "no 'within' next to 'above' (a one-sided goal has no radius)", gt.table["within"])
    within = gt.number("within") if above is None else 0.0
    goal_object, goal_target = _entity(gt, "object", entities), _entity(gt, "target", entities)
    if goal_target == goal_object:
        raise gt.fail("target", "an entity other than the object", goal_target)
    offset = gt.vector3("offset", [0.0, 0.0, 0.0])
    scale = gt.vector3("scale", [1.0, 1.0, 1.0])
    try:
        return GoalState(goal_object, goal_target, within, axes, gt.string("text"), offset, scale, above)
    except ValueError as e:
        if isinstance(e, SpecError):
            raise
        raise SpecError(f"{top.source}: table 'goal': {e}") from None


def load_spec(path: str | Path) -> TaskSpec:
    """Read and validate one TOML spec file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise SpecError(f"{path}: cannot read task spec: {e.strerror or e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    return parse_spec(data, str(path))
