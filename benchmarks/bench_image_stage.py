"""Cost of tracking the stage from images (``motion-image-progress``) against ``motion-image``.

An image-reward episode of ``motion-image`` renders every step and scores the episode's pairs in
one batch at its end. ``motion-image-progress`` also has to label every pair *as the agent acts*
(the next observation carries the stage), one pair per model call; its reward then reuses those
scores for the goal calls (``_episode_similarities``; before 2026-12-18's eleventh session it scored
the batch again). Five ways to run one 100-step episode, alternating:

* ``motion-image``: env steps + renders + one batched scoring of the 100 pairs;
* ``progress, texts cached``: ``ImageStageObservation`` as shipped (the class texts encoded once
  per episode, ``start_episode``), then the reward on the episode's batch;
* ``progress, texts per pair``: the same with the texts encoded at every pair (what a naive
  per-step call of ``similarities`` does);
* ``progress + potential``: ``progress, texts cached`` with the one-frame image potential
  (``potential=CKPT``, :mod:`clipmotion.vision.potential`): the reward also runs ψ̂ on the
  episode's frames, once batched;
* ``progress + potential, eval() at every call``: the same as every scoring call was before
  2026-12-24: ``module.eval()`` at each call (a walk over the whole module tree), where the calls
  now switch only a model left training.

The models are the ``small`` config at 64 px (``results/vision-agents``' models) with random weights
(speed does not depend on them). Medians over ``--repeats`` episodes, one torch thread.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_image_stage.py --repeats 15
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from clipmotion.envs import RenderConfig, make_env
from clipmotion.envs.episode import run_episode
from clipmotion.rewards import Transitions, make_reward
from clipmotion.tasks import load_task
from clipmotion.vision.checkpoint import ModelCard, save_model
from clipmotion.vision.model import ImageCLIP, ModelConfig, PretrainedSource, quiet_open_clip

TASK = "plate-slide-side-v3"


def random_checkpoint(folder: Path, size: int) -> Path:
    task = load_task(TASK)
    config, render = ModelConfig("small", size, 2), RenderConfig(size, "corner2")
    with quiet_open_clip():
        model = ImageCLIP.build(config, render, PretrainedSource("none"))
    path = folder / "motion-image.safetensors"
    save_model(path, model, ModelCard.new(task, "motion", config, render, PretrainedSource("none")))
    return path


def random_potential(folder: Path, size: int) -> Path:
    from clipmotion.vision.potential import KIND, ImagePotential, save_potential

    task = load_task(TASK)
    config, render = ModelConfig("small", size, 1), RenderConfig(size, "corner2")
    with quiet_open_clip():
        model = ImagePotential.build(config, render, task.n + 1, PretrainedSource("none"))
    path = folder / "potential.safetensors"
    save_potential(
        path, model, ModelCard(KIND, task.name, str(task.source), (), config, render, PretrainedSource("none"))
    )
    return path


EVAL_WAY = "progress + potential, eval() at every call"


def switch_to_eval_at_every_call(reward) -> None:  # noqa: ANN001
    """What the scoring calls did before 2026-12-24 (seventeenth session): ``module.eval()`` on every
    call, which walks the whole module tree even when it is in eval mode already; now they switch
    only a model left training (``clipmotion.vision.model.ensure_eval``)."""
    clf, psi = reward.classifier, reward.potential
    for owner, name, module in ((clf, "similarities", clf.model), (clf, "text_features", clf.model),
                                (psi, "predict", psi)):  # fmt: skip
        call = getattr(owner, name)

        def with_eval(*a, _call=call, _module=module, **k):  # noqa: ANN002, ANN003, ANN202
            _module.eval()
            return _call(*a, **k)

        setattr(owner, name, with_eval)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--size", type=int, default=64)
    args = p.parse_args()
    torch.set_num_threads(1)
    import clipmotion.vision  # noqa: F401  (registers the image rewards)

    task = load_task(TASK)
    with tempfile.TemporaryDirectory() as tmp:
        path = random_checkpoint(Path(tmp), args.size)
        image = make_reward("motion-image", task, model=str(path))
        progress = make_reward("motion-image-progress", task, model=str(path))
        naive = make_reward("motion-image-progress", task, model=str(path))
        naive.start_episode = lambda: None  # type: ignore[method-assign]  # texts encoded at every pair
        psi = random_potential(Path(tmp), args.size)
        shaped = make_reward("motion-image-progress", task, model=str(path), potential=str(psi))
        old_eval = make_reward("motion-image-progress", task, model=str(path), potential=str(psi))
        switch_to_eval_at_every_call(old_eval)
        envs = {
            "motion-image": make_env(task, render=image.render_config, seed=0),
            "progress, texts cached": progress.observe(make_env(task, render=image.render_config, seed=0)),
            "progress, texts per pair": naive.observe(make_env(task, render=image.render_config, seed=0)),
            "progress + potential": shaped.observe(make_env(task, render=image.render_config, seed=0)),
            EVAL_WAY: old_eval.observe(make_env(task, render=image.render_config, seed=0)),
        }
        models = {"motion-image": image, "progress, texts cached": progress, "progress, texts per pair": naive,
                  "progress + potential": shaped, EVAL_WAY: old_eval}  # fmt: skip
        actions = np.random.default_rng(0).uniform(-1, 1, (100, 4)).astype(np.float32)
        times: dict[str, list[float]] = {k: [] for k in envs}
        last: dict[str, Transitions] = {}  # each way's latest episode batch
        for r in range(args.repeats + 1):
            for name, env in envs.items():
                t = time.perf_counter()
                steps = run_episode(env, lambda _o, i: actions[i], seed=r, render_fn=env.render)
                frames = np.stack(steps.frames)
                obs = steps.observations
                last[name] = Transitions(obs[:-1], obs[1:], frames=frames[:-1], next_frames=frames[1:])
                models[name].rewards(last[name])
                if r:  # the first round is warm-up
                    times[name].append(time.perf_counter() - t)
        # the reward on the episode batch it has just tracked: the stage tracker's scores reused, against
        # scoring the batch's pairs again (what it did before; ``similarities`` is that scoring)
        tracked, batch = models["progress, texts cached"], last["progress, texts cached"]
        reused, scored = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            tracked.rewards(batch)
            reused.append(time.perf_counter() - t)
            t = time.perf_counter()
            tracked.similarities(batch)
            scored.append(time.perf_counter() - t)
        for env in envs.values():
            env.close()
    base = statistics.median(times["motion-image"])
    print(f"one 100-step episode of {TASK}, small @ {args.size} px, 1 thread, median of {args.repeats}:\n")
    print("| episode | ms | steps/s | × motion-image |")
    print("|---|---|---|---|")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"| {name} | {1000 * m:.0f} | {100 / m:.0f} | {m / base:.2f} |")
    r, sc = statistics.median(reused), statistics.median(scored)
    print(f"\nprogress, texts cached, the reward on its own episode batch: {1000 * r:.1f} ms with the "
          f"tracker's scores reused, {1000 * sc:.1f} ms to score them again (median of {args.repeats})")  # fmt: skip


if __name__ == "__main__":
    main()
