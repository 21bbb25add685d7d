"""The report on a synthetic runs folder whose curves are known exactly."""

import csv
import json

import numpy as np
import pytest

from clipmotion.experiments.report import (
    ReportError,
    anchor_curve,
    bootstrap_mean_ci,
    iqm,
    load_groups,
    samples_to_reach,
    stratified_iqm_ci,
    write_report,
)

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
    assert "| button-press-v3 | 100K | not reached |" in text  # samples to 80%: state vs default
    assert "| window-close-v3 | 150K | not reached |" in text
    assert "| CLIP-Motion (state) | 2 | 150K | 0.85 [" in text
    assert "Metaworld v2" in text
    assert "different task sets" not in text  # both rewards cover the same two tasks


def test_rewards_on_different_task_sets_are_flagged(runs, tmp_path):
    make_run(runs, "button-press-v3", "zsrm", 0, [0.1, 0.2, 0.3])
    text = write_report(runs, tmp_path / "out", reps=50).read_text()
    assert "| ZSRM | 1 | 150K | 0.30 [" in text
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
