"""A labelling run's printed episode seed reproduces that episode on its own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clipmotion.cli import main
from clipmotion.data.labelling import label_episodes
from clipmotion.tasks import load_task

STEPS = 15


@pytest.mark.parametrize("policy", ["random", "noisy"])
def test_episode_i_of_a_run_is_the_run_from_seed_plus_i(policy):
    task = load_task("button-press-v3")
    run = label_episodes(task, policy, 3, seed=977, episode_steps=STEPS)
    for i in (1, 2):
        alone = label_episodes(task, policy, 1, seed=977 + i, episode_steps=STEPS)[0]
        np.testing.assert_array_equal(alone.episode.observations, run[i].episode.observations)
        np.testing.assert_array_equal(alone.episode.actions, run[i].episode.actions)
        np.testing.assert_array_equal(alone.labels, run[i].labels)
    # and the episodes of one run differ from each other
    assert not np.array_equal(run[0].episode.observations, run[1].episode.observations)


def test_the_cli_prints_seeds_that_reproduce_their_episodes(capsys):
    args = ["label", "--task", "button-press-v3", "--policy", "random", "--episode-steps", str(STEPS), "--json"]
    assert main([*args, "--episodes", "4", "--seed", "977"]) == 0
    run = json.loads(capsys.readouterr().out)
    last = run["episodes"][-1]
    assert last["seed"] == 980
    assert main([*args, "--episodes", "1", "--seed", "980"]) == 0
    alone = json.loads(capsys.readouterr().out)["episodes"][0]
    assert alone["seed"] == 980
    assert alone["labels"] == last["labels"] and alone["success"] == last["success"]
    assert alone["env_return"] == last["env_return"]
