"""Propose a task spec for a Metaworld v3 env from scripted-expert demonstrations.

The paper decomposes its tasks by hand and names that as its main limitation; this
module searches the spec format instead (``clipmotion infer-spec``):

1. **rollouts, once**: scripted-expert and uniformly random episodes of the env
   (:func:`demonstrations`); every candidate below is scored on these same episodes with
   :func:`clipmotion.data.validation.score`.
2. **entities** from the observation slices every v3 env shares: the hand ``[0:3]``
   (openness ``[3]``), object 1 ``[4:7]``, object 2 ``[11:14]`` when it is not all zero,
   and the goal ``[36:39]``. The gripper's point is Metaworld's ``tcp_center`` (the hand
   plus ``[0, 0, -0.045]``).
3. **the goal predicate**: for each goal object (object 1, object 2, or the fingers for
   a reaching task), each set of axes and each ``within``, its agreement with
   Metaworld's ``info["success"]`` on every step (:func:`fit_goals`). ``within`` is
   fitted: the distances are sorted and the threshold that maximises agreement is chosen,
   as a round number inside the interval of thresholds with that agreement. Also tried:
   per-axis weights (``scale``, :data:`SCALES`), an ``offset`` where the success region
   lies off the observed goal point (:func:`goal_offsets`), and a one-sided ``above`` per
   axis (:func:`fit_above`); each such option must add :data:`EXTRA_COST` agreement over
   the plain radius. The goal label does not depend on the motions (label ``n`` whenever
   the goal holds), so the goal is chosen first.
4. **motion sequences** from a small grammar over the vocabulary (:func:`sequences`):
   ``reach x``, then optionally ``grasp x`` or ``hook x``, then optionally ``move x to
   goal`` (after a grasp), ``push``, ``pull`` or ``slide x to goal``; for a reaching task
   ``reach goal``. Each is tried with grip offsets estimated from the demonstrations (the
   median gripper-minus-object offset where the expert closes its gripper, where the
   object starts to move, while it moves and at success, or none) and a few threshold
   variants (``near``; a looser
   ``cos_min``/``min_disp`` on the transport motion, as several hand-written specs use).
5. **ranking** (:func:`rank_key`): candidates that meet the validation criteria first
   (:meth:`SpecValidation.failures`), then a prior order of plausible sequences
   (:data:`PRIOR`: where several pass, the labels often cannot tell them apart), then goal
   agreement, then the *contrast*: the share of the successful expert episodes' steps
   before success that the spec labels as a motion, minus the share of random steps it
   labels as one (it picks grip offsets and thresholds), then in-order coverage.

:func:`infer_spec` returns the ranked candidates; :func:`spec_toml` writes the best as a
TOML spec (loadable with :func:`clipmotion.tasks.load_task`) with its scores and the
runners-up as comments.
"""

from __future__ import annotations

import difflib
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from clipmotion.data.rollout import Episode
from clipmotion.data.validation import (
    MIN_IN_ORDER,
    MIN_RANDOM_UNWANTED,
    SpecValidation,
    episode_steps_for,
    rollouts,
    score,
)
from clipmotion.envs import PAPER_EPISODE_STEPS
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import TaskSpec, parse_spec

HAND = (0, 3)
OPENNESS = 3
OBJECT1 = (4, 7)
OBJECT2 = (11, 14)
GOAL = (36, 39)
TCP_OFFSET = (0.0, 0.0, -0.045)
"""Hand -> finger midpoint (Metaworld's ``tcp_center``)."""
AXES = ("xyz", "xy", "xz", "yz", "x", "y", "z")
NEAR_VARIANTS = (0.05, 0.03, 0.1, 0.25)
TRANSPORT_VARIANTS: tuple[dict[str, float], ...] = ({}, {"cos_min": 0.0}, {"cos_min": -0.5, "min_disp": 0.0005})
RANDOM_SEED_OFFSET = 10_000
"""Random episodes of an inference from ``seed`` have seeds ``seed + 10000, ...``."""
SOURCE = "<infer-spec>"


@dataclass(frozen=True)
class Demonstrations:
    """The rollouts every candidate of one env is scored on."""

    env: str
    expert: list[Episode]
    random: list[Episode]
    episode_steps: int
    seed: int
    seconds: float = 0.0


