"""``motion-progress``: the motion reward as a reward machine, paid for progress only.

Why a variant. The paper's ``motion-state`` reward pays ``I / n`` for every step that
follows motion ``I``. Each motion's effect is a *change* (the gripper approaches the
handle), so an agent can earn it again and again by undoing and redoing it: the reward
has positive-reward cycles, and agents that have not found the next motion farm them
(drawer-open: hook, back off, hook … for 500 steps). Potential-based shaping
(Ng, Harada & Russell 1999: ``F = γ·Φ(s') − Φ(s)``) has no such cycles by construction,
and the reward-machine view (Icarte et al. 2018/2022) makes the task's stage part of the
state so that a reward for *progress through the sequence* is Markov.

The reward, for a task with motions ``1..n-1`` and the goal state ``n``:

* **stage** ``k`` = the highest label reached so far in the episode (0 at reset),
  ``k' = max(k, label(s, s'))``; the agent observes it as a one-hot of ``n + 1`` values
  appended to the state (:class:`StageTracker`), so it is saved in the replay buffer and
  the reward below is a function of the (augmented) transition alone;
* **potential** ``Φ(s, k) = w · (k + ψ_k(s))``, where ``ψ_k ∈ [0, 1]`` measures how far
  the *next* label ``k + 1`` has got: ``c(d) = exp(−d / σ)`` of the distance that motion
  closes (gripper → grip point for reach and hook; half that, half the closing of the
  gripper for grasp; half gripper → grip point, half object → target for move, push,
  pull and slide; object → target for the goal). At the goal stage ``ψ`` stays the goal
  object's closeness to the goal, so an agent that has reached the goal and lets it go
  again (the drawer rolls back) loses potential and regains it by going back;
* **reward** ``r = g · [label = n] + γ · Φ(s', k') − Φ(s, k)`` (+ ``p · k' / n`` with the
  ``stage_pay`` option, off by default: a per-step pay for the stage reached; ``+ h · k' / n``
  with ``held_pay``, the same pay on the stages from the first grasp on only; ``+ q · min(k', g) / n``
  with ``grasp_pay``, the same pay capped at the first grasp's stage ``g``).

What follows from it:

* any sequence of transitions that returns to the state and stage it started from
  earns its goal steps' ``g`` and nothing else: for ``γ = 1`` the shaping part sums to
  exactly 0, for ``γ < 1`` to ``(γ − 1)·Σ Φ ≤ 0`` because ``Φ ≥ 0``; a loop that never
  reaches the goal can never pay more than staying put (the property test in
  ``tests/test_progress_reward.py``);
* advancing one stage pays ``w · (1 + ψ' − ψ) ≥ 0`` (at ``γ = 1``), so every stage
  reached is worth at least ``w`` more than the one before, however it was reached;
* moving backwards within a stage (the drawer pushed back in) costs exactly what
  moving forwards paid;
* only the goal pays per step (``g`` = 1 by default), so lingering anywhere short of
  it earns nothing, and with ``γ < 1`` costs ``(1 − γ)·Φ`` a step (with ``stage_pay``,
  each stage pays ``p · k / n`` a step, the same in every state of it, the goal's the most);
* Ng et al.: with ``γ`` equal to the agent's discount, the optimal policy is that of the
  sparse reward ``g · [goal]`` — the shaping only makes it easier to find.

The labels are the state labeller's (:class:`~clipmotion.rewards.MotionLabeller`), so
``labels`` of this model equal ``motion-state``'s on the same transitions.
"""

from __future__ import annotations

import numpy as np

from clipmotion.motions import Scene
from clipmotion.motions.predicates import distance
from clipmotion.rewards.base import Transitions, register_reward
from clipmotion.rewards.labeller import MotionLabeller
from clipmotion.tasks import TaskSpec

_GRIPPER_KINDS = frozenset({"reach", "hook"})
"""Motions whose progress is the gripper closing in on the object's grip point."""
_OBJECT_KINDS = frozenset({"move", "push", "pull", "slide"})
"""Motions whose progress is the object closing in on the target (and the gripper on it)."""


