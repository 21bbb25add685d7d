"""Data collection and datasets: collection speed, rendering speed-up, size on disk, read speed.

1. **Collection**: transitions/s of ``collect`` in-process with images (policy, step,
   render, label, compress and write), over ``--repeats`` fresh small datasets.
2. **Rendering**: ms per frame of our :class:`FastRenderer` against Metaworld's default
   ``gym.make("Meta-World/MT1", ..., render_mode="rgb_array", width, height, camera_name)``
   then ``env.render()``, interleaved in one run; the ratio of the medians.
3. **On disk**: bytes per transition and the compression ratio of a dataset folder
   (``--dataset``, else the collection benchmark's last dataset).
4. **Reading**: pairs/s of ``PairDataset`` random access and of a shuffled ``DataLoader``.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_data.py --repeats 5 --dataset datasets/pick-place-v3
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import common  # noqa: F401  (MUJOCO_GL)
from clipmotion.data.collect import CollectConfig, collect
from clipmotion.data.dataset import PairDataset, summarize
from clipmotion.envs import make_env


def bench_collect(args: argparse.Namespace, root: Path) -> tuple[list[float], Path]:
    rates = []
    last = root / "collect-0"
    for r in range(args.repeats):
        cfg = CollectConfig(
            task=args.task,
            samples=args.collect_episodes * 100,
            image_size=args.size,
            camera=args.camera,
            seed=100 + r,
            episodes_per_shard=args.collect_episodes,
        )
        last = root / f"collect-{r}"
        t0 = time.perf_counter()
        res = collect(cfg, last, progress=False)
        rates.append(res.transitions / (time.perf_counter() - t0))
    return rates, last


def bench_render(args: argparse.Namespace, size: int) -> dict[str, float]:
    import metaworld  # noqa: F401

    ours = make_env(args.task, render={"size": size, "camera": args.camera}, seed=0)
    theirs = gym.make(
        "Meta-World/MT1",
        env_name=args.task,
        seed=0,
        render_mode="rgb_array",
        width=size,
        height=size,
        camera_name=args.camera,
        disable_env_checker=True,
    )
    ours.reset(seed=0)
    theirs.reset(seed=0)
    ours.render(), theirs.render()  # create the GL contexts outside the timing
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {"ours": [], "metaworld": []}
    for _ in range(args.repeats):
        for name, env in (("ours", ours), ("metaworld", theirs)):
            per = []
            for _ in range(args.frames):
                env.step(rng.uniform(-1, 1, 4).astype(np.float32))
                t0 = time.perf_counter()
                img = env.render()
                per.append(time.perf_counter() - t0)
            assert img.shape == (size, size, 3)
            times[name].append(statistics.median(per))
    ours.close()
    theirs.close()
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    return {"ours_ms": med["ours"], "metaworld_ms": med["metaworld"], "speedup": med["metaworld"] / med["ours"]}


def bench_read(directory: Path, args: argparse.Namespace) -> dict[str, float]:
    from torch.utils.data import DataLoader

    ds = PairDataset(directory, split="train", val_fraction=0.1, seed=0)
    rng = np.random.default_rng(0)
    random_rates, loader_rates = [], []
    for _ in range(args.repeats):
        idx = rng.integers(0, len(ds), args.read_pairs)
        t0 = time.perf_counter()
        for i in idx:
            ds[int(i)]
        random_rates.append(len(idx) / (time.perf_counter() - t0))
        loader = DataLoader(ds, batch_size=64, shuffle=True, num_workers=0)
        t0, n = time.perf_counter(), 0
        for batch in loader:
            n += len(batch.label)
            if n >= args.read_pairs:
                break
        loader_rates.append(n / (time.perf_counter() - t0))
    return {
        "random_access_pairs_s": statistics.median(random_rates),
        "dataloader_pairs_s": statistics.median(loader_rates),
        "pairs": len(ds),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="pick-place-v3")
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--camera", default="corner2")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--frames", type=int, default=20, help="frames per render timing")
    p.add_argument("--collect-episodes", type=int, default=2, help="episodes per collection timing")
    p.add_argument("--read-pairs", type=int, default=2000)
    p.add_argument("--dataset", help="dataset folder for the size and read figures")
    p.add_argument("--json", help="also write the results here")
    args = p.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-data-"))
    out: dict[str, object] = {"args": vars(args), "loadavg_start": os.getloadavg()}
    try:
        rates, last = bench_collect(args, root)
        out["collect_transitions_s"] = {"median": statistics.median(rates), "all": rates}
        print(
            f"collect in-process, {args.size}px images: median {statistics.median(rates):.1f} transitions/s "
            f"({', '.join(f'{r:.1f}' for r in rates)})"
        )
        for size in sorted({args.size, 128}):
            r = bench_render(args, size)
            out[f"render_{size}px"] = r
            print(
                f"render {size}px {args.camera}: ours {r['ours_ms']:.1f} ms, Metaworld default "
                f"{r['metaworld_ms']:.1f} ms a frame -> {r['speedup']:.1f}x"
            )
        directory = Path(args.dataset) if args.dataset else last
        s = summarize(directory)
        out["disk"] = {
            "dataset": str(directory),
            "transitions": s.transitions,
            "bytes": s.bytes,
            "bytes_per_transition": s.bytes_per_transition,
            "compression_ratio": s.compression_ratio,
            "raw_bytes_per_transition": s.raw_bytes / s.transitions,
        }
        print(
            f"on disk ({directory}, {s.transitions} transitions): {s.bytes_per_transition:.0f} bytes/transition, "
            f"compression ratio {s.compression_ratio:.2f} (raw {s.raw_bytes / s.transitions:.0f} bytes/transition)"
        )
        r = bench_read(directory, args)
        out["read"] = r
        print(
            f"read ({r['pairs']} train pairs): random access {r['random_access_pairs_s']:.0f} pairs/s, "
            f"DataLoader(batch 64, shuffle, 0 workers) {r['dataloader_pairs_s']:.0f} pairs/s"
        )
    finally:
        shutil.rmtree(root, ignore_errors=True)
    out["loadavg_end"] = os.getloadavg()
    print(f"load average (1 min) at start / end: {out['loadavg_start'][0]:.1f} / {out['loadavg_end'][0]:.1f}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