@dataclass(frozen=True)
class GoalFit:
    """One goal predicate and its agreement with Metaworld's success."""

    object: str
    axes: str
    within: float
    offset: tuple[float, float, float]
    agreement: float
    precision: float
    recall: float
    margin: float
    """Width of the interval of thresholds with this agreement, relative to ``within``."""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    above: float | None = None
    """A one-sided goal ``d[axes] > above`` (``within`` unused) in place of a radius."""
    goal_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The goal's own ``offset`` (what :attr:`offset` is to the fingers, the tcp, is fixed)."""

    @property
    def extras(self) -> int:
        """How many of the format's goal options beyond a radius on some axes it uses."""
        return int(any(self.goal_offset)) + int(tuple(self.scale) != (1.0, 1.0, 1.0)) + int(self.above is not None)

    @property
    def score(self) -> float:
        """Agreement less :data:`EXTRA_COST` per extra option: a scaled, offset or one-sided
        goal must earn its place against the plain radius."""
        return self.agreement - EXTRA_COST * self.extras

    def describe(self) -> str:
        parts = [self.object, self.axes]
        parts.append(f"> {self.above:g}" if self.above is not None else f"<= {self.within:g}")
        if tuple(self.scale) != (1.0, 1.0, 1.0):
            parts.append(f"scale {list(self.scale)}")
        if any(self.goal_offset):
            parts.append(f"offset {list(self.goal_offset)}")
        return " ".join(parts)

    def table(self) -> dict[str, Any]:
        t: dict[str, Any] = {"object": self.object, "target": "goal"}
        if self.above is not None:
            t["above"] = self.above
        else:
            t["within"] = self.within
        t["axes"] = self.axes
        offset = np.add(self.offset, self.goal_offset)
        if any(offset):
            t["offset"] = [float(round(x, 4)) + 0.0 for x in offset]
        if tuple(self.scale) != (1.0, 1.0, 1.0):
            t["scale"] = list(self.scale)
        where = "above the goal" if self.above is not None else "at the goal"
        t["text"] = f"the {_TEXT[self.object]} is {where}" + ("" if self.axes == "xyz" else f" along {self.axes}")
        return t


@dataclass
class Candidate:
    """One proposed spec, as its TOML document, and its scores."""

    doc: dict[str, Any]
    validation: SpecValidation
    contrast: float
    expert_motion_share: float
    random_motion_share: float
    key: tuple = field(default=())

    @property
    def motions(self) -> tuple[str, ...]:
        out = []
        for m in self.doc["motions"]:
            extra = {k: v for k, v in m.items() if k not in ("motion", "object", "target")}
            word = f"{m['motion']} {m['object']}" + (f"→{m['target']}" if "target" in m else "")
            out.append(word + (f" ({', '.join(f'{k}={v:g}' for k, v in extra.items())})" if extra else ""))
        return tuple(out)

    @property
    def signature(self) -> tuple:
        """What the candidate says, without its tuning: the motions (kind, object, target)
        and the goal's object, target and axes."""
        gd = self.doc["goal"]
        return (
            tuple((m["motion"], m["object"], m.get("target")) for m in self.doc["motions"]),
            (gd["object"], gd["target"], gd["axes"]),
        )

    def summary(self) -> str:
        v, g = self.validation, self.validation.goal
        near = self.doc.get("thresholds", {}).get("near")
        offsets = ", ".join(
            f"{name} grip_offset {e['grip_offset']}" for name, e in self.doc["entities"].items() if "grip_offset" in e
        )
        gd = self.doc["goal"]
        return (
            f"{' → '.join(self.motions)}"
            + (f" [near={near:g}]" if near else "")
            + (f" [{offsets}]" if offsets else "")
            + f"; goal {gd['object']} {gd['axes']} "
            + (f"> {gd['above']:g}" if "above" in gd else f"<= {gd['within']:g}")
            + (f" scale {gd['scale']}" if "scale" in gd else "")
            + f": in order {v.in_order:.0%}, goal agreement {g.agreement:.1%}, precision {g.precision:.1%}, "
            f"recall {g.recall:.1%}, random unwanted {v.random_unwanted:.0%}, contrast {self.contrast:.2f}"
            + ("" if v.passed else f" (fails: {'; '.join(v.failures())})")
        )


