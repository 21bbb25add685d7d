"""The report on a synthetic runs folder whose curves are known exactly; its statistics
against rliable's own functions and against the definitions."""

import csv
import json

import numpy as np
import pytest
from rliable import library as rly
from rliable import metrics

from clipmotion.experiments.report import (
    ReportError,
    aggregate,
    anchor_curve,
    bootstrap_mean_ci,
    group_stats,
    iqm,
    load_groups,
    probability_of_improvement,
    samples_to_reach,
    score_matrix,
    stratified_iqm_ci,
    write_report,
)
from clipmotion.experiments.run_dir import MetricsError, read_metrics

POINTS = [50_000, 100_000, 150_000]
OFFSETS = [-0.1, -0.05, 0.0, 0.05, 0.1]  # symmetric: the seed-mean is the base curve


def make_run(root, task, reward, seed, success, samples=POINTS):
    run = root / task / reward / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"task": task, "reward": reward, "seed": seed}))
    with (run / "metrics.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["samples", "episodes", "success_rate", "success_rate_early"])
        for s, v in zip(samples, success, strict=True):
            w.writerow([s, s // 100, v, v / 2])
    return run


BASE = {
    ("button-press-v3", "motion-state"): [0.2, 0.85, 0.9],
    ("button-press-v3", "default"): [0.1, 0.3, 0.5],
    ("window-close-v3", "motion-state"): [0.5, 0.6, 0.8],
    ("window-close-v3", "default"): [0.2, 0.4, 0.6],
}


@pytest.fixture
def runs(tmp_path):
    root = tmp_path / "runs"
    for (task, reward), base in BASE.items():
        for seed, off in enumerate(OFFSETS):
            make_run(root, task, reward, seed, [b + off for b in base])
    return root


def test_iqm_matches_the_definition():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # middle four: 3..6
    assert iqm([0, 0, 0, 10]) == pytest.approx(0.0)  # one cut from each end: mean of 0, 0
    assert iqm([1, 2, 3]) == pytest.approx(2.0)  # fewer than 4: plain mean
    rng = np.random.default_rng(3)
    for n in (1, 3, 4, 7, 10, 31):
        x = rng.random((n, 2))
        assert iqm(x) == pytest.approx(metrics.aggregate_iqm(x))


def test_groups_curves_and_samples_to_80(runs):
    groups = load_groups(runs)
    assert sorted(groups) == sorted(BASE)
    g = groups[("button-press-v3", "motion-state")]
    points, values = g.table()
    assert points.tolist() == POINTS
    np.testing.assert_allclose([v.mean() for v in values], BASE[("button-press-v3", "motion-state")])
    assert samples_to_reach(points, np.array([v.mean() for v in values])) == 100_000
    assert samples_to_reach(points, np.array([0.1, 0.5, 0.79])) is None


def test_known_aggregate_iqm(runs):
    groups = load_groups(runs)
    tasks = ("button-press-v3", "window-close-v3")
    finals = [np.array([c.success[-1] for c in groups[(t, "motion-state")].curves]) for t in tasks]
    # pooled: 0.8..1.0 and 0.7..0.9 in steps of .05; 10 scores, 2 cut at each end
    pooled = np.sort(np.concatenate(finals))
    expected = pooled[2:8].mean()
    point, lo, hi = stratified_iqm_ci(finals, np.random.default_rng(0), reps=500)
    assert point == pytest.approx(expected) == pytest.approx(0.85)
    assert lo <= point <= hi and hi - lo < 0.2
    # the same as calling rliable directly with its global RNG seeded the same way
    np.random.seed(int(np.random.default_rng(0).integers(2**32 - 1)))
    ref_point, ref_ci = rly.get_interval_estimates(
        {"x": np.stack(finals, axis=1)}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=500
    )
    assert point == pytest.approx(ref_point["x"][0])
    assert (lo, hi) == pytest.approx(tuple(ref_ci["x"][:, 0]))
    # and close to an independent stratified bootstrap written out here (seeds resampled per task)
    rng, x = np.random.default_rng(5), np.stack(finals, axis=1)
    reps = np.array([iqm(x[rng.integers(0, 5, (5, 2)), [0, 1]]) for _ in range(4000)])
    assert lo == pytest.approx(np.quantile(reps, 0.025), abs=0.026)
    assert hi == pytest.approx(np.quantile(reps, 0.975), abs=0.026)


def test_stratified_bootstrap_needs_the_same_seeds_on_every_task():
    with pytest.raises(ValueError, match="same number of runs on every task"):
        stratified_iqm_ci([np.array([0.1, 0.2]), np.array([0.3])], np.random.default_rng(0), reps=10)


def test_probability_of_improvement_against_the_definition():
    rng = np.random.default_rng(0)
    x = np.array([[0.9, 0.2], [1.0, 0.5], [0.8, 0.5]])  # (runs, tasks)
    y = np.array([[0.5, 0.5], [0.7, 0.1]])
    # task 0: X wins all 6 pairs; task 1: 0.2 vs (0.5, 0.1): 1 win; 0.5 vs (0.5, 0.1): tie + win, twice
    expected = (6 / 6 + (1 + 2 * 1.5) / 6) / 2
    p, lo, hi = probability_of_improvement(x, y, rng, reps=300)
    assert p == pytest.approx(expected) == pytest.approx(metrics.probability_of_improvement(x, y))
    assert lo <= p <= hi
    same = probability_of_improvement(x, x, rng, reps=50)
    assert same[0] == pytest.approx(0.5)


def test_aggregate_uses_the_seeds_every_task_has(runs):
    make_run(runs, "button-press-v3", "motion-state", 7, [0.0, 0.0, 0.0])  # seed 7 on one task only
    groups = load_groups(runs)
    m = score_matrix(groups, "motion-state")
    assert m.seeds == [0, 1, 2, 3, 4] and m.left_out == 1 and m.scores.shape == (5, 2, 3)
    (state, default) = aggregate(groups, np.random.default_rng(0), reps=100)
    assert state.reward == "motion-state" and state.left_out == 1
    assert state.iqm[-1] == pytest.approx(0.85)  # seed 7 is not in it


def test_samples_to_80_count_the_seeds_that_never_get_there(tmp_path):
    root = tmp_path / "runs"
    make_run(root, "window-close-v3", "default", 0, [0.5, 0.8, 1.0])
    make_run(root, "window-close-v3", "default", 1, [0.9, 0.9, 1.0])
    make_run(root, "window-close-v3", "default", 2, [0.0, 0.1, 0.2])
    s = group_stats(load_groups(root)[("window-close-v3", "default")], np.random.default_rng(0), reps=50)
    assert s.reach == [100_000, 50_000, None]
    assert s.reach_text() == "2/3 seeds; median 100K"
    make_run(root, "window-close-v3", "default", 3, [0.0, 0.0, 0.0])
    s = group_stats(load_groups(root)[("window-close-v3", "default")], np.random.default_rng(0), reps=50)
    assert s.reach_text() == "2/4 seeds; median > 150K"  # the middle two: 100K and never


def test_bootstrap_interval_covers_the_true_mean_about_95_percent():
    rng = np.random.default_rng(1)
    covered = 0
    trials = 300
    for _ in range(trials):
        seeds = rng.normal(0.5, 0.1, 10)
        lo, hi = bootstrap_mean_ci(seeds, rng, reps=400)
        covered += lo <= 0.5 <= hi
    # the percentile bootstrap under-covers a little with 10 seeds (about 0.92)
    assert 0.86 <= covered / trials <= 0.99


def test_one_seed_interval_is_the_point():
    assert bootstrap_mean_ci(np.array([0.3]), np.random.default_rng(0)) == (0.3, 0.3)


def test_anchor_curves_are_converted_to_environment_steps():
    x, y = anchor_curve("tdmpc2", "window-close-v3")
    assert x[0] == 0 and x[1] == 200_000  # agent step 100K = 200K env steps
    assert y[-1] == pytest.approx(1.0)


def test_write_report(runs, tmp_path):
    path = write_report(runs, tmp_path / "out", reps=200)
    text = path.read_text()
    assert (tmp_path / "out" / "success_curves.png").stat().st_size > 10_000
    assert (tmp_path / "out" / "aggregate_iqm.png").stat().st_size > 5_000
    assert (tmp_path / "out" / "performance_profiles.png").stat().st_size > 5_000
    # motion-state beats default on every seed of both tasks
    assert "| CLIP-Motion (state) | Metaworld default | 2 | 5 / 5 | 150K | **1.00** [1.00, 1.00] |" in text
    # samples to 80%: state vs default (window-close state: seeds end at 0.7, 0.75, 0.8, 0.85, 0.9)
    assert "| button-press-v3 | 5/5 seeds; median 100K | 0/5 seeds; median > 150K |" in text
    assert "| window-close-v3 | 3/5 seeds; median 150K | 0/5 seeds; median > 150K |" in text
    assert "| CLIP-Motion (state) | 2 | 0, 1, 2, 3, 4 | 0 | 150K | 0.85 [" in text
    assert "Metaworld v2" in text
    assert "their first measured point after 0 is at 200K environment samples" in text
    assert "different task sets" not in text  # both rewards cover the same two tasks


def test_report_against_the_anchors_at_matching_samples(tmp_path):
    root = tmp_path / "runs"
    for seed in (0, 1):
        make_run(root, "window-close-v3", "default", seed, [0.0, 0.5, 0.7], samples=[0, 200_000, 400_000])
    text = write_report(root, tmp_path / "out", reps=50).read_text()
    tdmpc2 = anchor_curve("tdmpc2", "window-close-v3")
    sac = anchor_curve("sac", "window-close-v3")
    at = lambda c, x: c[1][list(c[0]).index(x)]  # noqa: E731
    assert f"| window-close-v3 | 200K | 0.50 (n=2) | {at(tdmpc2, 200_000):.2f} | {at(sac, 200_000):.2f} |" in text
    assert f"| window-close-v3 | 400K | 0.70 (n=2) | {at(tdmpc2, 400_000):.2f} | {at(sac, 400_000):.2f} |" in text


def test_rewards_on_different_task_sets_are_flagged(runs, tmp_path):
    make_run(runs, "button-press-v3", "zsrm", 0, [0.1, 0.2, 0.3])
    text = write_report(runs, tmp_path / "out", reps=50).read_text()
    assert "| ZSRM | 1 | 0 | 0 | 150K | 0.30 [" in text
    assert "| ZSRM | Metaworld default | 1 | 1 / 5 | 150K | **0.00** [0.00, 0.00] |" in text
    assert "different task sets" in text


def test_missing_metrics_file_is_named(runs):
    (runs / "button-press-v3" / "default" / "seed3" / "metrics.csv").unlink()
    with pytest.raises(ReportError, match=r"button-press-v3/default/seed3/metrics.csv: missing"):
        load_groups(runs)


def test_malformed_metrics_file_is_named_with_its_line(runs):
    p = runs / "window-close-v3" / "default" / "seed1" / "metrics.csv"
    p.write_text(p.read_text().replace("100000,1000,", "100000,1000,lots"))
    with pytest.raises(ReportError, match=r"window-close-v3/default/seed1/metrics.csv: line 3: "):
        load_groups(runs)


def test_wrong_columns_and_empty_folder(runs, tmp_path):
    p = runs / "window-close-v3" / "default" / "seed0" / "metrics.csv"
    p.write_text("step,success\n1,0.5\n")
    with pytest.raises(ReportError, match=r"seed0/metrics.csv: needs columns 'samples' and 'success_rate'"):
        load_groups(runs)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReportError, match="no run folders"):
        load_groups(tmp_path / "empty")


def test_read_metrics_names_the_file_and_line(tmp_path):
    p = tmp_path / "metrics.csv"
    assert read_metrics(p) == []  # not written yet
    p.write_text("samples,success_rate\n0,0.0\n100,0.5,7\n")
    with pytest.raises(MetricsError, match=r"metrics.csv: line 3: 2 columns in the header"):
        read_metrics(p)
    p.write_text("samples,success_rate\n0,0.0\n100\n")
    with pytest.raises(MetricsError, match=r"line 3"):
        read_metrics(p)
    p.write_text("samples,success_rate\n0,0.0\n")
    assert read_metrics(p, require=("samples",)) == [{"samples": "0", "success_rate": "0.0"}]
    with pytest.raises(MetricsError, match=r"needs columns 'samples' and 'episodes'"):
        read_metrics(p, require=("samples", "episodes"))


def _with_agent(run, **agent):
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "agent": agent}))


