"""Every committed ``results/**/REPORT.md`` is regenerated from the committed run folders.

The mechanism (see ``results/README.md``): ``git ls-files results`` lists the reports; each
report's folder has a README.md that records the ``clipmotion report RUNS --out FOLDER``
command; the committed files under RUNS are copied into a temporary tree, the report is
written from them into a temporary folder, and its table lines must equal the committed ones.
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from clipmotion.cli import build_parser
from clipmotion.experiments.report import write_report

REPO = Path(__file__).resolve().parents[1]
COMMAND = re.compile(r"clipmotion report[ \t]+([^\n`]*)")


def git_files(repo: Path, under: str) -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-z", "--", under], cwd=repo, capture_output=True, text=True, check=True
    ).stdout
    return sorted(f for f in out.split("\0") if f)


def committed_reports(repo: Path) -> list[str]:
    return [f for f in git_files(repo, "results") if Path(f).name == "REPORT.md"]


def report_command(repo: Path, folder: str):
    """The parsed ``clipmotion report`` command in ``folder/README.md`` that writes into ``folder``."""
    readme = repo / folder / "README.md"
    if not readme.is_file():
        raise AssertionError(f"{folder}/REPORT.md is committed but {folder}/README.md (its command) is not there")
    parser = build_parser()
    found = []
    for m in COMMAND.finditer(readme.read_text()):
        args = parser.parse_args(["report", *shlex.split(m.group(1), comments=True)])
        found.append(args.out or args.runs)
        if Path(args.out or args.runs) == Path(folder):
            return args
    raise AssertionError(
        f"{folder}/README.md records no `clipmotion report RUNS --out {folder}` command (found --out: {found})"
    )


def tables(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("|")]


def regenerate(repo: Path, report: str, tmp: Path) -> tuple[list[str], list[str]]:
    """(committed table lines, regenerated table lines) of one committed REPORT.md."""
    folder = str(Path(report).parent)
    args = report_command(repo, folder)
    runs = git_files(repo, args.runs)
    if not any(Path(f).name == "metrics.csv" for f in runs):
        raise AssertionError(f"{report}: no committed metrics.csv under {args.runs} to regenerate it from")
    for f in runs:  # only what is committed: no local runs, no checkpoints
        (tmp / "tree" / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(repo / f, tmp / "tree" / f)
    anchors = repo / args.anchors if args.anchors else None
    new = write_report(tmp / "tree" / args.runs, tmp / "out", args.metric, anchors, seed=args.seed, reps=args.bootstrap,
                       split=args.split, baseline=args.baseline)  # fmt: skip
    return tables((repo / report).read_text()), tables(new.read_text())


@pytest.mark.parametrize("report", committed_reports(REPO) or ["(none committed yet)"])
def test_committed_report_is_regenerated_from_committed_runs(report, tmp_path):
    if report == "(none committed yet)":
        # Nothing to regenerate is a fact to check, not a skip: every REPORT.md git lists is a case above.
        assert committed_reports(REPO) == []
        return
    committed, regenerated = regenerate(REPO, report, tmp_path)
    assert committed, f"{report} has no tables"
    assert regenerated == committed, f"{report} differs from the report regenerated from its committed runs"


# ---------------------------------------------------------------- the mechanism on a fixture


def _run(root: Path, task: str, reward: str, seed: int, success: list[float]) -> None:
    run = root / task / reward / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"task": task, "reward": reward, "seed": seed}))
    rows = ["samples,episodes,success_rate,success_rate_early"]
    rows += [f"{i * 1000},{i * 10},{v},{v}" for i, v in enumerate(success)]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")


def _git(repo: Path, *args: str) -> None:
    subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "HOME": str(repo), "PATH": "/usr/bin:/bin"})  # fmt: skip


@pytest.fixture
def fixture_repo(tmp_path) -> Path:
    """A tiny repository with one committed-style result: results/tiny/ (runs, README, REPORT.md)."""
    repo = tmp_path / "repo"
    folder = repo / "results" / "tiny"
    for seed, offset in enumerate((0.0, 0.1)):
        _run(folder / "runs", "button-press-v3", "motion-state", seed, [0.0, 0.5 + offset, 0.8 + offset])
        _run(folder / "runs", "button-press-v3", "default", seed, [0.0, 0.2 + offset, 0.4 + offset])
    (folder / "README.md").write_text(
        "# tiny\n\n```bash\nclipmotion report results/tiny/runs --out results/tiny --bootstrap 100\n```\n"
    )
    write_report(folder / "runs", folder, reps=100)
    (repo / ".gitignore").write_text((REPO / ".gitignore").read_text())
    (folder / "runs" / "button-press-v3" / "default" / "seed0" / "checkpoints").mkdir()
    (folder / "runs" / "button-press-v3" / "default" / "seed0" / "checkpoints" / "latest").write_text("x")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "commit", "-q", "-m", "tiny result")
    return repo


def test_the_mechanism_regenerates_a_committed_result(fixture_repo, tmp_path):
    assert committed_reports(fixture_repo) == ["results/tiny/REPORT.md"]
    files = git_files(fixture_repo, "results/tiny/runs")
    assert "results/tiny/runs/button-press-v3/default/seed0/metrics.csv" in files  # the ignore rule keeps them
    assert not any("checkpoints" in f for f in files)  # and leaves checkpoints out
    committed, regenerated = regenerate(fixture_repo, "results/tiny/REPORT.md", tmp_path / "a")
    assert len(committed) > 10 and regenerated == committed


def test_the_mechanism_fails_on_a_changed_run(fixture_repo, tmp_path):
    metrics = fixture_repo / "results/tiny/runs/button-press-v3/motion-state/seed1/metrics.csv"
    metrics.write_text(metrics.read_text().replace("0.9", "0.3"))
    committed, regenerated = regenerate(fixture_repo, "results/tiny/REPORT.md", tmp_path / "a")
    assert regenerated != committed


def test_the_mechanism_fails_without_committed_runs_or_command(fixture_repo, tmp_path):
    _git(fixture_repo, "rm", "-r", "-q", "--cached", "results/tiny/runs")
    with pytest.raises(AssertionError, match="no committed metrics.csv under results/tiny/runs"):
        regenerate(fixture_repo, "results/tiny/REPORT.md", tmp_path / "a")
    (fixture_repo / "results/tiny/README.md").write_text("clipmotion report results/tiny/runs --out elsewhere\n")
    with pytest.raises(AssertionError, match="records no `clipmotion report RUNS --out results/tiny`"):
        regenerate(fixture_repo, "results/tiny/REPORT.md", tmp_path / "b")


def committed_script_inputs(folder: str, suffix: str, script: str, tmp: Path):
    """A results script's module and a copy of the committed files under ``folder`` ending in
    ``suffix`` (its inputs: only what is committed), laid out under ``tmp`` as in ``folder``."""
    files = git_files(REPO, folder)
    inputs = [f for f in files if f.endswith(suffix)]
    assert f"{folder}/{script}" in files and inputs, f"no committed {script} or *{suffix} under {folder}"
    for f in inputs:
        dest = tmp / Path(f).relative_to(folder)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(REPO / f, dest)
    return results_script(f"{folder}/{script}")


def results_script(path: str):
    """The module of the results script at ``path`` (relative to the repository root)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"results_{Path(path).stem.replace('-', '_')}", REPO / path)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str((REPO / path).parent))  # as running it does: it imports its neighbours
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str((REPO / path).parent))
    return module


