"""Run every benchmark in ``benchmarks/`` at small sizes and record what each printed (``make bench``).

    .venv/bin/python benchmarks/run_all.py                       # all, small sizes (several minutes)
    .venv/bin/python benchmarks/run_all.py --only ddpg_updates   # one of them

Each benchmark runs in its own process (``sys.executable``, this folder as the working
directory, as the scripts expect) with the arguments in ``BENCHMARKS``, chosen to finish
in a minute or two each on the 2-core machine; the figures in BENCHMARKS.md come from the
longer commands given there. Output and wall time of each go to ``--out``
(``runs/bench/run_all.json``), with the load average before and after, since these machines
are shared and the numbers move with the load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

BENCHMARKS: dict[str, list[str]] = {
    "ddpg_updates": ["bench_ddpg_updates.py", "--threads", "1", "--repeats", "3", "--updates", "50"],
    "state_reward": ["bench_state_reward.py", "--repeats", "3"],
    "render_threads": ["bench_render_threads.py", "--repeats", "1", "--frames", "50", "--sizes", "64"],
    "train_sampling": ["bench_train_sampling.py", "--samples", "500", "--repeats", "1", "--workers", "2"],
    "data": ["bench_data.py", "--repeats", "1", "--frames", "5", "--collect-episodes", "1", "--read-pairs", "200"],
    "vision": ["bench_vision.py", "--threads", "1", "--repeats", "2", "--rn50-repeats", "1"],
    "trial": [
        "bench_trial.py",
        "--steps",
        "2000",
        "--train",
        '{"updates_per_episode": 25, "warmup_samples": 1000, "eval_every": 1000, "eval_episodes": 1, '
        '"agent": {"hidden_dim": 128, "n_step": 3}}',
    ],
    "seed_batch": [
        "bench_seed_batch.py",
        "--seeds",
        "2",
        "--samples",
        "1500",
        "--repeats",
        "1",
        "--train",
        '{"updates_per_episode": 10, "warmup_samples": 500, "eval_episodes": 1, "eval_horizon": 100, '
        '"agent": {"hidden_dim": 64}}',
    ],
    "end_to_end": ["bench_end_to_end.py", "--samples", "1000", "--warmup", "500", "--repeats", "1"],
}
"""name → script and its small-size arguments."""


def run_one(name: str, timeout_s: float) -> dict[str, object]:
    cmd = [sys.executable, *BENCHMARKS[name]]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=HERE, env=env, capture_output=True, text=True, timeout=timeout_s)
        returncode, stdout, stderr = proc.returncode, proc.stdout, proc.stderr
    except subprocess.TimeoutExpired as e:
        returncode, stdout, stderr = None, e.stdout or "", f"timed out after {timeout_s:.0f} s"
        stdout = stdout.decode() if isinstance(stdout, bytes) else stdout
    return {
        "command": " ".join(["python", *BENCHMARKS[name]]),
        "returncode": returncode,
        "wall_s": round(time.perf_counter() - t0, 1),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "stdout": stdout,
        "stderr_tail": "\n".join(stderr.splitlines()[-20:]) if returncode != 0 else "",
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default="", help=f"comma-separated subset of: {', '.join(BENCHMARKS)}")
    p.add_argument("--out", default="runs/bench/run_all.json", help="where to record the results (JSON)")
    p.add_argument("--timeout", type=float, default=900, help="seconds allowed per benchmark")
    args = p.parse_args()
    names = [n for n in args.only.split(",") if n] or list(BENCHMARKS)
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        p.error(f"unknown benchmark(s) {unknown}; known: {', '.join(BENCHMARKS)}")
    results: dict[str, object] = {}
    for name in names:
        print(f"== {name}: python {' '.join(BENCHMARKS[name])}", flush=True)
        r = run_one(name, args.timeout)
        results[name] = r
        print(r["stdout"], end="" if str(r["stdout"]).endswith("\n") else "\n")
        status = "ok" if r["returncode"] == 0 else f"FAILED (exit {r['returncode']})\n{r['stderr_tail']}"
        print(f"-- {name}: {status}, {r['wall_s']} s, load average {r['load_average_before'][0]}", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"recorded in {out}")
    return 0 if all(r["returncode"] == 0 for r in results.values()) else 1  # type: ignore[index]


if __name__ == "__main__":
    sys.exit(main())
