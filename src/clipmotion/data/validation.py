"""Validate a task spec on scripted-expert and random rollouts.

One check serves the spec tests (``tests/test_mt50_specs.py``), the table of all
Metaworld tasks (``results/specs/validate.py``) and ``clipmotion infer-spec``:

* **in order**: the fraction of *successful* expert episodes whose non-zero labels, up to
  the first goal label, never go back (unwanted steps may fall between motions) and visit
  every motion before the goal. What follows the goal is not part of the traversal: some
  tasks' success ends again after it first holds (a pressed button springs back, a handle
  is released) and the goal label follows Metaworld's success there. ``in_order_strict``
  asks the same of the whole episode;
* **goal**: the goal label against Metaworld's ``info["success"]`` on every step of the
  expert and the random episodes (agreement, precision, recall);
* **random unwanted**: the fraction of steps of uniformly random actions labelled 0.

Rollouts are kept apart from scoring (:func:`rollouts`, :func:`score`), so that many
candidate specs of one env can be scored on the same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clipmotion.data.labelling import GoalAgreement, LabelledEpisode, goal_agreement, label_episodes
from clipmotion.data.rollout import Episode
from clipmotion.envs import PAPER_EPISODE_STEPS
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import TaskSpec

MIN_IN_ORDER = 0.90
MIN_AGREEMENT = 0.99
MIN_PRECISION = 0.97
MIN_RECALL = 0.97
MIN_RANDOM_UNWANTED = 0.5
LONG_EPISODE_STEPS = 200
LONG_TASKS = frozenset(
    {
        "basketball-v3",
        "bin-picking-v3",
        "box-close-v3",
        "disassemble-v3",
        "door-lock-v3",
        "door-open-v3",
        "handle-pull-v3",
        "peg-insert-side-v3",
        "peg-unplug-side-v3",
        "pick-out-of-hole-v3",
    }
)
"""Envs whose scripted expert often needs more than 100 steps to succeed: validated on
episodes of :data:`LONG_EPISODE_STEPS` (the table also gives its success within 100)."""
EXPERT_SEED = 100
"""First episode seed of the expert rollouts (episode ``i`` has seed ``EXPERT_SEED + i``)."""
RANDOM_SEED = 500


@dataclass(frozen=True)
class SpecValidation:
    """The figures of one spec on one set of rollouts."""

    task: str
    motions: tuple[str, ...]
    """Motion names in order, the goal last."""
    expert_episodes: int
    expert_successes: int
    in_order: float
    """Fraction of successful expert episodes that traverse the motions in order up to the
    first goal label."""
    in_order_strict: float
    """The same over the whole episode: the labels never go back, also after the goal."""
    goal: GoalAgreement
    random_unwanted: float
    random_episodes: int
    episode_steps: int
    expert_first_success: tuple[int, ...] = ()
    """Per expert episode, the first step with Metaworld's success (-1: none)."""

    def expert_success_within(self, steps: int) -> float:
        """Fraction of expert episodes that succeed within the first ``steps`` steps."""
        firsts = self.expert_first_success
        return sum(0 <= f < steps for f in firsts) / len(firsts) if firsts else 0.0

    @property
    def expert_success_rate(self) -> float:
        return self.expert_successes / self.expert_episodes if self.expert_episodes else 0.0

    def failures(self) -> list[str]:
        """What falls short of the thresholds, in words; empty when the spec passes."""
        out = []
        if self.expert_successes == 0:
            out.append("no successful expert episode")
        if self.in_order < MIN_IN_ORDER:
            out.append(f"in order on {self.in_order:.0%} of successful expert episodes (< {MIN_IN_ORDER:.0%})")
        g = self.goal
        if g.agreement < MIN_AGREEMENT:
            out.append(f"goal agreement {g.agreement:.1%} (< {MIN_AGREEMENT:.0%})")
        if g.precision < MIN_PRECISION:
            out.append(f"goal precision {g.precision:.1%} (< {MIN_PRECISION:.0%})")
        if g.recall < MIN_RECALL:
            out.append(f"goal recall {g.recall:.1%} (< {MIN_RECALL:.0%})")
        if self.random_unwanted <= MIN_RANDOM_UNWANTED:
            out.append(f"random actions {self.random_unwanted:.0%} unwanted (not a majority)")
        return out

    @property
    def passed(self) -> bool:
        return not self.failures()