class StageTracker:
    """The stage ``k`` of a task's reward machine, and its one-hot in the observation.

    >>> tracker = StageTracker(task)                          # doctest: +SKIP
    >>> aug = tracker.reset(obs)                              # stage 0, (D + n + 1,)
    >>> aug = tracker.step(aug, next_obs)                     # k' = max(k, label(s, s'))
    """

    def __init__(self, task: TaskSpec, regrasp: bool = False) -> None:
        self.task = task
        self.labeller = MotionLabeller(task)
        self.n = task.n
        self.dim = task.n + 1
        """Width of the one-hot: stages 0 (nothing reached) .. n (the goal)."""
        self.obs_dim = task.obs_dim + self.dim
        """Width of an augmented observation."""
        grasps = [k for k, m in enumerate(task.motions) if m.kind == "grasp"]
        self.regrasp = bool(regrasp) and bool(grasps)
        """The stage falls back to "grasp next" when the grasped object is let go short of the goal
        (``regrasp``; only for a task with a grasp)."""
        self._grasp = task.motions[grasps[0]] if self.regrasp else None
        self._held_from = grasps[0] + 1 if self.regrasp else self.n
        """The first grasp's label ``g``: stages ``g .. n-1`` need the object in hand (``regrasp``)."""

    def advance(self, stage: np.ndarray | int, label: np.ndarray | int, next_obs: np.ndarray) -> np.ndarray | int:
        """The stage after a transition labelled ``label`` that ends in raw ``next_obs``.

        ``k' = max(k, label)``; with ``regrasp``, a ``k'`` from the first grasp's label ``g`` up to
        (not including) the goal falls back to ``g − 1`` (the grasp is next again) when the
        gripper is further than the grasp's ``near`` threshold from the object's grip point in
        ``s'``: the object was let go before the goal. Works on one transition or a batch.
        """
        k = np.maximum(stage, label)
        if self._grasp is None:
            return int(k) if np.ndim(k) == 0 else k
        k = self._fall_back(k, self._away(next_obs))
        return int(k) if np.ndim(k) == 0 else k

    def _fall_back(self, k: np.ndarray | int, away: np.ndarray | bool) -> np.ndarray:
        """``regrasp``'s rule: a stage ``g .. n-1`` with the gripper ``away`` falls back to ``g − 1``."""
        return np.where((k >= self._held_from) & (k < self.n) & away, self._held_from - 1, k)

    def _away(self, obs: np.ndarray) -> np.ndarray:
        """The gripper is further than the grasp's ``near`` from the grasped object (``regrasp``)."""
        scene = self.task.scene(obs)
        return distance(scene.gripper, scene.grip_points[self._grasp.object]) > self._grasp.thresholds.near  # type: ignore[union-attr]

    def one_hot(self, stage: np.ndarray | int) -> np.ndarray:
        """``(B,) or () int -> (B, n+1) or (n+1,)`` float."""
        return np.eye(self.dim, dtype=np.float64)[stage]

    def augment(self, obs: np.ndarray, stage: np.ndarray | int) -> np.ndarray:
        """Append the stage's one-hot to the raw state(s)."""
        obs = np.asarray(obs, dtype=np.float64)
        return np.concatenate([obs, self.one_hot(stage)], axis=-1)

    def split(self, aug: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(…, D + n + 1) -> (…, D)`` raw states and ``(…,)`` int stages."""
        aug = np.asarray(aug)
        if aug.shape[-1] != self.obs_dim:
            raise ValueError(
                f"task {self.task.name}: stage-augmented observations have {self.obs_dim} values "
                f"({self.task.obs_dim} state + {self.dim} stage), got shape {aug.shape}"
            )
        return aug[..., : self.task.obs_dim], np.argmax(aug[..., self.task.obs_dim :], axis=-1)

    def reset(self, obs: np.ndarray) -> np.ndarray:
        """The augmented first observation of an episode (stage 0)."""
        return self.augment(obs, 0)

    def step(self, aug_obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """The augmented ``s'`` after the transition from augmented ``s`` to raw ``s'``."""
        return self.label_and_step(aug_obs, next_obs)[1]

    def label_and_step(self, aug_obs: np.ndarray, next_obs: np.ndarray) -> tuple[int, np.ndarray]:
        """The transition's label and the augmented ``s'``."""
        obs, stage = self.split(aug_obs)
        label = self.labeller.label_step(obs, next_obs)
        return label, self.augment(next_obs, self.advance(int(stage), label, next_obs))

    def stages(self, labels: np.ndarray, states: np.ndarray | None = None) -> np.ndarray:
        """``(T,)`` labels of one episode -> ``(T+1,)`` stages, 0 first (the running maximum;
        with ``regrasp`` it falls back where the object is let go, which needs the episode's
        ``(T+1, D)`` raw ``states``)."""
        labels = np.asarray(labels, dtype=np.int64)
        if not self.regrasp:
            return np.concatenate([[0], np.maximum.accumulate(labels)])
        if states is None or len(states) != len(labels) + 1:
            raise ValueError(
                f"task {self.task.name}: a regrasp stage tracker needs the episode's {len(labels) + 1} states "
                f"with its {len(labels)} labels, got {None if states is None else len(states)}"
            )
        away = self._away(np.asarray(states[1:], dtype=np.float64))  # one batched scene, not one per step
        out = np.zeros(len(labels) + 1, dtype=np.int64)
        for t, label in enumerate(labels):  # the fallback makes each stage depend on the last
            out[t + 1] = self._fall_back(max(int(out[t]), int(label)), away[t])
        return out


def _closeness(d: np.ndarray, scale: float) -> np.ndarray:
    return np.exp(-d / scale)


def _reaches_before_a_grasp(motions: tuple | list) -> frozenset[int]:
    """Indices ``k`` of the reach motions whose next motion grasps the same object."""
    return frozenset(
        k for k, (m, after) in enumerate(zip(motions[:-1], motions[1:], strict=True))
        if m.kind == "reach" and after.kind == "grasp" and after.object == m.object
    )  # fmt: skip


class ProgressReward:
    """Stage progress plus a potential-based within-stage term; the goal pays per step.

    Options: ``discount`` γ of the shaping (1 by default, see below), ``goal_reward`` g
    paid on every goal step, ``stage_value`` w of one stage, ``scale`` σ (metres) of
    the closeness ``exp(−d/σ)``, ``grip_gated`` (false by default), ``grasp_closing``
    (true by default), ``reach_open`` (false by default), ``stage_pay`` p, ``held_pay`` h and ``grasp_pay`` q
    (0 by default).

    ``stage_pay``: every step also pays ``p · k' / n``, the stage reached after it as a
    fraction of the sequence (the goal stage pays ``p`` a step, on top of ``g``). Why: the
    paper's ``motion-state``, which pays ``I / n`` on every step that follows motion ``I``,
    learns ``pick-place`` fastest at 500K (``results/grid-500k``: 3/3 seeds at 80%, median
    190K, against motion-progress's 2/3 at 430K). Its per-step pay for being further along
    is a dense signal that the potential gives only once, when a stage is reached (and, at
    ``γ = 1``, as ``(1 − γ_a)·Φ``, a hundredth of it). Paying the *stage* instead of the
    *label* keeps that signal without the cycles: the stage never falls within an episode,
    so a loop of states that returns to its start keeps one stage throughout and earns
    exactly what staying put at that stage earns — repeating a motion pays nothing more.
    Of the per-step terms, only one that depends on the stage alone has that property
    (a term of the state, such as ``Φ(s')`` itself, pays a loop through better states more
    than staying at its start). Reaching stage ``k + 1`` one step earlier is worth ``p / n``
    on every step left, so progress still pays and the goal still pays the most.

    ``held_pay``: ``stage_pay``'s pay, ``h · k' / n`` a step, counted only on the stages from
    the task's first grasp on (pick-place: grasp, move and the goal, ``k' ≥ 2``); a task
    without a grasp (drawer-open, plate-slide-side) gets nothing, its reward is plain
    motion-progress to the bit. Why: ``results/stage-pay-500k`` measured ``stage_pay=1`` on
    three tasks. On pick-place it took every seed past 80% (0.90 at 500K against plain's 0.67
    and the default's 0.70): the pay for the grasp stage, every step, holds the agent at the
    puck while it learns to lift it. On drawer-open and plate-slide-side it broke every seed
    (0.0 at 100K, plain: 1.0): after reach or hook every step pays ``k/n`` wherever the gripper
    is, and the agents linger where the stage was reached, while the next motion (pull the
    drawer out, push the plate along) needs them to move on. With the object in hand the
    next motion starts where the agent already is, so the pay is kept there and dropped where
    it made agents linger. Being a pay of the stage alone, it keeps every property of
    ``stage_pay`` (a loop of states pays what staying put at its stage pays). Measured in
    ``results/held-pay-500k`` (pick-place, 500K): seed 2, which plain motion-progress never
    solves, reaches 80% at 260K; seed 0, which plain and ``stage_pay`` solve, ends at 0.0 —
    it grasps and moves the puck within 20 steps, then lets it go and lingers at the goal-next
    stage, whose every step pays ``3/4``. Off by default.

    ``grasp_pay``: ``stage_pay``'s pay capped at the first grasp, ``q · min(k', g) / n`` a step
    (pick-place: ``q/4`` after reach, ``q/2`` from the grasp on, the goal included); a task without a
    grasp gets nothing, its reward is plain motion-progress to the bit. Why: on pick-place seeds
    3–5 ``stage_pay=1`` failed where it had solved seeds 0–2 (``results/stage-pay-500k``), and its
    failing agents *grasp* (12 of 15 probe episodes reach the move stage, where plain
    motion-progress's failing seeds never grasp) and then linger one stage short of the goal,
    whose every step pays ``3/4``. So the per-step pay does two things: reaching the grasp one
    step sooner is worth ``q/n`` on every step left (what gets the agents to grasp), and after the
    grasp each further stage pays more per step wherever the puck is (what holds them short of
    the goal). Capped at the grasp, the first stays and the second goes: from the grasp on the
    pay is one constant, so what the agent does after it is paid as plain motion-progress pays
    it. A pay of the stage alone, so a loop of states pays what staying put at its stage pays.
    Off by default.

    ``grip_gated``: the grasp and object motions' ψ (and, after a last object motion, the
    goal-next stage's) become ``c_grip · (½ + ½·term)`` instead of ``½·c_grip + ½·term``,
    so closing the gripper, or the object's approach to its target, is paid only where
    the gripper is at the object. Why: the ``pick-place`` agents of
    ``results/progress-300k`` that fail sit at the grasp stage half-closed away from the
    puck (closing anywhere is half of ψ there), or reach the goal-next stage after one
    step of moving the puck and then leave it (ψ there was the puck's closeness to the
    goal alone, the gripper anywhere). ψ stays a function of the state and the stage in
    [0, 1], so everything below holds for it too.

    ``grasp_closing=false``: the grasp stage's ψ is the gripper's closeness to the object
    alone (what reach's was), so closing the gripper pays nothing by itself; grasping is
    paid by the stage it reaches (``w``). Why: with the closing term, closing *anywhere*
    raises ψ at once (by up to ½, or up to ½·c_grip with ``grip_gated``), and opening again
    costs exactly that, so an agent that closed early sits in a closed-on-nothing local
    optimum. The failing ``pick-place`` agents of ``results/grid-500k`` and
    ``results/grip-gated-500k`` do that: they hold the gripper command at +1 from the first
    steps and never reach the grasp stage (``results/gripper-probe.py``). Measured in
    ``results/grasp-closing-500k`` (pick-place, 3 seeds, 300K): no clear gain, and one seed
    still holds its gripper shut without the term, so that failure is also the gripper's
    exploration (before grasp no term depends on it). Off by default.

    ``reach_open``: a reach whose next motion grasps the same object has
    ``ψ = ½·c_grip + ½·openness`` (openness clipped to [0, 1], 1 = open) instead of
    ``c_grip``: the gripper is to arrive open. Why: before the grasp stage no other term
    depends on the gripper, so the actor's gripper output gets no gradient, drifts to a
    bound and stays there under exploration noise of 0.1 — ``results/gripper-probe.py``
    finds failing ``pick-place`` agents holding the command at +1 (closed) from the first
    step, which can never grasp. With the term, closing before the object costs at once
    what opening pays, so the critic learns what the gripper command does while reaching
    (Metaworld's own pick-place reward pays an open gripper while caging, too). Still a
    potential of state and stage: reaching the grasp stage pays ``w·(1 + ψ' − ψ)``, at
    least ``w/2`` when the gripper arrives open. Measured in ``results/reach-open-500k``
    (pick-place, 3 seeds, 500K): worse (0.33 against 0.67 without it); the failing seeds'
    gripper command sits at exactly ±1 for whole episodes, the actor's tanh saturated, which
    no reward term reaches (and a potential pays for closing once, not for staying closed).
    Off by default.

    ``regrasp``: the stage is no longer only the running maximum of the labels: from the task's
    first grasp (label ``g``) up to the goal, a step that ends with the gripper further than
    the grasp's ``near`` threshold (0.05 m) from the grasped object's grip point sets the stage
    back to ``g − 1``, the grasp next (:meth:`StageTracker.advance`). Why: an agent that drops
    the puck after the move label (``results/grid-500k``'s stage traces: stage "goal next",
    gripper 0.7 m from the puck, open) is at a stage whose ψ is the puck's closeness to the goal
    alone, which no gripper motion changes, so nothing leads it back to the puck; back at the
    grasp stage, ψ is the gripper's closeness to the puck again. Letting go costs the stages
    it undoes (``w`` each) and grasping again pays them back: the reward is still
    ``g·[goal] + Φ(s', k') − Φ(s, k)`` with ``k'`` a function of ``(k, s, s')``, so a loop of
    (state, stage) still sums to its goal steps' pay. Tasks without a grasp keep the plain
    tracker. Not with ``counterfactual_stages`` (a lane's ``max(j, k)`` is no longer the
    tracker's stage). Off by default.

    Why ``γ = 1`` and not the agent's 0.99: with the agent's γ the shaping changes no
    advantage at all (Ng et al.), so once the critic has converged it gives a policy that
    has not yet found the goal no direction; its only help is transient. With ``γ = 1``,
    ``Φ' − Φ = (γ_a·Φ' − Φ) + (1 − γ_a)·Φ'``: the exact shaping of a small *state*
    reward ``(1 − γ_a)·Φ(s')``, which keeps paying the agent for standing further along
    the sequence, and is largest at the goal stage — so the goal is still the optimum.
    A loop of states still sums to exactly 0 (undiscounted), so it cannot be farmed.
    """

    name = "motion-progress"
    needs_frames = False

    def __init__(
        self,
        task: TaskSpec,
        discount: float = 1.0,
        goal_reward: float = 1.0,
        stage_value: float = 1.0,
        scale: float = 0.15,
        grip_gated: bool = False,
        grasp_closing: bool = True,
        reach_open: bool = False,
        stage_pay: float = 0.0,
        held_pay: float = 0.0,
        regrasp: bool = False,
        grasp_pay: float = 0.0,
    ) -> None:
        for key, value, low in (("discount", discount, 0.0), ("goal_reward", goal_reward, 0.0),
                                ("stage_value", stage_value, 0.0), ("scale", scale, 1e-9),
                                ("stage_pay", stage_pay, 0.0), ("held_pay", held_pay, 0.0),
                                ("grasp_pay", grasp_pay, 0.0)):  # fmt: skip
            if not isinstance(value, int | float) or isinstance(value, bool) or not np.isfinite(value) or value < low:
                raise ValueError(f"motion-progress option {key!r} must be a finite number >= {low}, got {value!r}")
        if discount > 1:
            raise ValueError(f"motion-progress option 'discount' must be <= 1, got {discount!r}")
        for key, flag in (("grip_gated", grip_gated), ("grasp_closing", grasp_closing), ("reach_open", reach_open),
                          ("regrasp", regrasp)):  # fmt: skip
            if not isinstance(flag, bool):
                raise ValueError(f"motion-progress option {key!r} must be true or false, got {flag!r}")
        self.task = task
        self.tracker = StageTracker(task, regrasp=regrasp)
        """The reward machine's stage: whoever shows the agent its stage uses this one (:func:`stage_tracker`)."""
        self.labeller = self.tracker.labeller
        self.discount, self.goal_reward = float(discount), float(goal_reward)
        self.stage_value, self.scale = float(stage_value), float(scale)
        self.stage_pay, self.held_pay, self.grasp_pay = float(stage_pay), float(held_pay), float(grasp_pay)
        grasps = [k + 1 for k, m in enumerate(task.motions) if m.kind == "grasp"]
        self.held_from = grasps[0] if grasps else None
        """The first stage that ``held_pay`` pays and the one ``grasp_pay`` stops at (the first grasp's
        label); None without a grasp."""
        self.grip_gated, self.grasp_closing, self.reach_open = grip_gated, grasp_closing, reach_open
        self._open_reaches = _reaches_before_a_grasp(task.motions) if reach_open else frozenset()
        """Stages whose ψ counts the gripper's openness (``reach_open``)."""

    @property
    def stage_dim(self) -> int:
        """Values appended to the observation (the stage's one-hot); 0 for other rewards."""
        return self.tracker.dim

    def labels(self, batch: Transitions) -> np.ndarray:
        obs, _ = self.tracker.split(batch.obs)
        next_obs, _ = self.tracker.split(batch.next_obs)
        return self.labeller.labels(obs, next_obs)

    def progress(self, scene: Scene, stage: np.ndarray) -> np.ndarray:
        """``(B,)`` ψ: how far the label after each state's stage has got, in [0, 1]."""
        psi = np.zeros(len(stage))
        c = self.scale
        openness = np.clip(scene.openness, 0.0, 1.0)  # 1 = open
        for k, motion in enumerate(self.task.motions):  # motion k+1 is next at stage k
            rows = stage == k
            if not rows.any():
                continue
            grip = _closeness(distance(scene.gripper[rows], scene.grip_points[motion.object][rows]), c)
            if k in self._open_reaches:
                psi[rows] = 0.5 * grip + 0.5 * openness[rows]  # arrive open
            elif motion.kind in _GRIPPER_KINDS:
                psi[rows] = grip
            elif motion.kind == "grasp" and not self.grasp_closing:
                psi[rows] = grip  # grasping is paid by the stage it reaches, closing anywhere by nothing
            elif motion.kind == "grasp":
                psi[rows] = self._with_grip(grip, 1.0 - openness[rows])
            elif motion.kind in _OBJECT_KINDS:
                x, y = scene.positions[motion.object][rows], scene.positions[motion.target][rows]
                psi[rows] = self._with_grip(grip, _closeness(distance(x, y), c))
            else:  # a new motion kind: no within-stage term until one is written for it
                psi[rows] = 0.0
        rows = stage >= self.task.n - 1  # all motions done: the goal is next, or reached and to be held
        if rows.any():
            psi[rows] = _closeness(self.task.goal.distance(scene)[rows], c)
        last = self.task.motions[-1] if self.task.motions else None
        rows = stage == self.task.n - 1  # the goal is next: with grip_gated, still paid through the grip
        if self.grip_gated and last is not None and last.kind in _OBJECT_KINDS and rows.any():
            grip = _closeness(distance(scene.gripper[rows], scene.grip_points[last.object][rows]), c)
            psi[rows] = self._with_grip(grip, psi[rows])
        return psi

    def _with_grip(self, grip: np.ndarray, term: np.ndarray) -> np.ndarray:
        """ψ of a motion done with the object in hand: the gripper's closeness and the
        motion's own term, added (``½·grip + ½·term``) or, with ``grip_gated``, the term
        counted only where the gripper is at the object (``grip · (½ + ½·term)``)."""
        return grip * (0.5 + 0.5 * term) if self.grip_gated else 0.5 * grip + 0.5 * term

    def potential(self, aug_obs: np.ndarray) -> np.ndarray:
        """``(B,)`` Φ(s, k) = w · (k + ψ_k(s)) of augmented states."""
        obs, stage = self.tracker.split(aug_obs)
        obs = np.asarray(obs, dtype=np.float64).reshape(-1, self.task.obs_dim)
        stage = np.asarray(stage).reshape(-1)
        return self.stage_value * (stage + self.progress(self.task.scene(obs), stage))

    def rewards(self, batch: Transitions) -> np.ndarray:
        next_obs, next_stage = self.tracker.split(batch.next_obs)
        next_obs = np.asarray(next_obs, dtype=np.float64).reshape(-1, self.task.obs_dim)
        goal = self.task.goal.holds(self.task.scene(next_obs))  # label n: the goal holds on s'
        shaping = self.discount * self.potential(batch.next_obs) - self.potential(batch.obs)
        reward = self.goal_reward * goal + shaping
        next_stage = np.asarray(next_stage).reshape(-1)
        if self.stage_pay:
            reward = reward + self.stage_pay * next_stage / self.task.n
        if self.held_pay and self.held_from is not None:
            reward = reward + self.held_pay * np.where(next_stage >= self.held_from, next_stage, 0) / self.task.n
        if self.grasp_pay and self.held_from is not None:
            reward = reward + self.grasp_pay * np.minimum(next_stage, self.held_from) / self.task.n
        return reward.astype(np.float32)


def episode_rewards(model: object, states: np.ndarray, env_rewards: np.ndarray | None = None) -> np.ndarray:
    """``(T,)`` rewards of a state reward model over one episode's ``(T+1, D)`` raw states.

    A stage-tracking model (``stage_dim > 0``) gets the states with the stage's one-hot
    appended, the stage being the running maximum of the episode's labels from 0.
    """
    states = np.asarray(states, dtype=np.float64)
    if stage_dim(model):
        tracker: StageTracker = model.tracker  # type: ignore[attr-defined]
        labels = tracker.labeller.labels(states[:-1], states[1:])
        states = tracker.augment(states, tracker.stages(labels, states))
    batch = Transitions(states[:-1], states[1:], None if env_rewards is None else np.asarray(env_rewards))
    return np.asarray(model.rewards(batch), dtype=np.float32)  # type: ignore[attr-defined]


def counterfactual_lanes(model: object, obs: np.ndarray, next_obs: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Counterfactual copies of one episode's stage-augmented transitions (the reward
    machine's counterfactual experience, CRM: Icarte et al. 2022).

    A transition's label depends on ``(s, s')`` alone, so the same transition can be read
    at any stage. Lane ``j`` (``j = 1..n``) is the episode as it would read had stage ``j``
    been reached before it began: every stage ``k`` becomes ``max(j, k)``, on ``s`` and on
    ``s'``. Each lane is a consistent episode of the reward machine (``max(j, k')`` is
    ``max(max(j, k), label)``), so n-step returns along it stay valid; its rewards are the
    model's own on the lane's transitions. Returns ``n`` pairs ``(obs, next_obs)`` in the
    input's dtype; lane 0 is the episode itself.
    """
    tracker: StageTracker = model.tracker  # type: ignore[attr-defined]
    raw, stage = tracker.split(obs)
    raw_next, stage_next = tracker.split(next_obs)
    dtype = np.asarray(obs).dtype
    return [
        (
            tracker.augment(raw, np.maximum(stage, j)).astype(dtype),
            tracker.augment(raw_next, np.maximum(stage_next, j)).astype(dtype),
        )
        for j in range(1, tracker.n + 1)
    ]


def stage_tracker(model: object) -> StageTracker | None:
    """The state stage tracker of a reward model that tracks a stage from states
    (``motion-progress``, with its options), else None: the wrappers, samplers, evaluator and
    agent policies show the agent the stage of this tracker, so they agree with the reward."""
    if not stage_dim(model) or tracks_stage_from_frames(model):
        return None
    return model.tracker  # type: ignore[attr-defined, no-any-return]


def stage_dim(model: object) -> int:
    """Values a reward model appends to the observation (0 unless it tracks a stage)."""
    return int(getattr(model, "stage_dim", 0))


def tracks_stage_from_frames(model: object) -> bool:
    """The reward model tracks the stage itself, from frames (``motion-image-progress``): it wraps
    an env in its own stage observation with ``observe(env)``, which renders and scores every step,
    in place of the state labeller's :class:`StageTracker`."""
    return callable(getattr(model, "observe", None))


register_reward(ProgressReward.name, ProgressReward)