def test_split_by_a_config_field_groups_variants_side_by_side(tmp_path):
    root = tmp_path / "runs"
    for precision, base in (("fp32", [0.2, 0.5, 0.9]), ("bf16", [0.1, 0.4, 0.8])):
        for seed, off in enumerate(OFFSETS):
            run = make_run(root / precision, "button-press-v3", "motion-state", seed, [b + off for b in base])
            _with_agent(run, precision=precision, compile=precision == "bf16")
    with pytest.raises(ReportError, match="a second run of button-press-v3 / motion-state / seed 0"):
        load_groups(root)  # unsplit, the variants' seeds collide
    groups = load_groups(root, split=("agent.precision", "agent.compile"))
    fp32, bf16 = "motion-state (precision=fp32, compile=False)", "motion-state (precision=bf16, compile=True)"
    assert set(groups) == {("button-press-v3", fp32), ("button-press-v3", bf16)}
    assert groups[("button-press-v3", bf16)].seeds == [0, 1, 2, 3, 4]
    stats = group_stats(groups[("button-press-v3", bf16)], np.random.default_rng(0))
    assert stats.mean == pytest.approx([0.1, 0.4, 0.8])

    text = write_report(root, tmp_path / "out", split=("agent.precision", "agent.compile"), baseline=fp32).read_text()
    assert f"Does anything beat {fp32}?" in text
    row = next(line for line in text.splitlines() if line.startswith(f"| {bf16} | {fp32} |"))
    assert "| 1 | 5 / 5 | 150K |" in row  # one task, five seeds each, at the last evaluation
    assert "grouped by (task, reward, `agent.precision`, `agent.compile`)" in text