def traverses_in_order(labels: np.ndarray, n: int, strict: bool = False) -> bool:
    """The non-zero labels up to the first goal label (``n``; with ``strict``, all of
    them) never go back and visit every label ``1..n``."""
    if not strict and (labels == n).any():
        labels = labels[: int(np.argmax(labels == n)) + 1]
    visited = labels[labels > 0]
    return bool(np.all(np.diff(visited) >= 0)) and set(visited.tolist()) == set(range(1, n + 1))


def rollouts(
    task: TaskSpec,
    expert_episodes: int = 4,
    random_episodes: int = 2,
    episode_steps: int = PAPER_EPISODE_STEPS,
    expert_seed: int = EXPERT_SEED,
    random_seed: int = RANDOM_SEED,
) -> tuple[list[Episode], list[Episode]]:
    """Scripted-expert and uniformly random episodes of the task's env (raw, unlabelled)."""
    expert = label_episodes(task, "expert", expert_episodes, expert_seed, episode_steps) if expert_episodes else []
    random = label_episodes(task, "random", random_episodes, random_seed, episode_steps) if random_episodes else []
    return [r.episode for r in expert], [r.episode for r in random]


def _label(task: TaskSpec, episodes: list[Episode]) -> list[LabelledEpisode]:
    labeller = MotionLabeller(task)
    out = []
    for ep in episodes:
        labels = labeller.labels(ep.obs, ep.next_obs)
        out.append(LabelledEpisode(ep, labels, labeller.rewards_from_labels(labels)))
    return out


def score(task: TaskSpec, expert: list[Episode], random: list[Episode]) -> SpecValidation:
    """Label the episodes with the task's spec and measure it (see the module docstring)."""
    expert_runs, random_runs = _label(task, expert), _label(task, random)
    successful = [r for r in expert_runs if r.episode.success.any()]
    in_order = np.mean([traverses_in_order(r.labels, task.n) for r in successful]) if successful else 0.0
    strict = np.mean([traverses_in_order(r.labels, task.n, True) for r in successful]) if successful else 0.0
    random_labels = np.concatenate([r.labels for r in random_runs]) if random_runs else np.zeros(0, int)
    return SpecValidation(
        task=task.name,
        motions=task.motion_names,
        expert_episodes=len(expert_runs),
        expert_successes=len(successful),
        in_order=float(in_order),
        in_order_strict=float(strict),
        goal=goal_agreement(task, expert_runs + random_runs),
        random_unwanted=float((random_labels == 0).mean()) if random_labels.size else 1.0,
        random_episodes=len(random_runs),
        episode_steps=max((len(e) for e in expert + random), default=0),
        expert_first_success=tuple(int(np.argmax(e.success)) if e.success.any() else -1 for e in expert),
    )


def episode_steps_for(task: TaskSpec) -> int:
    """The validation episode length of a task's env (see :data:`LONG_TASKS`)."""
    return LONG_EPISODE_STEPS if task.env_name in LONG_TASKS else PAPER_EPISODE_STEPS


def validate_spec(
    task: TaskSpec,
    expert_episodes: int = 4,
    random_episodes: int = 2,
    episode_steps: int | None = None,
    expert_seed: int = EXPERT_SEED,
    random_seed: int = RANDOM_SEED,
) -> SpecValidation:
    """Roll out the expert and random actions on the task's env and score its spec.

    ``episode_steps`` defaults to :func:`episode_steps_for`; random episodes last 100 steps.
    """
    steps = episode_steps or episode_steps_for(task)
    expert, _ = rollouts(task, expert_episodes, 0, steps, expert_seed, random_seed)
    _, random = rollouts(task, 0, random_episodes, PAPER_EPISODE_STEPS, expert_seed, random_seed)
    return score(task, expert, random)