@dataclass(frozen=True)
class Inference:
    env: str
    demos: Demonstrations
    goals: list[GoalFit]
    candidates: list[Candidate]
    """All scored candidates, best first."""
    seconds: float

    @property
    def best(self) -> Candidate:
        return self.candidates[0]

    @property
    def spec(self) -> TaskSpec:
        return parse_spec(self.best.doc, SOURCE)

    def distinct(self) -> list[Candidate]:
        """The best candidate of each :attr:`Candidate.signature`, best first."""
        seen: set[tuple] = set()
        out = []
        for c in self.candidates:
            if c.signature not in seen:
                seen.add(c.signature)
                out.append(c)
        return out


_TEXT = {"object": "object", "object2": "second object", "goal": "goal", "fingers": "fingers"}


def check_env_name(env: str) -> str:
    """``env`` if it is a Metaworld v3 env with a scripted expert, else a ValueError that
    suggests the closest name."""
    import metaworld
    from metaworld.policies import ENV_POLICY_MAP

    known = sorted(set(metaworld.ALL_V3_ENVIRONMENTS) & set(ENV_POLICY_MAP))
    if env not in known:
        close = difflib.get_close_matches(env, known, n=1) or difflib.get_close_matches(f"{env}-v3", known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(
            f"--task {env!r} is not a Metaworld v3 environment with a scripted expert{hint}; known: {', '.join(known)}"
        )
    return env


def _skeleton(env: str) -> TaskSpec:
    """A spec that only names the env: rollouts need the env, not the motions."""
    return parse_spec(
        {
            "name": env,
            "gripper": {"position": list(HAND), "openness": OPENNESS},
            "entities": {"object": {"position": list(OBJECT1)}, "goal": {"position": list(GOAL)}},
            "motions": [{"motion": "reach", "object": "object"}],
            "goal": {"object": "object", "target": "goal", "within": 0.05, "text": "-"},
        },
        SOURCE,
    )


def demonstrations(
    env: str,
    episodes: int = 8,
    random_episodes: int = 3,
    seed: int = 0,
    episode_steps: int | None = None,
) -> Demonstrations:
    """Expert episodes with seeds ``seed, seed + 1, ...`` and random ones from
    ``seed + RANDOM_SEED_OFFSET`` (100 steps each; the expert's as long as validation
    uses for the env, :func:`~clipmotion.data.validation.episode_steps_for`)."""
    check_env_name(env)
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if random_episodes < 0:
        raise ValueError(f"--random-episodes must be >= 0, got {random_episodes}")
    t0 = time.perf_counter()
    task = _skeleton(env)
    steps = episode_steps or episode_steps_for(task)
    expert, _ = rollouts(task, episodes, 0, steps, seed, seed + RANDOM_SEED_OFFSET)
    random: list[Episode] = []
    if random_episodes:
        _, random = rollouts(task, 0, random_episodes, PAPER_EPISODE_STEPS, seed, seed + RANDOM_SEED_OFFSET)
    return Demonstrations(env, expert, random, steps, seed, time.perf_counter() - t0)


# --------------------------------------------------------------------------- entities


def entity_slots(demos: Demonstrations) -> dict[str, tuple[int, int]]:
    """Entity name -> observation slice: object 1, object 2 when present, the goal."""
    obs = np.concatenate([e.observations for e in demos.expert + demos.random])
    slots = {"object": OBJECT1}
    if np.abs(obs[:, OBJECT2[0] : OBJECT2[1]]).max() > 0:
        slots["object2"] = OBJECT2
    slots["goal"] = GOAL
    return slots


def _moves(demos: Demonstrations, start: int) -> bool:
    """The object moves by more than 2 cm in some successful expert episode."""
    return any(
        np.linalg.norm(
            e.observations[:, start : start + 3] - e.observations[min(3, len(e)), start : start + 3], axis=1
        ).max()
        > 0.02
        for e in demos.expert
        if e.success.any()
    )


def _round(v: np.ndarray, step: float = 0.005) -> tuple[float, float, float]:
    r = np.round(np.asarray(v) / step) * step
    return tuple(float(round(x, 4)) + 0.0 for x in r)  # + 0.0: no "-0.0"


def grip_offsets(demos: Demonstrations, start: int) -> list[tuple[float, float, float]]:
    """Candidate grip offsets of the object at ``obs[start:start+3]``, relative to the tcp.

    The median over the successful expert episodes of ``tcp - object`` at the step where
    the expert first closes its gripper, and at the step where the object first starts to
    move; the median over every step before success where the object moves (more than
    1 mm: where a pushing hand sits on it); at the state from which the first successful
    step is taken (where the hand ends up); ``(0, 0, 0)`` too. Rounded to 5 mm;
    near-duplicates (within 1 cm) dropped.
    """
    at_close, at_move, moving, at_success = [], [], [], []
    for e in demos.expert:
        if not e.success.any():
            continue
        o = e.observations
        tcp = o[:, HAND[0] : HAND[1]] + np.asarray(TCP_OFFSET)
        obj = o[:, start : start + 3]
        closing = np.flatnonzero(np.diff(o[:, OPENNESS]) < -0.005)
        if closing.size:
            at_close.append(tcp[closing[0] + 1] - obj[closing[0] + 1])
        rest = obj[min(3, len(e))]
        moved = np.flatnonzero(np.linalg.norm(obj - rest, axis=1) > 0.005)
        moved = moved[moved > 3]
        if moved.size:
            at_move.append(tcp[moved[0]] - obj[moved[0]])
        first = int(np.argmax(e.success))
        step = np.linalg.norm(e.next_obs[:first, start : start + 3] - obj[:first], axis=1)
        pushing = np.flatnonzero(step > 0.001)
        if pushing.size:
            moving.append(tcp[pushing] - obj[pushing])
        at_success.append(tcp[first] - obj[first])
    out: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
    groups = [at_move, at_close, [np.median(np.concatenate(moving), axis=0)] if moving else [], at_success]
    for group in groups:
        if group:
            c = _round(np.median(np.array(group), axis=0))
            if all(np.linalg.norm(np.subtract(c, o)) > 0.01 for o in out):
                out.append(c)
    return out


# --------------------------------------------------------------------------- goal


def _success(demos: Demonstrations) -> np.ndarray:
    return np.concatenate([e.success for e in demos.expert + demos.random]).astype(bool)


GRID = (0.01, 0.005)
"""Round thresholds preferred for ``within`` (metres); Metaworld's are such numbers."""
ROUND_TOLERANCE = 0.0025
"""A round ``within`` may lose this much agreement against the best cut."""


def _stats(goal: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """``(agreement, precision, recall)`` of a goal mask against the success flags ``y``."""
    both = int((goal & y).sum())
    precision = both / goal.sum() if goal.any() else 1.0
    recall = both / y.sum() if y.any() else 1.0
    return float((goal == y).mean()), float(precision), float(recall)


def _fit_cut(d: np.ndarray, y: np.ndarray, below: bool) -> tuple[float, float, float]:
    """``(cut, lo, hi)``: the cut of ``d`` that best agrees with ``y``, goal = ``d <= cut``
    (``below``) or ``d > cut``.

    The best cut lies between two sorted values ``lo < hi`` (their middle, to 0.1 mm); a
    round value (1 cm, else 5 mm; up to 0.3 m, and down to −0.3 m for ``d > cut``) is
    taken instead when it agrees within :data:`ROUND_TOLERANCE` of the best.
    """
    order = np.argsort(d, kind="stable")
    ds, ys = d[order], y[order]
    tp, fp = np.cumsum(ys), np.cumsum(~ys)  # cut after index k: the first k + 1 are below it
    pos, n = int(ys.sum()), len(ys)
    agree = (tp + ((n - pos) - fp)) / n if below else (fp + (pos - tp)) / n
    agree = np.where(np.append(ds[1:] > ds[:-1], True), agree, -1)  # only real cuts
    k = int(np.argmax(agree))
    lo, hi = float(ds[k]), float(ds[k + 1]) if k + 1 < n else float(ds[k]) + 0.01
    cut = round((lo + hi) / 2, 4) if hi > lo else lo
    best = float(agree[k])
    for step in GRID:
        top = int(0.3 / step)
        grid = np.arange(1 if below else -top, top + 1) * step
        scores = np.array([(((d <= g) if below else (d > g)) == y).mean() for g in grid])
        j = int(np.argmax(scores))
        if scores[j] >= best - ROUND_TOLERANCE:
            cut = round(float(grid[j]), 4) + 0.0  # + 0.0: no -0.0
            break
    return cut, lo, hi


def fit_threshold(d: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float, float]:
    """``(within, agreement, precision, recall, margin)`` of the best ``d <= within`` against ``y``.

    The best cut of the sorted distances maximises agreement; a round value (1 cm, else
    5 mm, up to 0.3 m) is taken instead when it agrees within :data:`ROUND_TOLERANCE` of
    it. ``margin`` is the width of the best cut's interval relative to ``within``.
    """
    within, lo, hi = _fit_cut(d, y, below=True)
    return within, *_stats(d <= within, y), (hi - lo) / max(within, 1e-6)


SCALES: tuple[tuple[float, float, float], ...] = (
    (1.0, 1.0, 2.0), (1.0, 2.0, 1.0), (2.0, 1.0, 1.0),
    (1.0, 2.0, 2.0), (2.0, 1.0, 2.0), (2.0, 2.0, 1.0),
    (1.0, 1.0, 3.0), (1.0, 3.0, 1.0), (3.0, 1.0, 1.0),
)  # fmt: skip
"""Per-axis weights tried on the full distance (Metaworld's basketball weighs z by 2,
peg-insert-side y and z by 2, soccer x by 3)."""
EXTRA_COST = 0.0025
"""Agreement a goal option beyond a plain radius (offset, scale, one-sided) must add."""
MIN_GOAL_OFFSET = 0.02
"""A goal offset is proposed only when the object's median offset from the goal over the
success steps is at least this far from zero (metres) on some axis."""


OFFSET_REACH = 1.5
"""How far past the success steps' median offset :func:`goal_offsets` looks, as a factor."""


def fit_above(d: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float, float]:
    """``(above, agreement, precision, recall, margin)`` of the best one-sided ``d > above``.

    Cuts are taken between sorted values, and a round value (1 cm, else 5 mm, in
    ``[-0.3, 0.3]``, 0 included) when it agrees within :data:`ROUND_TOLERANCE` of the best.
    """
    above, lo, hi = _fit_cut(d, y, below=False)
    return above, *_stats(d > above, y), (hi - lo) / max(abs(above), 0.01)


def goal_offsets(demos: Demonstrations, start: int, offset: tuple[float, float, float]) -> list[tuple[float, ...]]:
    """Goal offsets to try for the object at ``obs[start:start+3]`` (plus ``offset``).

    ``m``, the median of ``object + offset - goal`` over the success steps of the
    successful expert episodes, says where the success region lies from the observed goal
    point (basketball-v3's is 5 cm above its goal). Proposed: zero; ``-m`` rounded to 1 cm;
    and, on each axis where ``|m| >= MIN_GOAL_OFFSET``, offsets on that axis alone in 1 cm
    steps up to :data:`OFFSET_REACH` times ``|m|`` (successes cluster where the object
    enters the region, so its centre can lie short of ``m`` or past it).
    """
    at = [e.next_obs[e.success.astype(bool)] for e in demos.expert if e.success.any()]
    out: list[tuple[float, ...]] = [(0.0, 0.0, 0.0)]
    if not at:
        return out
    rows = np.concatenate(at)
    median = np.median(rows[:, start : start + 3] + np.asarray(offset) - rows[:, GOAL[0] : GOAL[1]], axis=0)
    if np.abs(median).max() < MIN_GOAL_OFFSET:
        return out
    out.append(_round(-median, 0.01))
    for axis in range(3):
        steps = int(np.ceil(OFFSET_REACH * abs(median[axis]) / 0.01))
        if abs(median[axis]) < MIN_GOAL_OFFSET:
            continue
        for k in range(1, steps + 1):
            v = [0.0, 0.0, 0.0]
            v[axis] = round(float(-np.sign(median[axis])) * k * 0.01, 4) + 0.0
            out.append(tuple(v))
    return list(dict.fromkeys(out))


def fit_goals(demos: Demonstrations, slots: dict[str, tuple[int, int]]) -> list[GoalFit]:
    """Every goal predicate tried, with its fitted threshold, best first.

    For each goal object: a radius on each set of axes, on the full distance weighted by
    each of :data:`SCALES`, with each goal offset of :func:`goal_offsets`,
    and a one-sided ``above`` on each single axis. Ranked by agreement with Metaworld's
    success less :data:`EXTRA_COST` per option beyond a plain radius.
    """
    y = _success(demos)
    nxt = np.concatenate([e.next_obs for e in demos.expert + demos.random])
    goal = nxt[:, GOAL[0] : GOAL[1]]
    objects = {name: (s, (0.0, 0.0, 0.0)) for name, s in slots.items() if name != "goal"}
    objects["fingers"] = (HAND, TCP_OFFSET)
    fits = []
    for name, ((start, _), offset) in objects.items():
        plain = nxt[:, start : start + 3] + np.asarray(offset) - goal
        for goal_offset in goal_offsets(demos, start, offset):
            diff = plain + np.asarray(goal_offset)
            shapes = [(axes, (1.0, 1.0, 1.0)) for axes in AXES] + [("xyz", k) for k in SCALES]
            for axes, scale in shapes:
                d = np.linalg.norm((diff * np.asarray(scale))[:, ["xyz".index(a) for a in axes]], axis=1)
                within, agreement, precision, recall, margin = fit_threshold(d, y)
                fits.append(
                    GoalFit(name, axes, within, offset, agreement, precision, recall, margin, scale, None, goal_offset)
                )
        if name == "fingers":
            continue  # a reaching task's goal is a radius
        for axis in "xyz":
            above, agreement, precision, recall, margin = fit_above(plain[:, "xyz".index(axis)], y)
            fits.append(GoalFit(name, axis, 0.0, offset, agreement, precision, recall, margin, above=above))
    moving = {name for name, (start, _) in slots.items() if name != "goal" and _moves(demos, start)}

    def key(g: GoalFit) -> tuple:
        # on equal agreement an object the expert moves beats the fingers (which are at a
        # pressed button too) and a still object
        return (-round(g.score, 4), -round(min(g.precision, g.recall), 3), g.object not in moving, -g.margin)

    fits.sort(key=key)
    return fits


# --------------------------------------------------------------------------- motions


def sequences(obj: str, target: str = "goal") -> list[tuple[tuple[str, str, str | None], ...]]:
    """The grammar: reach x [grasp x | hook x] [move x→y (after grasp) | push | pull | slide x→y]."""
    out = []
    for contact, transport in itertools.product((None, "grasp", "hook"), (None, "move", "push", "pull", "slide")):
        if transport == "move" and contact != "grasp":
            continue
        seq: list[tuple[str, str, str | None]] = [("reach", obj, None)]
        if contact:
            seq.append((contact, obj, None))
        if transport:
            seq.append((transport, obj, target))
        out.append(tuple(seq))
    return out


def _doc(
    env: str,
    slots: dict[str, tuple[int, int]],
    goal: GoalFit,
    seq: Sequence[tuple[str, str, str | None]],
    grip: dict[str, tuple[float, float, float]],
    near: float,
    transport: dict[str, float],
) -> dict[str, Any]:
    entities: dict[str, Any] = {}
    for name, (start, stop) in slots.items():
        e: dict[str, Any] = {"position": [start, stop], "text": f"the {_TEXT[name]}"}
        if any(grip.get(name, (0.0, 0.0, 0.0))):
            e["grip_offset"] = list(grip[name])
        entities[name] = e
    if goal.object == "fingers":
        entities["fingers"] = {"position": list(HAND), "text": "the fingers"}
    motions = []
    for kind, obj, target in seq:
        m: dict[str, Any] = {"motion": kind, "object": obj}
        if target:
            m["target"] = target
            m.update(transport)
        motions.append(m)
    doc: dict[str, Any] = {
        "name": env,
        "summary": " → ".join(f"{k} the {_TEXT[o]}" + (f" to the {_TEXT[t]}" if t else "") for k, o, t in seq),
        "gripper": {"position": list(HAND), "openness": OPENNESS, "offset": list(TCP_OFFSET)},
        "entities": entities,
        "motions": motions,
        "goal": goal.table(),
    }
    if near != 0.05:
        doc["thresholds"] = {"near": near}
    return doc


def _motion_shares(task: TaskSpec, demos: Demonstrations) -> tuple[float, float]:
    """Steps labelled as a motion (1..n-1): share of the successful expert episodes' steps
    before their first success, and share of the random steps."""
    labeller = MotionLabeller(task)
    pre = [e for e in demos.expert if e.success.any()]
    obs = np.concatenate([e.obs[: int(np.argmax(e.success))] for e in pre] or [np.zeros((0, task.obs_dim))])
    nxt = np.concatenate([e.next_obs[: int(np.argmax(e.success))] for e in pre] or [np.zeros((0, task.obs_dim))])
    ex = labeller.labels(obs, nxt) if len(obs) else np.zeros(0, int)
    if demos.random:
        rl = labeller.labels(
            np.concatenate([e.obs for e in demos.random]), np.concatenate([e.next_obs for e in demos.random])
        )
    else:
        rl = np.zeros(0, int)
    share = lambda lab: float(((lab > 0) & (lab < task.n)).mean()) if lab.size else 0.0  # noqa: E731
    return share(ex), share(rl)


PRIOR: tuple[tuple[str | None, str | None], ...] = (
    ("grasp", "move"),
    (None, "push"),
    ("hook", "pull"),
    (None, "slide"),
    (None, "pull"),
    ("grasp", "push"),
    ("grasp", "slide"),
    ("grasp", "pull"),
    ("hook", "push"),
    ("hook", "slide"),
    ("grasp", None),
    ("hook", None),
    (None, None),
)
"""Plausible orders, most plausible first: (contact, transport) after ``reach x``. Where
several candidates meet the criteria, the labels often cannot tell them apart (a hand at
the grip point is both "behind" and "between" within ``side_margin``, so ``push`` and
``pull`` label the same steps); the earlier one is preferred."""


def prior_rank(seq: Sequence[tuple[str, str, str | None]]) -> int:
    """Position of a sequence in :data:`PRIOR` (0 = most plausible)."""
    kinds = [k for k, _, _ in seq[1:]]
    contact = next((k for k in kinds if k in ("grasp", "hook")), None)
    transport = next((k for k in kinds if k not in ("grasp", "hook")), None)
    return PRIOR.index((contact, transport))


def rank_key(v: SpecValidation, contrast: float, seq: Sequence[tuple[str, str, str | None]]) -> tuple:
    """Larger is better: passes every criterion, motion criteria met, the prior order of
    the motion kinds (:data:`PRIOR`), goal agreement, then contrast and in-order coverage;
    among candidates that miss the motion criteria, in-order coverage comes before the
    prior order."""
    motion_ok = v.in_order >= MIN_IN_ORDER and v.random_unwanted > MIN_RANDOM_UNWANTED
    g = v.goal
    if not motion_ok:  # nothing to break a tie between: the closest to meeting them first
        return (v.passed, motion_ok, round(v.in_order, 3), -prior_rank(seq), round(g.agreement, 4), round(contrast, 3))
    return (v.passed, motion_ok, -prior_rank(seq), round(g.agreement, 4), round(contrast, 3), round(v.in_order, 3))


def infer_spec(
    env: str,
    episodes: int = 8,
    random_episodes: int = 3,
    seed: int = 0,
    episode_steps: int | None = None,
    demos: Demonstrations | None = None,
    goals_tried: int = 2,
    progress: Callable[[str], None] | None = None,
) -> Inference:
    """Roll out once (or take ``demos``), fit the goal, score every candidate; best first.

    The best goal predicate (its best axes and ``within``) of each of the ``goals_tried``
    best goal objects is combined with every motion candidate.
    """
    t0 = time.perf_counter()
    demos = demos or demonstrations(env, episodes, random_episodes, seed, episode_steps)
    if not any(e.success.any() for e in demos.expert):
        raise ValueError(
            f"{env}: none of the {len(demos.expert)} expert episodes succeeds; nothing to infer a goal from "
            f"(try more --episodes or longer --episode-steps)"
        )
    slots = entity_slots(demos)
    goals = fit_goals(demos, slots)
    objects = [name for name in slots if name != "goal" and _moves(demos, slots[name][0])] or ["object"]
    offsets = {name: grip_offsets(demos, slots[name][0]) for name in objects}
    candidates: list[Candidate] = []
    seen: set[str] = set()
    per_object: dict[str, GoalFit] = {}
    for g in goals:  # the best axes of each goal object
        per_object.setdefault(g.object, g)
    for goal in list(per_object.values())[:goals_tried]:
        plans: list[tuple[Sequence[tuple[str, str, str | None]], dict[str, tuple[float, float, float]]]] = []
        if goal.object == "fingers":
            plans.append(((("reach", "goal", None),), {}))
        for obj in objects:
            for seq in sequences(obj):
                for off in offsets[obj]:
                    plans.append((seq, {obj: off}))
        for seq, grip in plans:
            has_transport = any(t for _, _, t in seq)
            for near in NEAR_VARIANTS if len(seq) > 1 or grip else (0.05,):
                for transport in TRANSPORT_VARIANTS if has_transport else ({},):
                    doc = _doc(env, slots, goal, seq, grip, near, transport)
                    ident = repr(doc)
                    if ident in seen:
                        continue
                    seen.add(ident)
                    task = parse_spec(doc, SOURCE)
                    v = score(task, demos.expert, demos.random)
                    ex, rnd = _motion_shares(task, demos)
                    c = Candidate(doc, v, ex - rnd, ex, rnd)
                    c.key = rank_key(v, c.contrast, seq)
                    candidates.append(c)
        if progress:
            progress(f"goal {goal.describe()}: {len(candidates)} candidates scored")
    candidates.sort(key=lambda c: c.key, reverse=True)
    return Inference(env, demos, goals, candidates, time.perf_counter() - t0)


# --------------------------------------------------------------------------- TOML


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return repr(round(v, 6))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def _table(lines: list[str], header: str, table: dict[str, Any]) -> None:
    lines.append(header)
    lines.extend(f"{k} = {_value(v)}" for k, v in table.items())
    lines.append("")


def doc_toml(doc: dict[str, Any]) -> str:
    """The TOML text of a spec document (the subset of TOML the spec format uses)."""
    lines = [f"name = {_value(doc['name'])}", f"summary = {_value(doc['summary'])}", ""]
    _table(lines, "[gripper]", doc["gripper"])
    if "thresholds" in doc:
        _table(lines, "[thresholds]", doc["thresholds"])
    for name, e in doc["entities"].items():
        _table(lines, f"[entities.{name}]", e)
    for m in doc["motions"]:
        _table(lines, "[[motions]]", m)
    _table(lines, "[goal]", doc["goal"])
    return "\n".join(lines)


def spec_toml(inference: Inference, runners_up: int = 5) -> str:
    """The best candidate as a TOML spec, its scores and the runners-up (the best of each
    other motion sequence and goal) as comments."""
    best, demos = inference.best, inference.demos
    v, g = best.validation, best.validation.goal
    head = [
        f"# Inferred by `clipmotion infer-spec --task {inference.env} --episodes {len(demos.expert)} "
        f"--random-episodes {len(demos.random)} --seed {demos.seed}` from {len(demos.expert)} scripted-expert "
        f"({v.expert_successes} successful, {demos.episode_steps} steps) and {len(demos.random)} random episodes;",
        f"# {len(inference.candidates)} candidates scored in {inference.seconds:.1f} s.",
        f"# Scores: in order {v.in_order:.0%} of successful expert episodes (whole episode {v.in_order_strict:.0%}),",
        f"#   goal vs Metaworld success: agreement {g.agreement:.1%}, precision {g.precision:.1%}, "
        f"recall {g.recall:.1%}"
        f" ({g.goal_steps} goal / {g.success_steps} success steps),",
        f"#   random unwanted {v.random_unwanted:.0%}; motion steps: expert {best.expert_motion_share:.0%}, "
        f"random {best.random_motion_share:.0%} (contrast {best.contrast:.2f}).",
        "# Validation: " + ("passes every criterion" if v.passed else "FAILS: " + "; ".join(v.failures())),
        "# Goal predicates (best first): "
        + "; ".join(f"{f.describe()} ({f.agreement:.1%})" for f in inference.goals[:4]),
        "# Runners-up:",
        *(f"#   {i}. {c.summary()}" for i, c in enumerate(inference.distinct()[1 : 1 + runners_up], start=2)),
        "",
    ]
    return "\n".join(head) + doc_toml(best.doc)