def test_split_and_baseline_errors_name_what_is_there(tmp_path):
    root = tmp_path / "runs"
    _with_agent(make_run(root, "button-press-v3", "motion-state", 0, [0.1, 0.2, 0.3]), precision="fp32")
    with pytest.raises(ReportError, match=r"no field 'agent.width' to split by \(keys at agent: precision\)"):
        load_groups(root, split=("agent.width",))
    with pytest.raises(ReportError, match=r"no field 'trainer.x' to split by \(keys at the top level: agent, reward"):
        load_groups(root, split=("trainer.x",))
    with pytest.raises(ReportError, match=r"--baseline 'fp32' is none of the groups' rewards: 'motion-state'"):
        write_report(root, tmp_path / "out", baseline="fp32")


def test_split_by_a_field_added_later_reads_its_old_value_from_runs_without_it(tmp_path):
    root = tmp_path / "runs"
    _with_agent(make_run(root / "old", "pick-place-v3", "default", 0, [0.1, 0.2, 0.3]), hidden_dim=128)
    _with_agent(make_run(root / "new", "pick-place-v3", "default", 0, [0.1, 0.4, 0.6]), hidden_dim=128, preact_l2=0.01)
    groups = load_groups(root, split=("agent.preact_l2",))
    assert sorted(r for _, r in groups) == ["default (preact_l2=0.0)", "default (preact_l2=0.01)"]
    with pytest.raises(ReportError, match=r"no field 'agent.n_step' to split by"):
        load_groups(root, split=("agent.n_step",))  # its default changed: no guess
    new = root / "new" / "pick-place-v3" / "default" / "seed0"
    config = json.loads((new / "config.json").read_text())
    (new / "config.json").write_text(json.dumps({**config, "warmup_policy": "noisy"}))  # results/warmup-500k
    groups = load_groups(root, split=("warmup_policy",))
    assert sorted(r for _, r in groups) == ["default (warmup_policy=noisy)", "default (warmup_policy=random)"]


