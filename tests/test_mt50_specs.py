"""Every shipped spec on scripted-expert and random rollouts (issue 14, item 2).

The figures are those of ``clipmotion.data.validation`` (also behind the table in
``results/specs/``): in-order traversal of the motions on >= 90% of the successful
expert episodes, the goal label against Metaworld's success (agreement >= 99%, precision
and recall >= 97%) and a majority of unwanted labels under uniformly random actions.
"""

import numpy as np
import pytest

from clipmotion.data.validation import traverses_in_order, validate_spec
from clipmotion.tasks import known_tasks, load_task

EXPERT_EPISODES = 4
RANDOM_EPISODES = 2


@pytest.mark.slow
@pytest.mark.parametrize("task", known_tasks())
def test_spec_follows_the_expert_and_agrees_with_metaworld_success(task):
    v = validate_spec(load_task(task), EXPERT_EPISODES, RANDOM_EPISODES)
    assert v.expert_successes >= 2, f"{task}: only {v.expert_successes} of {v.expert_episodes} expert episodes succeed"
    assert v.passed, f"{task}: {'; '.join(v.failures())}"


def test_in_order_traversal_stops_at_the_first_goal_unless_strict():
    labels = np.array([0, 1, 1, 0, 2, 3, 3, 1, 0, 3])
    assert traverses_in_order(labels, 3)
    assert not traverses_in_order(labels, 3, strict=True)
    assert not traverses_in_order(np.array([0, 1, 3, 2, 3]), 3)  # the push came after the goal
    assert not traverses_in_order(np.array([1, 1, 0]), 3)  # the goal never reached
