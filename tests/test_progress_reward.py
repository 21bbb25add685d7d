"""motion-progress: loops cannot pay, farming loops earn nothing, the expert still earns most.

The farming probes are scripted policies that repeat one motion: hook the drawer handle
and back off (drawer-open), reach for the plate and retreat (plate-slide-side) — what the
failing ``motion-state`` agents of ``results/grid-100k`` did. They document the flaw of the
paper's reward (a positive return per loop) and check that the variant pays nothing for it.
"""

from __future__ import annotations

import numpy as np
import pytest

from clipmotion.data.policies import ExpertPolicy
from clipmotion.envs import MotionReward, make_env
from clipmotion.envs.wrappers import StageObservation
from clipmotion.rewards import ProgressReward, StageTracker, Transitions, make_reward, option_value
from clipmotion.tasks import PAPER_TASKS, load_task

PERIOD = 20
"""Steps of one probe loop: half towards the object, half away."""


def _toward(hand: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.clip(np.r_[10.0 * (target - hand), -1.0], -1.0, 1.0).astype(np.float32)


def hook_and_back_off(obs: np.ndarray, t: int) -> np.ndarray:
    """drawer-open: down onto the handle, then 10 cm up and back down, forever; never pulls."""
    hand, handle = obs[:3], obs[4:7]
    on = handle + np.array([0.0, 0.0, -0.02])
    if t < 30:
        return _toward(hand, handle + np.array([0.0, 0.0, 0.05]) if t < 15 else on)
    return _toward(hand, handle + np.array([0.0, 0.0, 0.10]) if t % PERIOD < PERIOD // 2 else on)


def reach_and_retreat(obs: np.ndarray, t: int) -> np.ndarray:
    """plate-slide-side: to the plate's rim and 14 cm back, forever; never slides it."""
    hand, rim = obs[:3], obs[4:7] + np.array([0.07, 0.0, -0.005])
    return _toward(hand, rim + np.array([0.12, 0.0, 0.08]) if t % PERIOD < PERIOD // 2 else rim)


def episode(task_name: str, policy, seed: int = 0, steps: int = 100) -> np.ndarray:
    """``(T+1, 39 + n + 1)`` stage-augmented states of one episode."""
    env = StageObservation(make_env(task_name, episode_steps=steps, seed=seed))
    obs, _ = env.reset(seed=seed)
    states, done, t = [obs], False, 0
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs[:39], t))
        states.append(obs)
        done, t = terminated or truncated, t + 1
    env.close()
    return np.asarray(states)


def returns(task_name: str, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    task = load_task(task_name)
    raw = states[:, : task.obs_dim]
    paper = make_reward("motion-state", task).rewards(Transitions(raw[:-1], raw[1:]))
    progress = make_reward("motion-progress", task).rewards(Transitions(states[:-1], states[1:]))
    return paper, progress


@pytest.mark.parametrize(("task_name", "probe"), [("drawer-open-v3", hook_and_back_off),
                                                  ("plate-slide-side-v3", reach_and_retreat)])  # fmt: skip
def test_farming_loops_pay_under_motion_state_and_not_under_motion_progress(task_name: str, probe) -> None:
    states = episode(task_name, probe)
    paper, progress = returns(task_name, states)
    loops = [slice(start, start + PERIOD) for start in (40, 60, 80)]  # after the first approach
    per_loop_paper = [float(paper[s].sum()) for s in loops]
    per_loop_progress = [float(progress[s].sum()) for s in loops]
    assert min(per_loop_paper) >= 2.0, per_loop_paper  # the flaw: every loop pays the same again
    # the variant: a loop pays the potential difference between its ends, which return (almost) to
    # the same state: nothing, up to the few millimetres by which the scripted hand misses its mark
    assert max(per_loop_progress) <= 0.01, per_loop_progress
    # the stage tracker saw the probe's motion once and never advanced past it
    tracker = StageTracker(load_task(task_name))
    assert tracker.split(states[-1])[1] == tracker.split(states[40])[1] < load_task(task_name).n

    expert = ExpertPolicy(load_task(task_name))
    expert_paper, expert_progress = returns(task_name, episode(task_name, lambda o, t: expert.act(o)))
    assert expert_paper.sum() > paper.sum()  # the loop is a trap, not the optimum, under both rewards
    assert expert_progress.sum() > progress.sum() + 5.0


def random_scene_states(task_name: str, rng: np.random.Generator, length: int) -> np.ndarray:
    """Random raw states around the task's workspace (the goal's slice included)."""
    task = load_task(task_name)
    base = rng.uniform(-0.3, 0.3, (length, task.obs_dim)) + np.r_[0.0, 0.6, 0.2, np.zeros(task.obs_dim - 3)]
    base[:, 3] = rng.uniform(0, 1, length)  # openness
    return base


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"grip_gated": True},
        {"grasp_closing": False},
        {"reach_open": True},
        {"stage_pay": 1.0},
        {"held_pay": 1.0},
        {"grasp_pay": 1.0},
    ],  # fmt: skip
)
@pytest.mark.parametrize("task_name", PAPER_TASKS)
def test_a_loop_of_states_sums_to_its_goal_rewards_and_never_beats_staying(task_name: str, options: dict) -> None:
    task = load_task(task_name)
    rng = np.random.default_rng(7)
    exact = ProgressReward(task, **options)
    discounted = ProgressReward(task, discount=0.99, **options)
    tracker = exact.tracker
    for _ in range(50):
        length = int(rng.integers(2, 12))
        raw = random_scene_states(task_name, rng, length)
        raw = np.concatenate([raw, raw[:1]])  # ends where it began
        stage = int(rng.integers(0, task.n + 1))  # the same stage at both ends: constant in between
        states = tracker.augment(raw, np.full(len(raw), stage))
        loop = Transitions(states[:-1], states[1:])
        stay = Transitions(np.repeat(states[:1], length, 0), np.repeat(states[:1], length, 0))
        goal_steps = task.goal.holds(task.scene(raw[1:]))
        held = exact.held_pay * stage / task.n if exact.held_from is not None and stage >= exact.held_from else 0.0
        capped = exact.grasp_pay * min(stage, exact.held_from) / task.n if exact.held_from is not None else 0.0
        per_step = exact.goal_reward * goal_steps + exact.stage_pay * stage / task.n + held + capped  # every step
        shaping = exact.rewards(loop).astype(np.float64) - per_step
        assert abs(shaping.sum()) < 1e-5  # γ = 1: the shaping part telescopes to exactly 0
        if not goal_steps.any():
            assert exact.rewards(loop).sum() <= exact.rewards(stay).sum() + 1e-5
        shaping_d = discounted.rewards(loop).astype(np.float64) - per_step
        assert shaping_d.sum() <= 1e-5  # γ < 1: Φ ≥ 0, so a loop's shaping sums to ≤ 0