def test_report_cli_parses_split_fields():
    from clipmotion.cli import build_parser

    args = build_parser().parse_args(["report", "runs", "--split", "agent.precision, agent.compile"])
    assert args.split == ("agent.precision", "agent.compile") and args.baseline == "default"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["report", "runs", "--split", " , "])


def test_split_by_a_reward_option_leaves_it_out_of_rewards_that_do_not_take_it(tmp_path):
    root = tmp_path / "runs"
    for arm, steps in (("measure", "0"), ("refresh", "100")):
        run = make_run(root / arm, "pick-place-v3", "motion-image", 0, [0.0, 0.1, 0.2])
        config = json.loads((run / "config.json").read_text())
        config["reward_options"] = {"model": "m.safetensors", "refresh_steps": steps}
        (run / "config.json").write_text(json.dumps(config))
    make_run(root / "state", "pick-place-v3", "default", 0, [0.0, 0.3, 0.6])  # no reward_options at all
    groups = load_groups(root, split=("reward_options.refresh_steps",))
    assert sorted(r for _, r in groups) == [
        "default",
        "motion-image (refresh_steps=0)",
        "motion-image (refresh_steps=100)",
    ]
    with pytest.raises(ReportError, match=r"no run has 'reward_options.refresh_step' to split by"):
        load_groups(root, split=("reward_options.refresh_step",))  # misspelt: no run has it