def test_vision_agents_table_is_regenerated_from_committed_metrics(tmp_path):
    """results/vision-agents/table.md (quoted by its README) comes from the committed eval-model files."""
    folder = "results/vision-agents"
    assert f"{folder}/table.md" in git_files(REPO, folder)
    summarize = committed_script_inputs(folder, "-eval/metrics.json", "summarize.py", tmp_path)
    assert summarize.table(tmp_path) == (REPO / folder / "table.md").read_text()


def test_image_refresh_table_is_regenerated_from_committed_refresh_logs(tmp_path):
    """results/image-100k/refresh.md (quoted by its README) comes from the committed refresh.csv files."""
    folder = "results/image-100k"
    assert f"{folder}/refresh.md" in git_files(REPO, folder)
    plot_refresh = committed_script_inputs(folder, "/refresh.csv", "plot_refresh.py", tmp_path)
    assert plot_refresh.table(plot_refresh.read_logs(tmp_path)) == (REPO / folder / "refresh.md").read_text()


def test_per_run_sections_are_kept_where_the_checkpoints_are_gone(tmp_path, capsys):
    """stage-trace.md and gripper-probe.md (results/sections.py): a run with checkpoints gets a new
    section, a run without them keeps its committed one, and a run with neither is left out."""
    sections = results_script("results/sections.py")
    fresh, gone, never = (tmp_path / name for name in ("fresh", "gone", "never"))
    (fresh / "checkpoints").mkdir(parents=True)
    out = tmp_path / "trace.md"
    out.write_text(f"# head\n\n## {fresh} (old)\n\nold fresh\n\n## {gone} (trained on default)\n\nkept\n")
    body = sections.run_sections(out, [gone, never, fresh], lambda run: [f"## {run} (new)", "", "new", ""])
    sections.write(out, ["# head", ""], body)
    assert out.read_text() == f"# head\n\n## {gone} (trained on default)\n\nkept\n\n## {fresh} (new)\n\nnew\n\n"
    assert f"{never} has no checkpoints and no section yet: left out" in capsys.readouterr().err