def pick_place_gripper_states(task, openness: list[float]) -> np.ndarray:
    """Four pick-place states with the puck on the table and the goal in the air: the gripper at
    the puck, 0.5 m above it, at the puck, above it again, with the given ``openness``."""
    raw = np.zeros((4, task.obs_dim))
    raw[:, 4:7] = [0.0, 0.6, 0.02]  # the puck
    raw[:, 36:39] = [0.1, 0.8, 0.2]  # the goal
    offset = np.asarray(task.gripper.offset)
    at_puck, far = raw[0, 4:7] - offset, raw[0, 4:7] - offset + [0.0, 0.0, 0.5]
    raw[:, :3] = [at_puck, far, at_puck, far]
    raw[:, 3] = openness
    return raw


def test_grip_gated_pays_closing_and_the_goal_only_with_the_gripper_at_the_puck() -> None:
    task = load_task("pick-place-v3")  # reach, grasp, move the puck to the goal; n = 4
    plain, gated = ProgressReward(task), ProgressReward(task, grip_gated=True)
    raw = pick_place_gripper_states(task, [0.0, 0.0, 1.0, 1.0])  # closed, closed, open, open
    grasp_next = plain.progress(task.scene(raw), np.full(4, 1))
    grasp_gated = gated.progress(task.scene(raw), np.full(4, 1))
    far_c = np.exp(-0.5 / plain.scale)
    np.testing.assert_allclose(grasp_next, [1.0, 0.5 + 0.5 * far_c, 0.5, 0.5 * far_c])  # closing far pays ½
    np.testing.assert_allclose(grasp_gated, [1.0, far_c, 0.5, 0.5 * far_c])  # closing far pays ~0
    goal_c = np.exp(-task.goal.distance(task.scene(raw)) / plain.scale)
    np.testing.assert_allclose(plain.progress(task.scene(raw), np.full(4, 3)), goal_c)  # the gripper anywhere
    np.testing.assert_allclose(gated.progress(task.scene(raw), np.full(4, 3)),
                               [1, far_c, 1, far_c] * (0.5 + 0.5 * goal_c))  # fmt: skip
    np.testing.assert_allclose(gated.progress(task.scene(raw), np.full(4, 4)), goal_c)  # at the goal: no gate
    with pytest.raises(ValueError, match="grip_gated"):
        ProgressReward(task, grip_gated=1)
    # the command line (`train --reward-option grip_gated=true --reward-option scale=0.1`) hands
    # the reward typed values; a string where a number belongs is refused
    from_cli = make_reward("motion-progress", task, **{k: option_value(v) for k, v in (("grip_gated", "true"),
                                                                                    ("scale", "0.1"))})  # fmt: skip
    assert from_cli.grip_gated is True and from_cli.scale == 0.1
    for bad in ("wide", "0.1"):
        with pytest.raises(ValueError, match="motion-progress option 'scale' must be a finite number"):
            make_reward("motion-progress", task, scale=bad)