def test_task_claims_judge_the_papers_claim_per_task_within_the_common_budget(tmp_path):
    from clipmotion.experiments.report import task_claims

    root = tmp_path / "runs"
    points = [0, 10_000, 20_000, 30_000]
    curves = {  # (task, reward): per-seed success at `points`
        ("faster-higher", "motion-progress"): [[0, 0.9, 1, 1], [0, 0.8, 1, 1]],
        ("faster-higher", "default"): [[0, 0, 0.2, 0.1], [0, 0, 0.1, 0.3]],
        ("faster-level", "motion-progress"): [[0, 0.9, 1, 1], [0, 1, 1, 1]],
        ("faster-level", "default"): [[0, 0, 1, 1], [0, 0.5, 0.9, 1]],
        ("slower-lower", "motion-progress"): [[0, 0, 0.1, 0.2], [0, 0, 0.3, 0.1]],
        ("slower-lower", "default"): [[0, 0.9, 1, 1], [0, 0.85, 0.9, 1]],
        ("neither", "motion-progress"): [[0, 0.1, 0.3, 0.2], [0, 0.2, 0, 0.4]],
        ("same", "motion-progress"): [[0, 0.9, 1, 1], [0, 0.5, 1, 1]],
        ("same", "default"): [[0, 0.5, 1, 1], [0, 0.9, 1, 1]],
        ("neither", "default"): [[0, 0, 0.5, 0.6], [0, 0.1, 0.2, 0.1]],
    }
    for (task, reward), seeds in curves.items():
        for seed, success in enumerate(seeds):
            make_run(root, task, reward, seed, success, samples=points)
    # a longer default run on one task: compared at the budget both reached, not at its own end
    make_run(root, "faster-higher", "default", 2, [0, 0, 0, 0, 1.0, 1.0], samples=[*points, 40_000, 50_000])
    claims = {c.task: c for c in task_claims(load_groups(root), np.random.default_rng(0), reps=200)}
    assert sorted(claims) == ["faster-higher", "faster-level", "neither", "same", "slower-lower"]
    assert (claims["same"].ends, claims["same"].learns, claims["same"].verdict) == ("level", "as fast", "no difference")
    c = claims["faster-higher"]
    assert c.samples == 30_000 and len(c.final[1]) == 3  # the third default seed, cut at 30K
    assert c.reach == ([10_000, 10_000], [None, None, None])
    assert (c.p, c.lo, c.hi) == (1.0, 1.0, 1.0)
    assert (c.ends, c.learns, c.verdict) == ("higher", "faster", "holds")
    assert (claims["faster-level"].ends, claims["faster-level"].learns) == ("level", "faster")
    assert claims["faster-level"].verdict == "holds"
    assert (claims["slower-lower"].ends, claims["slower-lower"].verdict) == ("lower", "does not hold")
    assert claims["slower-lower"].learns == "slower"
    n = claims["neither"]
    assert (n.learns, n.verdict) == ("neither reaches 80%", "not shown") and n.lo <= 0.5 <= n.hi


