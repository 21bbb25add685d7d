"""Offline: would a stage gate on the image potential ψ̂ keep the image stage with the state stage?

For each run's final checkpoint (5 episodes × 500 steps, seeds 0–4, as `../image-100k/stage-fractions.py`)
and for the held-out agent episodes of the task's dataset (`datasets/agents-heldout/<task>`, agents the
model never saw), record per step the image model's label (with the run's `min_confidence`), ψ̂ of the
next frame at every stage, and the state labeller's label. Then replay each stage rule over the recorded
labels (the actions stay those of the run's own rule, `advance=next`; a gate would change what the agent
observes, so this is what the rule does on these states, not what an agent trained with it would do):

* `next`: `k + 1` on a pair labelled `k + 1` (the runs' rule);
* `gate τ` (one τ for every stage): the same, and only where `ψ̂_k(o') ≥ τ`, the potential of the frame
  the pair ends on at the stage it leaves;
* `gate q` (the thresholds of GATES.json, `calibrate.py`): per stage, `ψ̂_k(o') ≥ τ_k`, τ_k the
  q-quantile of ψ̂_k where real motions k + 1 begin in the model's training data;
* `gate q, m in a row` (the reward's option `confirm=m` since the 23rd session): the gate of the first
  quantile of GATES.json, and the stage moves only after m consecutive pairs that would each move it (a
  pair that would not resets the count), for m in CONFIRM;
* goal pay: the steps that would pay `g` (the stage at the goal, the pair labelled goal, and with a gate
  ψ̂_n(o') ≥ τ_{n−1}) against the state labeller's goal steps.

Then, for the gate of the first quantile, every *false advance*: a step where that rule moves the stage
past the state labeller's running maximum, with the stage it leaves, the state labeller's label of the
pair and ψ̂ of the pair's second frame at the stage it leaves, so that what moves a wrong stage is seen.

Usage: PYTHONPATH=src python results/image-gate/offline.py OUT.md GATES.json RUN_DIR...
"""

from __future__ import annotations

import json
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
from clipmotion.experiments.run_dir import RunDir, load_checkpoint  # noqa: E402
from clipmotion.experiments.trainer import TrainConfig  # noqa: E402
from clipmotion.files import atomic_write  # noqa: E402
from clipmotion.rewards import MotionLabeller  # noqa: E402
from clipmotion.tasks import load_task  # noqa: E402
from clipmotion.vision.progress import advance_stage, confirm_stage  # noqa: E402

EPISODES, STEPS = 5, 500
TAUS = (0.3, 0.5, 0.7)
CONFIRM = (2, 3, 5)


def stages(labels: np.ndarray, psi_next: np.ndarray, tau: np.ndarray | None, n: int, confirm: int = 1) -> np.ndarray:
    """The stage after each pair: one stage at a time, gated by ψ̂_k(o') ≥ τ_k (None: no gate), by the
    reward's own rule (:func:`clipmotion.vision.progress.advance_stage`); with ``confirm`` m > 1, only
    on the m-th pair in a row that the rule would move the stage on (as the reward's ``confirm=m``)."""
    gate = None if tau is None else list(tau)
    k, run, out = 0, 0, np.empty(len(labels), dtype=np.int64)
    for t, label in enumerate(labels):
        proposed = advance_stage(k, int(label), "next", psi_next[t], gate)
        k, run = confirm_stage(k, proposed, run, confirm)
        out[t] = k
    return out


def episodes_of_run(run_dir: Path, reward, task):
    run = RunDir.open(run_dir)
    cfg = TrainConfig.from_dict(run.read_config())
    if cfg.reward_options.get("refresh_steps", 20 if "refresh_every" in cfg.reward_options else 0):
        raise SystemExit(f"{run_dir}: its run fine-tuned its model (refresh_steps > 0); this replays one fixed model")
    agent_state, state = load_checkpoint(run.resolve_checkpoint(None))
    agent = DDPGAgent(task.obs_dim + reward.stage_dim, ACTION_DIM, cfg.agent, seed=cfg.seed)
    agent.load_state_dict(agent_state)
    env = reward.observe(make_env(task, episode_steps=STEPS, render=reward.render_config, seed=cfg.seed))
    try:
        for i in range(EPISODES):
            steps = run_episode(
                env, lambda obs, _t: agent.act(obs, state["samples"], eval_mode=True), seed=i, render_fn=env.render
            )
            raw, _ = reward.split(steps.observations)
            yield raw, np.stack(steps.frames), bool(steps.success.any())
    finally:
        env.close()


def heldout_episodes(task):
    from clipmotion.vision.potential import read_frames

    data = read_frames(Path("datasets/agents-heldout") / task.name, task, "all")
    for e in np.unique(data.episodes):
        rows = data.episodes == e
        yield data.states[rows], data.frames[rows], None