def test_without_grasp_closing_closing_pays_nothing_and_grasping_pays_the_stage() -> None:
    task = load_task("pick-place-v3")  # reach, grasp, move the puck to the goal; n = 4
    plain, open_only = ProgressReward(task), ProgressReward(task, grasp_closing=False)
    raw = pick_place_gripper_states(task, [0.3, 0.3, 1.0, 1.0])  # closed on nothing (twice), open, open
    scene = task.scene(raw)
    far_c = np.exp(-0.5 / plain.scale)
    # grasp next (stage 1): the plain term pays closing anywhere; without it only the gripper's closeness counts
    np.testing.assert_allclose(plain.progress(scene, np.full(4, 1)), [0.85, 0.5 * far_c + 0.35, 0.5, 0.5 * far_c])
    np.testing.assert_allclose(open_only.progress(scene, np.full(4, 1)), [1.0, far_c, 1.0, far_c])
    # every other stage is as before
    for stage in (0, 2, 3, 4):
        stages = np.full(4, stage)
        np.testing.assert_allclose(open_only.progress(scene, stages), plain.progress(scene, stages))
    # closing far from the puck, in the grasp stage, earns nothing (the plain term pays it ½ of the closing)
    aug = open_only.tracker.augment(raw[[3, 1]], np.array([1, 1]))  # open far -> closed far
    assert open_only.rewards(Transitions(aug[:1], aug[1:]))[0] == pytest.approx(0.0, abs=1e-6)
    assert plain.rewards(Transitions(aug[:1], aug[1:]))[0] == pytest.approx(0.35, abs=1e-6)
    # grasping at the puck reaches the same potential as before, so it pays what the closing term paid before too
    grasped = open_only.tracker.augment(raw[[2, 0]], np.array([1, 2]))  # open at the puck -> closing on it
    paid, paid_plain = (m.rewards(Transitions(grasped[:1], grasped[1:]))[0] for m in (open_only, plain))
    assert paid > 0 and paid == pytest.approx(paid_plain - 0.5, abs=1e-6)  # ψ before it: 1 (at the puck) vs ½
    with pytest.raises(ValueError, match="'grasp_closing' must be true or false"):
        ProgressReward(task, grasp_closing="no")
    from_cli = make_reward("motion-progress", task, grasp_closing=option_value("false"))
    assert from_cli.grasp_closing is False


@pytest.mark.parametrize(("task_name", "probe"), [("drawer-open-v3", hook_and_back_off),
                                                  ("plate-slide-side-v3", reach_and_retreat)])  # fmt: skip
