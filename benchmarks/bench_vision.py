"""Speed of the CLIP-Motion image model on this machine's CPUs.

* inference: image pairs per second, one episode (100 pairs) per batch, for the small
  config (64 px) and RN50-quickgelu at its default 224 px: uint8 frames in, labels out
  (normalise + resize, image tower, cosine against the cached text embeddings), in fp32
  and under bf16 autocast (``reward_options={"precision": "bf16"}``), alternating;
* fine-tuning: pairs per second of a training step (forward both towers, backward,
  AdamW) at the given batch size, in fp32 and under bf16 autocast
  (``clipmotion finetune --precision bf16``), alternating.

Weights are random (speed does not depend on them). Medians over ``--repeats``.

    .venv/bin/python benchmarks/bench_vision.py --threads 1
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np
import torch
import torch.nn.functional as F

from clipmotion.envs import RenderConfig
from clipmotion.vision.model import ImageCLIP, ModelConfig, PretrainedSource, quiet_open_clip, tokenizer

TEXTS = [
    "an unwanted motion of the robot arm",
    "reach the puck",
    "grasp the puck",
    "move the puck to the goal",
    "the puck is at the goal",
]


def build(arch: str, size: int) -> ImageCLIP:
    with quiet_open_clip():
        return ImageCLIP.build(ModelConfig(arch, size, 2), RenderConfig(size, "corner2"), PretrainedSource("none"))


def inference(arch: str, size: int, pairs: int, repeats: int) -> dict[str, list[float]]:
    """Pairs/s in fp32 and under bf16 autocast (the CPU's matrix units), alternating."""
    model = build(arch, size).eval()
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (pairs + 1, size, size, 3), dtype=np.uint8)  # one episode
    rates: dict[str, list[float]] = {"fp32": [], "bf16": []}
    with torch.no_grad():
        text = model.encode_text(tokenizer(arch)(TEXTS))
        for r in range(repeats + 1):
            for precision in rates:
                t = time.perf_counter()
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
                    image = model.encode_image(model.pixels(frames[:-1], frames[1:]))
                (F.normalize(image.float(), dim=-1) @ text.T).argmax(1)
                if r:  # the first is warm-up
                    rates[precision].append(pairs / (time.perf_counter() - t))
    return rates


def training(arch: str, size: int, batch: int, steps: int) -> dict[str, list[float]]:
    """Pairs/s of a training step in fp32 and under bf16 autocast (``finetune --precision``),
    alternating step by step, each precision with its own model and optimiser."""
    rng = np.random.default_rng(0)
    o = rng.integers(0, 256, (batch, size, size, 3), dtype=np.uint8)
    o2 = rng.integers(0, 256, (batch, size, size, 3), dtype=np.uint8)
    y = torch.from_numpy(rng.integers(0, len(TEXTS), batch))
    tokens = tokenizer(arch)(TEXTS)
    setups = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(0)
        model = build(arch, size).train()
        model.clip.token_embedding.requires_grad_(False)
        setups[precision] = model, torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-4)
    rates: dict[str, list[float]] = {"fp32": [], "bf16": []}
    for s in range(steps + 1):
        for precision, (model, opt) in setups.items():
            t = time.perf_counter()
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
                logits = model(model.pixels(o, o2), tokens)
            loss = F.cross_entropy(logits.float(), y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if s:  # the first is warm-up
                rates[precision].append(batch / (time.perf_counter() - t))
    return rates


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--rn50-repeats", type=int, default=3, help="0 leaves the RN50 rows out")
    p.add_argument("--json", default="", help="also write the results here")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    out = {
        "threads": args.threads,
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "cuda": torch.cuda.is_available(),
        "loadavg_start": os.getloadavg()[0],
        "torch": torch.__version__,
    }
    runs = [
        ("inference small 64px (pairs/s, batch 100)", lambda: inference("small", 64, 100, args.repeats)),
        (
            "inference RN50-quickgelu 224px (pairs/s, batch 100)",
            lambda: inference("RN50-quickgelu", 224, 100, args.rn50_repeats),
        ),
        ("fine-tune small 64px (pairs/s, batch 64)", lambda: training("small", 64, 64, args.repeats)),
        (
            "fine-tune RN50-quickgelu 224px (pairs/s, batch 16)",
            lambda: training("RN50-quickgelu", 224, 16, args.rn50_repeats),
        ),
    ]
    if args.rn50_repeats == 0:  # the small config alone (RN50 under bf16 takes minutes per step without bf16 units)
        runs = [run for run in runs if "RN50" not in run[0]]
    for name, fn in runs:
        result = fn()
        for variant, rates in result.items() if isinstance(result, dict) else [("", result)]:
            label = f"{name} {variant}".strip()
            out[label] = {"median": statistics.median(rates), "runs": [round(r, 2) for r in rates]}
            print(
                f"{label:<60} median {statistics.median(rates):8.1f}   runs {[round(r, 1) for r in rates]}", flush=True
            )
        if isinstance(result, dict):
            ratios = [b / f for b, f in zip(result["bf16"], result["fp32"], strict=True)]
            out[f"{name} bf16/fp32"] = round(statistics.median(ratios), 2)
            print(f"{name + ' bf16/fp32':<60} median ratio {statistics.median(ratios):.2f}", flush=True)
    out["loadavg_end"] = os.getloadavg()[0]
    print(
        f"threads {args.threads}, load average {out['loadavg_start']:.1f} -> {out['loadavg_end']:.1f}, "
        f"GPU: {'yes' if out['cuda'] else 'none'}"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
