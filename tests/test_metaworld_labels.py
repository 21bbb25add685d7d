"""The state labeller on real Metaworld rollouts of the six paper tasks."""

from functools import cache

import numpy as np
import pytest

from clipmotion.data.labelling import LabelledEpisode, goal_agreement, label_episodes
from clipmotion.tasks import PAPER_TASKS, load_task

EPISODES = 8


@cache
def episodes(task: str, policy: str) -> tuple[LabelledEpisode, ...]:
    return tuple(label_episodes(load_task(task), policy, EPISODES, seed=100))


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_expert_visits_every_motion_in_sequence_order(task):
    spec = load_task(task)
    runs = episodes(task, "expert")
    # push-back's scripted expert succeeds only ~35-40% of the time within 100 steps
    # (docs/DESIGN.md); its failed grasps restart with a new reach, so only successful
    # episodes are held to the full sequence.
    successful = [r for r in runs if r.episode.success.any()]
    assert len(successful) >= (2 if task == "push-back-v3" else EPISODES)
    for r in successful:
        visited = r.labels[r.labels > 0]  # unwanted steps may fall between motions
        assert np.all(np.diff(visited) >= 0), f"{task}: out of order: {visited.tolist()}"
        assert set(visited.tolist()) == set(range(1, spec.n + 1)), f"{task}: missing motions"
    for r in runs:
        # the goal label appears whenever Metaworld reports success
        assert np.all(r.labels[r.episode.success] == spec.n)


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_goal_predicate_agrees_with_metaworld_success(task):
    spec = load_task(task)
    runs = [r for p in ("expert", "noisy", "random") for r in episodes(task, p)]
    goal = goal_agreement(spec, runs)
    assert goal.success_steps > 100, "the episodes must contain success for precision/recall to mean anything"
    assert goal.agreement >= 0.99
    assert goal.precision >= 0.97
    assert goal.recall >= 0.97


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_random_actions_are_mostly_unwanted_and_earn_less_than_the_expert(task):
    spec = load_task(task)
    random_runs, expert_runs = episodes(task, "random"), episodes(task, "expert")
    labels = np.concatenate([r.labels for r in random_runs])
    # Uniform random actions move the hand a few mm per step in a random direction:
    # only a cone of half-angle 60 degrees (cos > 0.5, a quarter of all directions)
    # counts as reaching, and the hand almost never touches an object. So at most
    # about a quarter of the steps can follow a motion; we bound unwanted below by 65%
    # to leave room for the noise of 8 episodes, and the goal at 1% of steps.
    assert (labels == 0).mean() >= 0.65
    assert (labels == spec.n).mean() <= 0.01
    random_return = np.mean([r.rewards.sum() for r in random_runs])
    expert_return = np.mean([r.rewards.sum() for r in expert_runs])
    assert expert_return > 2 * random_return
