"""``clipmotion demo``: the embedded end-to-end demo (no cluster, no GPU, no downloads).

1. label an expert and a random episode of a task with the state labeller;
2. train DDPG briefly with the motion-state reward and with Metaworld's default reward
   (a two-trial grid, in-process);
3. write the report (REPORT.md + plots) of those runs;
4. render an annotated GIF of the expert and one of the trained motion-state agent.

About 10 minutes on 2 CPU cores with the defaults. Rerunning it reuses finished runs.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from clipmotion.data.labelling import format_report, label_report
from clipmotion.tasks import load_task

DEMO_TRAIN = {
    "eval_episodes": 5,
    "updates_per_episode": 25,
    "warmup_samples": 5_000,
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the embedded demo: label, train briefly, report, render")
    p.add_argument("--task", default="button-press-v3", help="task of the demo (default: an easy one)")
    p.add_argument("--steps", type=int, default=30_000, help="training samples per reward (default 30000)")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--out", default="runs/demo", help="where the demo writes (default runs/demo)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def _section(title: str) -> None:
    print(f"\n== {title}\n", flush=True)


def run(args: argparse.Namespace) -> int:
    from clipmotion.experiments.episode_video import annotate, record, write_video
    from clipmotion.experiments.grid import GridConfig, run_folder, run_grid
    from clipmotion.experiments.report import write_report
    from clipmotion.experiments.run_dir import RunDir

    start = time.perf_counter()
    task = load_task(args.task)
    out = Path(args.out)

    _section(f"1. Label an expert and a random episode of {task.name} with the state labeller")
    for policy in ("expert", "random"):
        print(format_report(label_report(task, policy, episodes=1, seed=args.seed)))
        print()

    _section(f"2. Train DDPG for {args.steps:,} samples with the motion-state and the default reward")
    grid = GridConfig(
        tasks=(task.name,),
        rewards=("motion-state", "default"),
        seeds=(args.seed,),
        steps=args.steps,
        eval_every=args.eval_every,
        train=DEMO_TRAIN,
    )
    run_grid(grid, out / "grid")
    runs = out / "grid" / "runs"
    for trial in grid.trials:
        last = RunDir(run_folder(out / "grid", trial)).read_metrics()[-1]
        late, early = float(last["success_rate"]), float(last["success_rate_early"])
        print(f"  {trial.reward:<13} after {int(last['samples']):>7,} samples: success {late:.0%} (500 steps), "
              f"{early:.0%} (100 steps)")  # fmt: skip

    _section("3. Report")
    report_path = write_report(runs, out / "report")
    print(f"  {report_path}")

    _section("4. Annotated episodes")
    agent = run_folder(out / "grid", grid.trials[0])
    gifs = []
    for name, policy in (("expert", "expert"), ("motion-state-agent", str(agent))):
        ep = record(task, policy, seed=args.seed, size=192)
        gifs.append(write_video(annotate(ep, task), out / f"{task.name}-{name}.gif"))
        print(f"  {gifs[-1]}  ({'success' if ep.success.any() else 'no success'})")

    _section("Where everything is")
    print(f"  runs (config, metrics.csv, TensorBoard, checkpoints): {runs}/")
    print(f"  report: {report_path} (+ success_curves.png, aggregate_iqm.png)")
    print(f"  annotated GIFs: {', '.join(str(g) for g in gifs)}")
    print(f"\ndemo finished in {time.perf_counter() - start:.0f} s")
    return 0