def measure(source, reward, task, labeller, rules: dict, traced: str) -> dict:
    """Per rule (name -> (τ or None, confirm)): same/ahead/behind step counts and goal pay; for rule
    ``traced``, every false advance as (stage left, state label, ψ̂_k(o'))."""
    n = task.n
    sums = {name: np.zeros(3) for name in rules}
    goal_paid = {name: np.zeros(2) for name in rules}  # (paid steps, of which state says goal)
    state_goal, total, success, false_advances = 0, 0, [], []
    for raw, frames, ok in source:
        labels = labeller.labels(raw[:-1], raw[1:])
        state_stage = np.maximum.accumulate(labels)
        sims = reward.classifier.similarities(frames[:-1], frames[1:], batch_size=256, precision=reward.precision)
        image = reward._labels(sims)
        psi = reward._psi_values(frames)[1:]
        for name, (tau, confirm) in rules.items():
            st = stages(image, psi, tau, n, confirm)
            if name == traced:
                before = np.concatenate([[0], st[:-1]])
                for t in np.flatnonzero((st > before) & (st > state_stage)):
                    false_advances.append((int(before[t]), int(labels[t]), float(psi[t, before[t]])))
            sums[name] += [(st == state_stage).sum(), (st > state_stage).sum(), (st < state_stage).sum()]
            paid = (st == n) & (image == n)
            if tau is not None:
                paid &= psi[:, n] >= tau[n - 1]
            goal_paid[name] += [paid.sum(), (paid & (labels == n)).sum()]
        state_goal += int((labels == n).sum())
        total += len(labels)
        success.append(ok)
    return {"sums": sums, "goal": goal_paid, "state_goal": state_goal, "total": total, "success": success,
            "false_advances": false_advances}  # fmt: skip


def false_advance_lines(name: str, m: dict, task) -> list[str]:
    """One row per stage left: how many false advances, what the state labeller called those pairs, ψ̂ there."""
    names = ["unwanted", *(mo.kind for mo in task.motions), "goal"]
    out = []
    for k in sorted({f[0] for f in m["false_advances"]}):
        rows = [f for f in m["false_advances"] if f[0] == k]
        called = np.bincount([f[1] for f in rows], minlength=task.n + 1)
        said = ", ".join(f"{names[i]} {c}" for i, c in enumerate(called) if c)
        psi = np.array([f[2] for f in rows])
        out.append(f"| {name} | {k} → {k + 1} ({names[k + 1]}) | {len(rows)} | {said} | "
                   f"{np.median(psi):.3f} [{psi.min():.3f}, {psi.max():.3f}] |")  # fmt: skip
    return out or [f"| {name} | – | 0 | | |"]


def lines_for(name: str, m: dict) -> list[str]:
    out = []
    for rule, s in m["sums"].items():
        paid, true = m["goal"][rule]
        precision = f"{true / paid:.2f}" if paid else "–"
        recall = f"{true / m['state_goal']:.2f}" if m["state_goal"] else "–"
        same, ahead, behind = s / m["total"]
        fractions = f"{same:.2f} / {ahead:.2f} / {behind:.2f}"
        out.append(f"| {name} | {rule} | {fractions} | {int(paid)} | {precision} | {recall} |")
    return out


def main() -> None:
    out, gates, runs = Path(sys.argv[1]), json.loads(Path(sys.argv[2]).read_text()), [Path(p) for p in sys.argv[3:]]
    torch.set_num_threads(1)
    import clipmotion.vision  # noqa: F401

    cfg = TrainConfig.from_dict(RunDir.open(runs[0]).read_config())
    task = load_task(cfg.task)
    options = {k: v for k, v in cfg.reward_options.items() if not k.startswith("refresh_")}
    reward = build_reward(cfg.reward, task, options)
    labeller = MotionLabeller(task)
    rules = {"next": (None, 1)}
    rules |= {f"gate τ = {tau:.1f} every stage": (np.full(task.n, tau), 1) for tau in TAUS}
    for g in gates["gates"]:
        rules[f"gate q = {g['quantile']}: τ = {g['thresholds']}"] = (np.asarray(g["thresholds"]), 1)
    first = gates["gates"][0]
    traced = f"gate q = {first['quantile']}: τ = {first['thresholds']}"
    rules |= {f"gate q = {first['quantile']}, {m} in a row": (np.asarray(first["thresholds"]), m) for m in CONFIRM}
    lines = [
        "# Would a ψ̂ gate keep the image stage with the state stage? (`results/image-gate/offline.py`)",
        "",
        f"Task {task.name}; the image model and ψ̂ of `{options['model']}` / `{options['potential']}` "
        f"(RANDOMLY INITIALISED, trained here), min_confidence {options.get('min_confidence', 0)}. "
        f"Agents: each run's final checkpoint, {EPISODES} × {STEPS} steps, acting on its own rule (`next`); "
        "held-out: the episodes of `datasets/agents-heldout`. The stage rules are replayed over the recorded labels.",
        "*same / ahead / behind*: fractions of steps where the rule's image stage equals / is ahead of / is behind "
        "the state labeller's running maximum; *goal paid*: steps the rule would pay `g` (stage n and a goal call), "
        "*precision*: of those, the share the state labeller calls goal; *recall*: the share of the labeller's goal "
        "steps that are paid.",
        "",
        "| episodes | rule | same / ahead / behind | goal paid | precision | recall |",
        "|---|---|---|---|---|---|",
    ]
    sources = [(r.as_posix().split("results/", 1)[-1], episodes_of_run(r, reward, task)) for r in runs]
    sources.append((f"held-out agents ({task.name})", heldout_episodes(task)))
    false_lines = []
    for name, source in sources:
        m = measure(source, reward, task, labeller, rules, traced)
        if m["success"] and m["success"][0] is not None:
            name = f"{name} (success {sum(m['success'])}/{len(m['success'])})"
        lines += lines_for(name, m)
        false_lines += false_advance_lines(name, m, task)
        print("\n".join(lines[-len(m["sums"]) :]), flush=True)
    lines += [
        "",
        f"## What moves a wrong stage: the false advances of `{traced}`",
        "",
        "A false advance: a step where the rule moves the stage past the state labeller's running maximum. "
        "*State labeller said*: its label of those pairs; ψ̂: of the pair's second frame at the stage left "
        "(median [min, max]).",
        "",
        "| episodes | stage move | false advances | state labeller said | ψ̂_k(o') |",
        "|---|---|---|---|---|",
        *false_lines,
    ]
    atomic_write(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