def test_stage_pay_pays_the_stage_every_step_and_a_farming_loop_no_more_than_staying(task_name: str, probe) -> None:
    task = load_task(task_name)
    plain, paid = ProgressReward(task), ProgressReward(task, stage_pay=option_value("1.0"))
    states = episode(task_name, probe)
    batch = Transitions(states[:-1], states[1:])
    stages = plain.tracker.split(states[1:])[1]
    # exactly the stage reached after each step, as a fraction of the sequence, on top of motion-progress
    np.testing.assert_allclose(paid.rewards(batch) - plain.rewards(batch), stages / task.n, atol=1e-5)
    # the probe's loops: each pays what standing still at its stage pays (p·k/n a step), and nothing more
    for start in (40, 60, 80):
        loop = slice(start, start + PERIOD)
        idle = stages[loop] / task.n
        assert np.all(stages[loop] == stages[40]) and stages[40] < task.n
        assert float(paid.rewards(batch)[loop].sum() - idle.sum()) <= 0.01
    # the expert, who goes on to the goal, still earns the most. The pay rewards reaching a stage early,
    # and the probe reaches its stage sooner than the careful expert, so on drawer-open (goal at the end
    # of 100 steps) the margin narrows: 54.98 against 48.50, where it is 14.73 against 2.25 without the pay
    expert = ExpertPolicy(task)
    best = episode(task_name, lambda o, t: expert.act(o))
    assert paid.rewards(Transitions(best[:-1], best[1:])).sum() > paid.rewards(batch).sum() + 5.0
    with pytest.raises(ValueError, match="'stage_pay' must be a finite number >= 0.0"):
        ProgressReward(task, stage_pay=-1.0)


def assert_plain_without_a_grasp(**option) -> None:
    """On tasks without a grasp (drawer-open, plate-slide-side) the grasp-bound ``option`` changes nothing:
    their scripted probes earn plain motion-progress's rewards to the bit."""
    for task_name, probe in (("drawer-open-v3", hook_and_back_off), ("plate-slide-side-v3", reach_and_retreat)):
        other = load_task(task_name)
        assert ProgressReward(other, **option).held_from is None  # no grasp in the sequence
        states = episode(task_name, probe)
        probe_batch = Transitions(states[:-1], states[1:])
        np.testing.assert_array_equal(ProgressReward(other, **option).rewards(probe_batch),
                                      ProgressReward(other).rewards(probe_batch))  # fmt: skip


def test_held_pay_pays_the_stages_from_the_grasp_on_and_leaves_tasks_without_a_grasp_alone() -> None:
    task = load_task("pick-place-v3")  # reach, grasp, move the puck to the goal; n = 4
    plain, held = ProgressReward(task), ProgressReward(task, held_pay=option_value("1.0"))
    assert held.held_from == 2  # the grasp is motion 2
    rng = np.random.default_rng(3)
    raw = random_scene_states("pick-place-v3", rng, 2 * (task.n + 1))
    stages = np.repeat(np.arange(task.n + 1), 2)  # each stage on both ends of one transition
    aug = held.tracker.augment(raw, stages)
    batch = Transitions(aug[0::2], aug[1::2])
    np.testing.assert_allclose(held.rewards(batch) - plain.rewards(batch), [0, 0, 0.5, 0.75, 1.0], atol=1e-6)
    # the stage pay pays stages 1.. alike; held_pay is the same pay from the grasp on
    paid = ProgressReward(task, stage_pay=1.0)
    np.testing.assert_allclose(paid.rewards(batch) - held.rewards(batch), [0, 0.25, 0, 0, 0], atol=1e-6)
    assert_plain_without_a_grasp(held_pay=1.0)
    with pytest.raises(ValueError, match="'held_pay' must be a finite number >= 0.0"):
        ProgressReward(task, held_pay=-0.5)


def test_grasp_pay_pays_the_stage_up_to_the_grasp_and_leaves_tasks_without_a_grasp_alone() -> None:
    task = load_task("pick-place-v3")  # reach, grasp, move the puck to the goal; n = 4
    plain, capped = ProgressReward(task), ProgressReward(task, grasp_pay=option_value("1.0"))
    rng = np.random.default_rng(4)
    raw = random_scene_states("pick-place-v3", rng, 2 * (task.n + 1))
    stages = np.repeat(np.arange(task.n + 1), 2)  # each stage on both ends of one transition
    aug = capped.tracker.augment(raw, stages)
    batch = Transitions(aug[0::2], aug[1::2])
    # stages 0..4 pay 0, 1/4, then 1/2 from the grasp (stage 2) on: the move and goal stages no more than it
    np.testing.assert_allclose(capped.rewards(batch) - plain.rewards(batch), [0, 0.25, 0.5, 0.5, 0.5], atol=1e-6)
    assert_plain_without_a_grasp(grasp_pay=1.0)
    with pytest.raises(ValueError, match="'grasp_pay' must be a finite number >= 0.0"):
        ProgressReward(task, grasp_pay=-1.0)