def test_pick_place_seed_table_is_regenerated_from_committed_trials():
    """results/pick-place-seeds.md (quoted by results/README.md and issue 12's notes) comes from the
    committed config.json + metrics.csv files, every variant's trials seed by seed."""
    assert "results/pick-place-seeds.md" in git_files(REPO, "results")
    seed_table = results_script("results/seed-table.py")
    text = seed_table.table(REPO, "pick-place-v3")
    assert text == (REPO / "results" / "pick-place-seeds.md").read_text()
    rows = {line.split(" | ")[0][2:]: line.split(" | ") for line in tables(text)[2:]}
    assert rows["motion-progress"][1:7] == ["1.0", "0.9", "0.1", "0.4", "0.0", "1.0"]  # grid-500k, six seeds
    assert "default" in rows and not any("/baseline" in r[-1] for r in rows.values())
    assert rows["motion-progress agent.hidden_dim=256"][3:6] == ["0.8", "", "0.0 (300K)"]  # width-500k: seed 2 to 500K
    assert rows["motion-progress warmup_policy=noisy"][3] == "0.8" and rows["default warmup_policy=noisy"][3] == "1.0"
    assert rows["motion-progress counterfactual_stages=true"][1:3] == ["0.0", "0.0"]  # crm-500k


def test_seed_table_takes_counterfactual_trials_with_the_grid_replay_window():
    """A counterfactual-stages trial (results/crm-500k) follows the grid's protocol when its buffer holds
    the newest 100K samples once per stage: 5 lanes for pick-place's 4 motions, so 500000 transitions."""
    variant = results_script("results/seed-table.py").variant
    config = json.loads((REPO / "results/grid-500k/runs/pick-place-v3/motion-progress/seed0/config.json").read_text())
    assert variant(config) == "motion-progress"
    crm = {**config, "counterfactual_stages": True, "buffer_size": 500000}
    assert variant(crm) == "motion-progress counterfactual_stages=true"
    assert variant({**crm, "buffer_size": 100000}) is None  # 20K samples a lane: another window
    assert variant({**config, "reward_options": {"stage_pay": 1.0}, "counterfactual_stages": True,
                    "buffer_size": 500000}) == "motion-progress stage_pay=1 counterfactual_stages=true"  # fmt: skip
    assert variant({**config, "warmup_policy": "noisy"}) == "motion-progress warmup_policy=noisy"  # warmup-500k
    assert variant({**config, "warmup_policy": "random"}) == "motion-progress"


