"""``clipmotion infer-spec``: a spec proposed from scripted-expert rollouts (issue 14, item 3)."""

import numpy as np
import pytest

from clipmotion.cli import main
from clipmotion.data.infer_spec import (
    GOAL,
    HAND,
    OBJECT1,
    TCP_OFFSET,
    Demonstrations,
    doc_toml,
    fit_above,
    fit_goals,
    fit_threshold,
    grip_offsets,
    infer_spec,
    prior_rank,
    rank_key,
    sequences,
)
from clipmotion.data.rollout import Episode
from clipmotion.data.validation import GoalAgreement, SpecValidation, score
from clipmotion.tasks import load_task, parse_spec

ENV = "button-press-topdown-v3"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("infer") / "spec.toml"
    code = main(["infer-spec", "--task", ENV, "--episodes", "2", "--random-episodes", "1", "--out", str(out)])
    assert code == 0
    return out


def test_the_written_spec_loads_and_says_where_it_came_from(written):
    spec = load_task(written)
    assert spec.env_name == ENV
    text = written.read_text()
    assert text.startswith(f"# Inferred by `clipmotion infer-spec --task {ENV} --episodes 2")
    assert "# Validation: passes every criterion" in text
    assert "# Runners-up:" in text
    # the button-press decomposition of the hand-written spec: reach the button, push it to the goal
    assert spec.motion_names == ("reach", "push", "goal")
    assert spec.entities[spec.goal.object].start == 4 and spec.entities[spec.goal.target].start == 36


def test_the_best_candidate_meets_the_validation_criteria(written):
    inference = infer_spec(ENV, episodes=2, random_episodes=1)
    best = inference.best
    assert best.validation.passed, best.validation.failures()
    # what was scored is what the file holds, and scoring the loaded file again agrees
    again = score(load_task(written), inference.demos.expert, inference.demos.random)
    assert again.passed, again.failures()
    assert again.goal.agreement == pytest.approx(best.validation.goal.agreement)
    # ranked best first
    keys = [c.key for c in inference.candidates]
    assert keys == sorted(keys, reverse=True)


def test_a_bad_task_is_one_clear_line_and_exit_2(tmp_path, capsys):
    code = main(["infer-spec", "--task", "button-press-topdown", "--out", str(tmp_path / "x.toml")])
    assert code == 2
    err = capsys.readouterr().err
    assert "is not a Metaworld v3 environment" in err and "did you mean 'button-press-topdown-v3'" in err
    assert not (tmp_path / "x.toml").exists()


def test_within_is_fitted_to_a_round_threshold():
    rng = np.random.default_rng(0)
    d = rng.uniform(0, 0.2, 500)
    within, agreement, precision, recall, _ = fit_threshold(d, d <= 0.0437)
    assert within == pytest.approx(0.045) or within == pytest.approx(0.04)
    assert agreement > 0.97 and precision > 0.9 and recall > 0.9
    exact = np.concatenate([np.full(50, 0.01), np.full(50, 0.09)])
    within, agreement, *_ = fit_threshold(exact, exact < 0.05)
    assert agreement == 1.0 and 0.01 <= within < 0.09


def test_every_grammar_sequence_makes_a_loadable_spec(tmp_path):
    for seq in sequences("object"):
        prior_rank(seq)  # every sequence has a place in the prior order
        doc = {
            "name": ENV,
            "summary": "s",
            "gripper": {"position": [0, 3], "openness": 3, "offset": [0.0, 0.0, -0.045]},
            "entities": {
                "object": {"position": [4, 7], "grip_offset": [0.0, -0.05, 0.01]},
                "goal": {"position": [36, 39]},
            },
            "motions": [{"motion": k, "object": o, **({"target": t} if t else {})} for k, o, t in seq],
            "goal": {"object": "object", "target": "goal", "within": 0.02, "axes": "z", "text": "t"},
        }
        path = tmp_path / "s.toml"
        path.write_text(doc_toml(doc))
        assert load_task(path).motions == parse_spec(doc, "-").motions


def _demos(success_of, n_episodes=6, steps=120, seed=0) -> Demonstrations:
    """Synthetic episodes: the object wanders from 0.3 m off the goal to the goal and
    around it; ``success_of(object - goal)`` is Metaworld's success after each step."""
    rng = np.random.default_rng(seed)
    episodes = []
    for _ in range(n_episodes):
        goal = rng.uniform(-0.2, 0.2, 3)
        start = goal + rng.normal(0, 0.15, 3)
        path = start + np.linspace(0, 1, steps + 1)[:, None] * (goal - start) + rng.normal(0, 0.03, (steps + 1, 3))
        obs = np.zeros((steps + 1, 39))
        obs[:, OBJECT1[0] : OBJECT1[1]] = path
        obs[:, GOAL[0] : GOAL[1]] = goal
        success = np.array([success_of(o) for o in path[1:] - goal])
        episodes.append(Episode(obs, np.zeros((steps, 4), np.float32), np.zeros(steps), success, "expert"))
    return Demonstrations("synthetic-v3", episodes, [], steps, seed)


SLOTS = {"object": OBJECT1, "goal": GOAL}


def test_a_plain_radius_goal_is_fitted_without_extra_options():
    fit = fit_goals(_demos(lambda d: np.linalg.norm(d) <= 0.07), SLOTS)[0]
    assert (fit.object, fit.axes, fit.within, fit.extras) == ("object", "xyz", 0.07, 0)
    assert fit.table() == {
        "object": "object", "target": "goal", "within": 0.07, "axes": "xyz", "text": "the object is at the goal"
    }  # fmt: skip