def test_report_has_the_task_by_task_claim_table(runs, tmp_path):
    text = write_report(runs, tmp_path / "out", reps=200).read_text()
    section = text.split("## Task by task: does it learn faster and end higher than Metaworld default?")[1]
    rows = [line for line in section.split("\n## ")[0].splitlines() if line.startswith("| button") or
            line.startswith("| window")]  # fmt: skip
    assert len(rows) == 2
    assert rows[0].startswith("| button-press-v3 | CLIP-Motion (state) | 5 / 5 | 150K | 0.90 / 0.50 | 1.00 [1.00, 1.0")
    assert rows[0].endswith("| higher | faster | **holds** |")


def _planned(run, steps):
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "steps": steps}))
    return run


def test_an_unfinished_run_is_left_out_and_listed_not_cutting_its_groups_budget(runs, tmp_path, capsys):
    """One seed still running (50K of 150K) would cut its group's common budget to 50K and turn
    a claim that holds at 150K into "not shown"."""
    running = _planned(make_run(runs, "button-press-v3", "motion-state", 7, [0.0], samples=POINTS[:1]), POINTS[-1])
    _planned(runs / "button-press-v3" / "motion-state" / "seed0", POINTS[-1])  # finished: kept
    groups = load_groups(runs)
    assert groups[("button-press-v3", "motion-state")].seeds == list(range(len(OFFSETS)))
    left: list = []
    load_groups(runs, include_unfinished=True, left_out=left)
    assert left == []
    text = write_report(runs, tmp_path / "out", reps=50).read_text()
    assert "**Left out: 1 unfinished run(s)**" in text
    assert "- `button-press-v3/motion-state/seed7`: 50,000 of 150,000 samples" in text
    claim = "| button-press-v3 | CLIP-Motion (state) | 5 / 5 | 150K |"
    assert claim in text and "**holds**" in next(line for line in text.splitlines() if line.startswith(claim))
    kept = write_report(runs, tmp_path / "kept", reps=50, include_unfinished=True).read_text()
    assert "Left out" not in kept and "| button-press-v3 | CLIP-Motion (state) | 6 / 5 | 50K |" in kept

    from clipmotion.cli import main

    assert main(["report", str(runs), "--out", str(tmp_path / "cli")]) == 0
    assert f"left out (unfinished, 50,000 of 150,000 samples): {running}" in capsys.readouterr().out


def test_a_folder_of_unfinished_runs_only_says_how_to_report_them(tmp_path):
    root = tmp_path / "runs"
    _planned(make_run(root, "button-press-v3", "default", 0, [0.0, 0.2], samples=POINTS[:2]), 500_000)
    with pytest.raises(ReportError, match=r"no finished run \(1 evaluated short.*--include-unfinished"):
        write_report(root, tmp_path / "out", reps=20)
    assert write_report(root, tmp_path / "out", reps=20, include_unfinished=True).is_file()
