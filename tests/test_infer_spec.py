"""``clipmotion infer-spec``: a spec proposed from scripted-expert rollouts (issue 14, item 3)."""

import numpy as np
import pytest

from clipmotion.cli import main
from clipmotion.data.infer_spec import doc_toml, fit_threshold, infer_spec, prior_rank, sequences
from clipmotion.data.validation import score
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