def test_reach_open_pays_an_open_gripper_while_reaching_and_only_before_a_grasp() -> None:
    task = load_task("pick-place-v3")  # reach, grasp, move the puck to the goal; n = 4
    plain, reach_open = ProgressReward(task), ProgressReward(task, reach_open=True)
    raw = pick_place_gripper_states(task, [0.3, 0.3, 1.0, 1.0])  # closed at the puck, closed far, open, open
    scene = task.scene(raw)
    far_c = np.exp(-0.5 / plain.scale)
    np.testing.assert_allclose(plain.progress(scene, np.zeros(4, int)), [1.0, far_c, 1.0, far_c])  # openness: nothing
    np.testing.assert_allclose(reach_open.progress(scene, np.zeros(4, int)),
                               [0.65, 0.5 * far_c + 0.15, 1.0, 0.5 * far_c + 0.5])  # fmt: skip
    for stage in (1, 2, 3, 4):  # every later stage is as before
        stages = np.full(4, stage)
        np.testing.assert_allclose(reach_open.progress(scene, stages), plain.progress(scene, stages))
    # closing the gripper far from the puck, while reaching, costs what opening it again pays back
    closing = reach_open.tracker.augment(raw[[3, 1]], np.array([0, 0]))  # open far -> closed far
    opening = closing[::-1]
    cost, back = (reach_open.rewards(Transitions(t[:1], t[1:]))[0] for t in (closing, opening))
    assert cost == pytest.approx(-0.35, abs=1e-6) and back == pytest.approx(0.35, abs=1e-6)
    assert plain.rewards(Transitions(closing[:1], closing[1:]))[0] == pytest.approx(0.0, abs=1e-6)
    # reaching the grasp stage with the gripper open still pays: w·(1 + ψ' − ψ) = 1 + ½ − 1
    reached = reach_open.tracker.augment(raw[[2, 2]], np.array([0, 1]))
    assert reach_open.rewards(Transitions(reached[:1], reached[1:]))[0] == pytest.approx(0.5, abs=1e-6)
    # a reach that no grasp follows (drawer-open: reach, hook, pull) is paid as before
    drawer = load_task("drawer-open-v3")
    rng = np.random.default_rng(3)
    states = random_scene_states("drawer-open-v3", rng, 20)
    stages = rng.integers(0, drawer.n + 1, size=20)
    np.testing.assert_allclose(ProgressReward(drawer, reach_open=True).progress(drawer.scene(states), stages),
                               ProgressReward(drawer).progress(drawer.scene(states), stages))  # fmt: skip
    with pytest.raises(ValueError, match="'reach_open' must be true or false"):
        ProgressReward(task, reach_open=1)
    assert make_reward("motion-progress", task, reach_open=option_value("true")).reach_open is True