def test_a_weighted_goal_off_the_goal_point_is_recovered():
    # basketball-v3: success = |(ball - (hoop + [0, 0, 0.05])) * [1, 1, 2]| <= 0.08
    demos = _demos(lambda d: np.linalg.norm((d - [0, 0, 0.05]) * [1, 1, 2]) <= 0.08, n_episodes=10)
    fit = fit_goals(demos, SLOTS)[0]
    assert fit.agreement > 0.99, fit.describe()
    assert fit.scale == (1.0, 1.0, 2.0) and fit.goal_offset == (0.0, 0.0, -0.05) and fit.within == 0.08
    table = fit.table()
    assert table["offset"] == [0.0, 0.0, -0.05] and table["scale"] == [1.0, 1.0, 2.0]
    spec = parse_spec(_spec_doc(table), "-")  # what it writes, the spec format takes
    assert spec.goal.scale == (1.0, 1.0, 2.0)


def test_a_one_sided_goal_is_fitted_as_above():
    # disassemble-v3: success = nut_z > goal_z
    demos = _demos(lambda d: d[2] > 0.0)
    fit = fit_goals(demos, SLOTS)[0]
    assert (fit.axes, fit.above, fit.agreement) == ("z", 0.0, 1.0), fit.describe()
    table = fit.table()
    assert table["above"] == 0.0 and "within" not in table
    assert parse_spec(_spec_doc(table), "-").goal.above == 0.0


def test_fit_above_takes_a_round_cut():
    rng = np.random.default_rng(1)
    d = rng.uniform(-0.2, 0.2, 400)
    d = d[(d < 0.026) | (d > 0.037)]  # every cut in the gap agrees alike: the round one is taken
    above, agreement, precision, recall, _ = fit_above(d, d > 0.0312)
    assert above == 0.03 and agreement == precision == recall == 1.0
    noisy = rng.uniform(-0.2, 0.2, 400)
    above, agreement, *_ = fit_above(noisy, (noisy > -0.05) ^ (rng.random(400) < 0.02))
    assert abs(above + 0.05) <= 0.01 and agreement > 0.95


def _spec_doc(goal: dict) -> dict:
    return {
        "name": ENV,
        "gripper": {"position": [0, 3], "openness": 3},
        "entities": {"object": {"position": [4, 7]}, "goal": {"position": [36, 39]}},
        "motions": [{"motion": "reach", "object": "object"}],
        "goal": goal,
    }


def _validation(in_order: float) -> SpecValidation:
    """Figures that meet every criterion but in-order coverage, which is ``in_order``."""
    g = GoalAgreement(agreement=1.0, precision=1.0, recall=1.0, goal_steps=10, success_steps=10, steps=100)
    return SpecValidation("t", ("reach", "goal"), 4, 4, in_order, in_order, g, 0.8, 2, 100)


def test_among_failing_candidates_in_order_coverage_beats_the_prior_order():
    grasp_move = (("reach", "object", None), ("grasp", "object", None), ("move", "object", "goal"))
    push = (("reach", "object", None), ("push", "object", "goal"))
    assert prior_rank(grasp_move) < prior_rank(push)  # the prior prefers grasp → move
    assert not _validation(0.875).passed and _validation(1.0).passed
    failing_prior = rank_key(_validation(0.0), 0.1, grasp_move)
    failing_close = rank_key(_validation(0.875), 0.1, push)
    assert failing_close > failing_prior
    passing = [rank_key(_validation(1.0), 0.1, seq) for seq in (grasp_move, push)]
    assert passing[0] > passing[1] > failing_close  # where both pass, the prior decides


def test_grip_offsets_include_where_the_hand_sits_while_the_object_moves():
    # a pushing expert that touches the object 2 cm high first, then pushes it along +y from
    # 4 cm behind and 6 cm below its point without closing, and lifts off as it slides the
    # last bit: only the steps where the object moves tell the pushing offset
    steps, contact = 70, np.array([0.0, -0.04, -0.06])
    episodes = []
    for k in range(4):
        start_obj = np.array([0.01 * k, 0.6, 0.1])
        obs = np.zeros((steps + 1, 39))
        obs[:, 3] = 1.0  # open throughout
        for t in range(steps + 1):
            obj = start_obj + [0, 0.004 * min(max(0, t - 20), 40), 0]
            if t < 20:
                offset = contact + [0, 0, 0.02 + 0.01 * (20 - t)]
            elif t < 25:
                offset = contact + [0, 0, 0.02]
            elif t < 50:
                offset = contact
            else:
                offset = contact + [0, 0, 0.03 * (t - 49)]
            obs[t, OBJECT1[0] : OBJECT1[1]] = obj
            obs[t, HAND[0] : HAND[1]] = obj + offset - np.asarray(TCP_OFFSET)
        obs[:, GOAL[0] : GOAL[1]] = start_obj + [0, 0.16, 0]
        success = np.linalg.norm(obs[1:, 4:7] - obs[1:, 36:39], axis=1) <= 0.005
        episodes.append(Episode(obs, np.zeros((steps, 4), np.float32), np.zeros(steps), success, "expert"))
    assert all(e.success.any() for e in episodes)
    offsets = grip_offsets(Demonstrations("synthetic-v3", episodes, [], steps, 0), OBJECT1[0])
    assert offsets[0] == (0.0, 0.0, 0.0)
    assert any(np.allclose(o, contact, atol=0.005) for o in offsets), offsets
