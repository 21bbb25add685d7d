"""Offscreen frames/s with Mesa llvmpipe's render threads on and off (issue 15, item 4).

Without a GPU, ``MUJOCO_GL=egl`` renders through Mesa's llvmpipe, which by default starts one
rasteriser thread per core (``LP_NUM_THREADS`` unset; ``FastRenderer`` now sets it to 0
unless the user has set it). An image trial renders one 64 px frame
per step next to other trainings on the same cores; this measures whether those threads pay
there, against ``LP_NUM_THREADS=0`` (rasterise in the calling thread). The setting is read
when the GL context is created, so every measurement is a fresh process: the settings
alternate, ``--repeats`` times each, and the table gives medians and the median of the
per-repeat ratios. Each process renders the same random-action episode, and the frames'
SHA-1 must come out the same under both settings (the check that the setting only changes
speed).

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_render_threads.py --repeats 5
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = """
import hashlib, json, os, sys, time
import numpy as np
from clipmotion.envs import FastRenderer, RenderConfig, make_env
task, size, frames = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
env = make_env(task, seed=0)
env.reset(seed=0)
renderer = FastRenderer(env.sim.model, RenderConfig(size=size))
rng = np.random.default_rng(0)
digest = hashlib.sha1()
for _ in range(10):
    renderer.render(env.sim.data)  # warm-up: shader compilation, first uploads
elapsed = 0.0
for _ in range(frames):
    env.step(rng.uniform(-1, 1, 4))
    t0 = time.perf_counter()
    image = renderer.render(env.sim.data)
    elapsed += time.perf_counter() - t0
    digest.update(image.tobytes())
print(json.dumps({"fps": frames / elapsed, "sha1": digest.hexdigest()}))
"""

POOL = f"LP_NUM_THREADS={os.cpu_count()}"
"""Mesa's own default: a pool of one rasteriser thread per core (set explicitly, because
``FastRenderer`` now sets ``LP_NUM_THREADS=0`` where the variable is unset)."""
SETTINGS = {POOL: str(os.cpu_count()), "LP_NUM_THREADS=0": "0"}


def measure(task: str, size: int, frames: int, threads: str) -> dict:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), LP_NUM_THREADS=threads)
    out = subprocess.run(
        [sys.executable, "-c", CHILD, task, str(size), str(frames)], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="drawer-open-v3")
    p.add_argument("--sizes", default="64,128", help="comma-separated image sides in pixels")
    p.add_argument("--frames", type=int, default=300, help="frames per process")
    p.add_argument("--repeats", type=int, default=5, help="processes per setting and size")
    p.add_argument("--json", help="also write the raw measurements here")
    args = p.parse_args()
    print(
        f"{args.task}, {args.frames} frames a process, {args.repeats} alternating processes per setting; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    raw: dict[str, dict[str, list[dict]]] = {}
    for size in (int(s) for s in args.sizes.split(",")):
        runs: dict[str, list[dict]] = {name: [] for name in SETTINGS}
        for _ in range(args.repeats):
            for name, threads in SETTINGS.items():
                runs[name].append(measure(args.task, size, args.frames, threads))
        digests = {r["sha1"] for rs in runs.values() for r in rs}
        if len(digests) != 1:
            raise SystemExit(f"{size} px: the frames differ between settings or repeats: {sorted(digests)}")
        fps = {name: [r["fps"] for r in rs] for name, rs in runs.items()}
        base, fast = fps[POOL], fps["LP_NUM_THREADS=0"]
        ratio = statistics.median(f / b for f, b in zip(fast, base, strict=True))
        print(
            f"{size:4d} px: {POOL} (Mesa's default) {statistics.median(base):6.1f} frames/s, "
            f"LP_NUM_THREADS=0 {statistics.median(fast):6.1f} frames/s, ratio {ratio:.2f}x (frames identical)"
        )
        raw[str(size)] = runs
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(raw, f, indent=1)


if __name__ == "__main__":
    main()