def test_image_scoreboard_is_regenerated_from_committed_trials():
    """results/image-100k/scoreboard.md (issue 15's last goal, task by task) comes from the committed
    config.json + metrics.csv files of the image trials and the state trials beside them."""
    assert "results/image-100k/scoreboard.md" in git_files(REPO, "results/image-100k")
    scoreboard = results_script("results/image-scoreboard.py")
    text = scoreboard.table(REPO)
    assert text == (REPO / "results/image-100k/scoreboard.md").read_text()
    rows = {line.split(" | ")[0][2:]: line.split(" | ") for line in tables(text)[2:8]}
    assert rows["drawer-open-v3"][3] == "0.83 (n=3) `image-gate/gate-next`"  # 0.8 / 0.8 / 0.9 at 100K


def test_200k_image_scoreboard_is_regenerated_from_committed_trials():
    """results/image-200k/scoreboard.md: push-back's image trials continued to 200K against the state
    trials of the same agent in results/progress-300k."""
    folders = ("results/image-200k", "results/progress-300k")
    assert "results/image-200k/scoreboard.md" in git_files(REPO, "results/image-200k")
    text = results_script("results/image-scoreboard.py").table(REPO, 200_000, 2, folders)
    assert text == (REPO / "results/image-200k/scoreboard.md").read_text()
    rows = {line.split(" | ")[0][2:]: line.split(" | ") for line in tables(text)[2:8]}
    default, zsrm, image = rows["push-back-v3"][1:4]
    assert default == "0.00 (n=3)"  # progress-300k: 0.0 at every evaluation to 300K
    assert (zsrm, image) == ("0.00 (n=2) `image-200k/measure`", "0.00 (n=2) `image-200k/gate-confirm`")


def test_image_scoreboard_verdicts():
    """At least 0.1 above both others: a win; equal to the higher or within 0.1 of it: a tie; else who
    is ahead; no image arm with enough seeds is said so, not counted as a loss."""
    verdict = results_script("results/image-scoreboard.py").verdict
    arm = lambda *s: ("x (f)", dict(enumerate(s)))  # noqa: E731
    assert verdict(arm(0.5, 0.7), arm(0.0), arm(0.5), True, 2) == "**motion-image beats both**"
    assert verdict(arm(0.1, 0.0), arm(0.0), arm(0.0), True, 2) == "tie (within 0.1)"  # one success in 20
    assert verdict(arm(0.2, 0.0), arm(0.0), arm(0.0), True, 2) == "**motion-image beats both**"  # 0.1 ahead
    assert verdict(arm(0.1, 0.0), arm(0.0), arm(0.0), True, 2, margin=0.0) == "**motion-image beats both**"
    assert verdict(arm(0.0, 0.0), arm(0.0), arm(0.0), True, 2) == "tie"
    assert verdict(arm(0.0, 0.0), arm(0.0), arm(0.0), True, 2, margin=0.0) == "tie"  # no margin: still no lead
    assert verdict(arm(0.9, 0.9), arm(0.0), arm(0.95), True, 2) == "tie (within 0.1)"
    assert verdict(arm(0.2, 0.2), arm(0.0), arm(0.9), True, 2) == "default ahead"
    assert verdict(arm(0.2, 0.2), arm(0.5), arm(0.3), True, 2) == "ZSRM ahead"
    assert verdict(None, arm(0.0), arm(0.3), True, 2) == "image arms with fewer than 2 seeds"
    assert verdict(None, None, None, False, 2) == "not run"
