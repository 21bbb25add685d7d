"""What each final motion-image-progress agent does, and how well its image stage follows the state's.

`clipmotion label --policy RUN_DIR` runs these agents too (since 2026-12-18: the policy renders its model's
frames and scores them for the stage it observes), but it labels 100-step episodes and does not compare
the image stage with the state's. This script runs each run's
final checkpoint for 5 episodes × 500 steps (the evaluation horizon, seeds 0–4) with the
evaluator's env (rendered, the stage from the image model, `ImageStageObservation`), and labels
the raw states with the state labeller. Per run, one table row: success, the steps per motion
(state labeller, as motion-fractions.md), and the image stage against the state stage (the
running maximum of the state labels, the stage of `motion-progress`, whatever the run's `advance`
rule: the state labeller may skip a motion, slide on plate-slide-side, that the image model
does not) — the fraction of steps where they agree, where the image
stage is ahead (the model advanced on a pair the labeller did not call that motion) and behind.
For a run with an image potential ψ̂ (option `potential`), one more cell: ψ̂ where the agent goes — over
its steps that stay in one state stage k, the within-stage shaping ψ_k(s') − ψ_k(s) of the states
(motion-progress's ψ, the potential's training targets) against ψ̂_k(o') − ψ̂_k(o) of the frames the agent
saw: their means per step and their correlation.

Usage: PYTHONPATH=src python results/image-100k/stage-fractions.py OUT.md RUN_DIR...
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from clipmotion.agents import DDPGAgent  # noqa: E402
from clipmotion.envs import ACTION_DIM, make_env  # noqa: E402
from clipmotion.envs.episode import run_episode  # noqa: E402
from clipmotion.experiments.rewards import build_reward  # noqa: E402
from clipmotion.experiments.run_dir import RunDir, load_checkpoint, load_refreshed_weights  # noqa: E402
from clipmotion.experiments.trainer import TrainConfig  # noqa: E402
from clipmotion.files import atomic_write  # noqa: E402
from clipmotion.rewards import MotionLabeller  # noqa: E402
from clipmotion.tasks import load_task  # noqa: E402
from clipmotion.vision.potential import card_targets, correlation, potential_targets  # noqa: E402

EPISODES, STEPS = 5, 500


def within_stage_steps(values: np.ndarray, stage: np.ndarray) -> np.ndarray:
    """``values[t + 1, k] − values[t, k]`` for the steps ``t`` that stay in one stage ``k``: ``values`` is
    ``(T + 1, n + 1)`` (a potential per frame and stage), ``stage`` ``(T,)`` the stage after each step
    (the one before step 0 is 0)."""
    before = np.concatenate([[0], stage[:-1]])
    t = np.flatnonzero(before == stage)
    return values[t + 1, stage[t]] - values[t, stage[t]]


def row(run_dir: Path) -> str:
    run = RunDir.open(run_dir)
    cfg = TrainConfig.from_dict(run.read_config())
    task = load_task(cfg.task)
    path = run.resolve_checkpoint(None)
    agent_state, state = load_checkpoint(path)
    reward = build_reward(cfg.reward, task, cfg.reward_options)  # nothing here refreshes it: it scores no batch
    load_refreshed_weights(reward, path)  # a run that fine-tuned its model (refresh_steps > 0): those weights
    agent = DDPGAgent(task.obs_dim + reward.stage_dim, ACTION_DIM, cfg.agent, seed=cfg.seed)
    agent.load_state_dict(agent_state)
    env = reward.observe(make_env(task, episode_steps=STEPS, render=reward.render_config, seed=cfg.seed))
    labeller = MotionLabeller(task)
    counts = np.zeros(task.n + 1, dtype=int)
    agree = ahead = behind = 0
    success = 0
    potential = getattr(reward, "potential", None)
    within_state, within_image = [], []  # ψ and ψ̂ steps inside one state stage (runs with a potential)
    targets = card_targets(reward.potential_card) if potential is not None else {}
    render_fn = env.render if potential is not None else None  # the frame just scored: no new render
    try:
        for i in range(EPISODES):
            act = lambda obs, _t: agent.act(obs, state["samples"], eval_mode=True)  # noqa: E731
            steps = run_episode(env, act, seed=i, render_fn=render_fn)
            raw, image_stage = reward.split(steps.observations)
            labels = labeller.labels(raw[:-1], raw[1:])
            counts += np.bincount(labels, minlength=task.n + 1)
            state_stage = np.maximum.accumulate(labels)  # motion-progress's stage, whatever the run's advance
            if potential is not None:
                psi, psi_hat = potential_targets(task, raw, targets), potential.predict(np.stack(steps.frames))
                within_state.append(within_stage_steps(psi, state_stage))
                within_image.append(within_stage_steps(psi_hat, state_stage))
            agree += int((image_stage[1:] == state_stage).sum())
            ahead += int((image_stage[1:] > state_stage).sum())
            behind += int((image_stage[1:] < state_stage).sum())
            success += bool(steps.success.any())
    finally:
        env.close()
    total = counts.sum()
    rule = reward.advance if getattr(reward, "gate", None) is None else f"{reward.advance}, gate {reward.gate}"
    if getattr(reward, "confirm", 1) > 1:
        rule += f", {reward.confirm} in a row"
    fractions = ", ".join(f"{task.label_name(k)} {100 * c / total:.0f}%" for k, c in enumerate(counts) if c)
    psi_cell = "—"
    if potential is not None:
        a, b = np.concatenate(within_state), np.concatenate(within_image)
        r = correlation(a, b)
        psi_cell = f"{a.mean():+.4f} / {b.mean():+.4f}, corr {'-' if r is None else f'{r:.2f}'} ({len(a)} steps)"
    return (
        f"| {run_dir.as_posix().split('results/', 1)[-1]} | {state['samples']} | {rule} "
        f"| {100 * success // EPISODES}% "
        f"| {fractions} | {agree / total:.2f} / {ahead / total:.2f} / {behind / total:.2f} | {psi_cell} |"
    )


def main() -> None:
    out, runs = Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]]
    torch.set_num_threads(1)
    import clipmotion.vision  # noqa: F401  (registers the image rewards)

    lines = [
        "# What each final motion-image-progress agent does (`results/image-100k/stage-fractions.py`)",
        "",
        f"Each run's final checkpoint, {EPISODES} episodes × {STEPS} steps (seeds 0–{EPISODES - 1}), the stage "
        "from its image model as in training and evaluation; steps labelled by the state labeller. The image "
        "model is RANDOMLY INITIALISED and trained here (`results/vision-agents`); a run that fine-tuned it on "
        "its own transitions (`refresh_steps > 0`) is run with the weights its checkpoint saved (`reward-0.pt`).",
        "*Image stage vs state stage*: fractions of the steps where the stage the agent observed (from the image "
        "model's labels, by the run's *advance* rule: `any`, the running maximum; `next`, one stage at a time; "
        "with a gate, only where ψ̂ agrees; *m in a row*, only on the m-th such pair in a row) "
        "equals / is ahead of / is behind the state labeller's running maximum (the stage of `motion-progress`).",
        "*ψ̂ within a stage*: for a run with an image potential, over its steps inside one state stage k, the mean "
        "per step of ψ_k(s') − ψ_k(s) (states) / ψ̂_k(o') − ψ̂_k(o) (the frames it saw), and their correlation.",
        "",
        "| run | samples | advance | success | steps per motion (state labeller) "
        "| image stage vs state stage: same / ahead / behind | ψ̂ within a stage: state / image, corr |",
        "|---|---|---|---|---|---|---|",
    ]
    header = len(lines)
    for run in runs:
        if not (run / "checkpoints").is_dir():
            print(f"stage-fractions: {run} has no checkpoints: left out", file=sys.stderr)
            continue
        lines.append(row(run))
        print(lines[-1])
    atomic_write(out, "\n".join(lines) + "\n")
    print(f"wrote {out} ({len(lines) - header} runs)")


if __name__ == "__main__":
    main()