def test_stage_is_the_running_maximum_of_the_labels_and_motion_reward_matches_the_batch() -> None:
    task = load_task("drawer-open-v3")
    model = make_reward("motion-progress", task)
    expert = ExpertPolicy(task)
    env = MotionReward(make_env(task, episode_steps=100, seed=3), reward=model)
    assert env.observation_space.shape == (task.obs_dim + task.n + 1,)
    obs, info = env.reset(seed=3)
    states, rewards, labels, stages = [obs], [], [], [info["stage"]]
    done = False
    while not done:
        obs, r, terminated, truncated, info = env.step(expert.act(obs[: task.obs_dim]))
        states.append(obs)
        rewards.append(r)
        labels.append(info["motion"])
        stages.append(info["stage"])
        done = terminated or truncated
    states = np.asarray(states)
    assert env.observation_space.contains(states[-1])
    np.testing.assert_array_equal(stages, model.tracker.stages(labels))
    np.testing.assert_array_equal(np.argmax(states[:, task.obs_dim :], 1), stages)
    assert stages[-1] == task.n  # the expert reaches the goal stage
    batch = model.rewards(Transitions(states[:-1], states[1:]))
    np.testing.assert_allclose(rewards, batch, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(model.labels(Transitions(states[:-1], states[1:])), labels)


def test_options_are_validated_and_observations_must_carry_the_stage() -> None:
    task = load_task("drawer-open-v3")
    with pytest.raises(ValueError, match="scale"):
        ProgressReward(task, scale=0)
    with pytest.raises(ValueError, match="discount"):
        ProgressReward(task, discount=1.5)
    model = ProgressReward(task)
    raw = np.zeros((2, task.obs_dim))
    with pytest.raises(ValueError, match=r"44 values \(39 state \+ 5 stage\)"):
        model.rewards(Transitions(raw, raw))


@pytest.mark.parametrize(("task_name", "options"), [("drawer-open-v3", {}), ("pick-place-v3", {"regrasp": True})])
def test_training_stores_the_stage_and_evaluate_resume_and_relabel_agree(
    tmp_path, task_name: str, options: dict
) -> None:
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import TrainConfig, Trainer, evaluate_checkpoint

    cfg = TrainConfig(
        task=task_name, reward="motion-progress", reward_options=options, steps=300, episode_steps=50,
        updates_per_episode=4, warmup_samples=100, batch_size=32, eval_every=150, eval_episodes=1, eval_horizon=60,
        eval_early_steps=30,
        agent=DDPGConfig(hidden_dim=32, feature_dim=16, std_decay_samples=300, n_step=3),
    )  # fmt: skip
    trainer = Trainer.create(cfg, tmp_path / "run")
    rows = trainer.train()
    trainer.close()
    task = load_task(task_name)
    buf = trainer.buffer
    assert buf.obs_dim == task.obs_dim + task.n + 1
    stages = np.argmax(buf.obs[: len(buf), task.obs_dim :], 1)
    assert stages[0] == 0 and (buf.obs[: len(buf), task.obs_dim :].sum(1) == 1).all()
    stored = buf.reward[: len(buf)].copy()
    buf.relabel(make_reward("motion-progress", task, **options))  # the column is a function of the stored transitions
    np.testing.assert_array_equal(buf.reward[: len(buf)], stored)
    again = evaluate_checkpoint(tmp_path / "run")
    assert again["success_rate"] == rows[-1]["success_rate"] and again["motion_return"] == rows[-1]["motion_return"]
    resumed = Trainer.resume(tmp_path / "run", steps=400)
    assert resumed.agent.obs_dim == task.obs_dim + task.n + 1
    assert resumed.train()[-1]["samples"] == 400
    resumed.close()
    # the trained agent as a policy (label --policy RUN_DIR, collect, render-episode) tracks the stage itself
    from clipmotion.data import make_policy
    from clipmotion.data.rollout import rollout

    policy = make_policy(f"agent:{tmp_path / 'run'}", task, np.random.default_rng(0))
    raw_env = make_env(task, episode_steps=40, seed=5)
    tracker = make_reward("motion-progress", task, **options).tracker  # the stage the agent saw in training
    assert tracker.regrasp == bool(options)
    staged_env = StageObservation(make_env(task, episode_steps=40, seed=5), tracker=tracker)
    for seed in (5, 6):  # two episodes: the stage must start from 0 again in the second
        ep = rollout(raw_env, policy, seed=seed)
        obs, _ = staged_env.reset(seed=seed)
        expected = []
        for _ in range(40):
            expected.append(resumed.agent.act(obs, 0, eval_mode=True))
            obs, *_ = staged_env.step(expected[-1])
        np.testing.assert_allclose(ep.actions, np.clip(expected, -1, 1), atol=1e-6)


def test_label_prints_the_variants_per_step_rewards(capsys) -> None:
    import json

    from clipmotion.cli import main as cli_main

    argv = ["label", "--task", "drawer-open-v3", "--episodes", "1", "--reward", "motion-progress"]
    assert cli_main(argv) == 0
    text = capsys.readouterr().out
    assert "motion-progress per step: " in text and "mean motion-progress return" in text
    assert cli_main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    ep = doc["episodes"][0]
    task = load_task("drawer-open-v3")
    # the printed rewards are the model's on the stage-augmented expert episode (seed 0)
    expert = ExpertPolicy(task)
    states = episode("drawer-open-v3", lambda o, t: expert.act(o))
    expected = make_reward("motion-progress", task).rewards(Transitions(states[:-1], states[1:]))
    np.testing.assert_allclose(ep["reward"], expected, atol=1e-5)
    assert ep["return"] == pytest.approx(float(expected.sum()), abs=1e-3)


def test_gymnasium_id_with_the_variant_observes_the_stage_and_passes_sb3s_checker() -> None:
    import gymnasium as gym
    from stable_baselines3.common.env_checker import check_env

    import clipmotion  # noqa: F401  (registers the clipmotion/<task> ids)

    task = load_task("drawer-open-v3")
    env = gym.make("clipmotion/drawer-open-v3", reward="motion-progress", seed=0)
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (task.obs_dim + task.n + 1,) and info["stage"] == 0
    check_env(env, warn=False)  # the wrapped env, stage one-hot included
    env.close()


def drop_and_lift(expert: ExpertPolicy, drop_at: int = 40, lift_for: int = 15):
    """pick-place: the expert until ``drop_at``, then the gripper opens and rises 20 cm for
    ``lift_for`` steps (the puck falls), then the expert again."""

    def act(obs: np.ndarray, t: int) -> np.ndarray:
        if drop_at <= t < drop_at + lift_for:
            return _toward(obs[:3], obs[:3] + np.array([0.0, 0.0, 0.2]))  # open (-1), up
        return expert.act(obs)

    return act


def test_regrasp_sets_the_stage_back_where_the_puck_is_let_go_short_of_the_goal() -> None:
    task = load_task("pick-place-v3")
    plain, regrasp = ProgressReward(task), ProgressReward(task, regrasp=option_value("true"))
    tracker = regrasp.tracker
    assert tracker.regrasp and not plain.tracker.regrasp
    # one transition at a time: at the puck, or 0.5 m above it, from each stage
    at, away = pick_place_gripper_states(task, [0.5, 0.5, 0.5, 0.5])[:2]
    for stage in range(task.n + 1):
        assert tracker.advance(stage, 0, at) == stage
        # grasp done (2), move done (3): let go short of the goal -> the grasp is next again (1)
        assert tracker.advance(stage, 0, away) == (1 if stage in (2, 3) else stage)
        assert plain.tracker.advance(stage, 0, away) == stage  # the running maximum
    np.testing.assert_array_equal(tracker.advance(np.array([3, 3, 4]), np.array([0, 4, 0]), np.stack([away] * 3)),
                                  [1, 4, 4])  # fmt: skip
    # tasks without a grasp keep the running maximum
    assert not ProgressReward(load_task("drawer-open-v3"), regrasp=True).tracker.regrasp

    # a scripted drop: the wrapper's stage (the reward's tracker) falls back to 1 once the gripper
    # has risen 5 cm off the puck, and the labels' running maximum stays at 3
    expert = ExpertPolicy(task)
    env = MotionReward(make_env(task, episode_steps=120, seed=0), reward=regrasp)
    obs, info = env.reset(seed=0)
    states, stages, rewards, labels, policy, done, t = [obs], [0], [], [], drop_and_lift(expert), False, 0
    while not done:
        obs, r, terminated, truncated, info = env.step(policy(obs[: task.obs_dim], t))
        states.append(obs), stages.append(info["stage"]), rewards.append(r), labels.append(info["motion"])
        done, t = terminated or truncated, t + 1
    env.close()
    states, raw = np.asarray(states), np.asarray(states)[:, : task.obs_dim]
    assert max(stages[:40]) == 3 and stages[70] == 1  # moved the puck, let it go, back to "grasp next"
    np.testing.assert_array_equal(stages, tracker.stages(labels, raw))  # the batch tracker agrees
    assert plain.tracker.stages(labels)[70] == 3
    np.testing.assert_allclose(rewards, regrasp.rewards(Transitions(states[:-1], states[1:])), rtol=1e-5, atol=1e-6)
    ours = np.asarray(rewards)
    kept = plain.tracker.augment(raw, plain.tracker.stages(labels))
    theirs = plain.rewards(Transitions(kept[:-1], kept[1:]))
    assert ours[40:60].sum() < -1.5 < theirs[40:60].sum()  # letting go costs the two stages it undoes
    # ... and going back down to the puck pays again; without regrasp it is worth nothing
    assert ours[55:80].sum() > 0.05 and abs(theirs[55:80].sum()) < 0.1 and ours[55:80].sum() > theirs[55:80].sum()
    with pytest.raises(ValueError, match="needs the episode's 121 states"):
        tracker.stages(labels)

    # the expert never lets go before the goal: the same stages and rewards with or without
    states = episode(task.name, lambda o, _t: expert.act(o), steps=120)
    raw = states[:, : task.obs_dim]
    labels = plain.labeller.labels(raw[:-1], raw[1:])
    np.testing.assert_array_equal(tracker.stages(labels, raw), plain.tracker.stages(labels))
    assert tracker.stages(labels, raw)[-1] == task.n


@pytest.mark.parametrize("task_name", ["pick-place-v3", "push-back-v3"])
def test_a_loop_through_regrasp_stages_sums_to_its_goal_rewards(task_name: str) -> None:
    task = load_task(task_name)
    rng = np.random.default_rng(11)
    model = ProgressReward(task, regrasp=True)
    tracker = model.tracker
    for _ in range(50):
        length = int(rng.integers(2, 12))
        raw = random_scene_states(task_name, rng, length)
        labels = rng.integers(0, task.n + 1, length - 1)
        stage0 = int(rng.integers(0, task.n + 1))
        stages = [stage0]
        for t, label in enumerate(labels):  # the tracker's own stages, from any start
            stages.append(tracker.advance(stages[-1], label, raw[t + 1]))
        stages.append(stage0)  # back to the first state and stage
        states = tracker.augment(np.concatenate([raw, raw[:1]]), np.asarray(stages))
        goal = task.goal.holds(task.scene(states[1:, : task.obs_dim]))
        shaping = model.rewards(Transitions(states[:-1], states[1:])).astype(np.float64) - model.goal_reward * goal
        assert abs(shaping.sum()) < 1e-5


def test_regrasp_is_refused_with_counterfactual_stages(tmp_path) -> None:
    from clipmotion.experiments.trainer import TrainConfig, Trainer

    cfg = TrainConfig(task="pick-place-v3", reward="motion-progress", reward_options={"regrasp": True},
                      steps=100, counterfactual_stages=True)  # fmt: skip
    with pytest.raises(ValueError, match="regrasp stage tracker"):
        Trainer.create(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()
    with pytest.raises(ValueError, match="'regrasp' must be true or false"):
        ProgressReward(load_task("pick-place-v3"), regrasp="yes")


def test_every_env_the_agent_sees_shows_the_stage_of_its_rewards_tracker(tmp_path) -> None:
    from clipmotion.envs.wrappers import observe_stage
    from clipmotion.experiments.evaluation import Evaluator
    from clipmotion.experiments.sampling import Worker, WorkerSpec

    task = load_task("pick-place-v3")
    model = make_reward("motion-progress", task, regrasp=True)
    assert observe_stage(make_env(task, seed=0), model).tracker is model.tracker
    assert observe_stage(make_env(task, seed=0), make_reward("motion-state", task)).observation_space.shape == (39,)
    assert MotionReward(make_env(task, seed=0), reward=model)._tracker is model.tracker
    evaluator = Evaluator(task, episodes=1, stage_model=model)
    assert evaluator.env.tracker is model.tracker
    evaluator.close()
    spec = WorkerSpec(task=task.name, episode_steps=10, seed=0, agent={}, reward="motion-progress",
                      reward_options={"regrasp": True}, track_stage=True)  # fmt: skip
    worker = Worker(spec, 0)
    assert worker.env.tracker.regrasp and worker.reward_model is None  # a state reward scores in the trainer
    worker.close()
    with pytest.raises(ValueError, match="the stage tracker is drawer-open-v3's, the env is pick-place-v3"):
        StageObservation(make_env(task, seed=0), tracker=StageTracker(load_task("drawer-open-v3")))
