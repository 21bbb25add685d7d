"""The env factory and the motion-reward wrapper on real Metaworld envs."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from clipmotion.envs import MotionReward, make_env
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import load_task


def test_wrapped_env_passes_gymnasium_check_env():
    check_env(MotionReward(make_env("pick-place-v3", seed=0)), skip_render_check=True)


def test_rendering_env_passes_check_env_and_gives_upright_frames_of_the_asked_size():
    env = make_env("drawer-open-v3", seed=0, render={"size": 48, "camera": "corner2"})
    check_env(env)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 48, 3) and frame.dtype == np.uint8
    assert frame.std() > 5, "a real image, not a blank buffer"
    env.close()


def test_observation_space_holds_every_observation():
    env = make_env("window-close-v3", seed=3)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    for _ in range(100):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)


def test_same_seed_same_trajectory():
    def run(seed):
        env = make_env("pick-place-v3", seed=seed)
        env.action_space.seed(seed)
        obs = [env.reset(seed=seed)[0]]
        for _ in range(20):
            obs.append(env.step(env.action_space.sample())[0])
        return np.stack(obs)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7)[0], run(8)[0]), "different seeds pick different variations"


def test_episodes_truncate_after_episode_steps():
    env = make_env("button-press-v3", episode_steps=30, seed=0)
    env.reset(seed=0)
    for t in range(30):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert truncated == (t == 29) and not terminated


@pytest.mark.parametrize("bad", [0, 501, 2.5])
def test_bad_episode_steps(bad):
    with pytest.raises(ValueError, match=r"episode_steps must be an integer in 1..500"):
        make_env("button-press-v3", episode_steps=bad)


def test_bad_render_options():
    with pytest.raises(ValueError, match="unknown camera 'ceiling'; allowed: corner"):
        make_env("button-press-v3", render={"size": 64, "camera": "ceiling"})
    with pytest.raises(ValueError, match="unknown render option"):
        make_env("button-press-v3", render={"width": 64})


def test_wrapper_reward_and_info_match_the_labeller():
    task = load_task("pick-place-v3")
    env = MotionReward(make_env(task, seed=1))
    labeller = MotionLabeller(task)
    obs, _ = env.reset(seed=1)
    from clipmotion.data import ExpertPolicy

    expert = ExpertPolicy(task)
    seen = set()
    for _ in range(100):
        nxt, reward, _, truncated, info = env.step(expert.act(obs))
        label = labeller.labels(obs[None], nxt[None])[0]
        assert info["motion"] == label and reward == label / task.n
        assert info["motion_name"] == task.label_name(label)
        assert isinstance(info["success"], bool) and isinstance(info["env_reward"], float)
        seen.add(info["motion_name"])
        obs = nxt
        if truncated:
            break
    assert seen >= {"reach", "grasp", "move", "goal"}


@pytest.mark.parametrize("mode", [gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP])
def test_autoreset_transition_is_never_labelled(mode):
    """Inside a vector env, the jump from the last state of an episode to the first of the
    next is no motion: every labelled transition is a real (s, s') pair of one episode."""
    task = load_task("drawer-open-v3")
    steps = 10
    venv = gym.vector.SyncVectorEnv(
        [lambda: MotionReward(make_env(task, episode_steps=steps, seed=0))], autoreset_mode=mode
    )
    labeller = MotionLabeller(task)
    obs, _ = venv.reset(seed=0)
    episode_starts = 0
    labels: list[int] = []
    firsts: list[np.ndarray] = []
    for _ in range(3 * steps + 2):
        action = np.tile([0.0, -1.0, 0.0, 0.0], (1, 1))  # hand moves steadily in -y, away from the handle
        nxt, reward, terminated, truncated, info = venv.step(action)
        if mode == gym.vector.AutoresetMode.SAME_STEP and truncated[0]:
            # the vector env hands back the next episode's reset state; the step's own
            # info and true last state are under final_info / final_obs
            step_info, last = info["final_info"], info["final_obs"][0]
        else:
            step_info, last = info, nxt[0]
        if step_info.get("_motion", [False])[0]:
            assert step_info["motion"][0] == labeller.labels(obs[:1], last[None])[0]
            assert reward[0] == step_info["motion"][0] / task.n
            labels.append(int(step_info["motion"][0]))
            firsts.append(last)
        else:
            # NEXT_STEP: this step only reset the env; nothing was labelled, reward 0
            assert mode == gym.vector.AutoresetMode.NEXT_STEP and reward[0] == 0.0
            episode_starts += 1
        obs = nxt
    # The first step of an episode barely moves the hand: no motion (0). The jump across
    # a reset, from the far -y end of the last episode back to the start, moves the hand
    # towards the handle, which the labeller would call a reach (1): so a wrapper that
    # labelled across the reset would fail here.
    assert len(labels) >= 3 * steps
    assert labels[steps] == labels[2 * steps] == 0
    across = labeller.labels(firsts[steps - 1][None], firsts[steps][None])[0]
    assert across == 1
    if mode == gym.vector.AutoresetMode.NEXT_STEP:
        assert episode_starts == 2


def test_rendering_then_building_an_optimiser_does_not_crash():
    """Importing triton after an EGL context exists segfaulted (torch.optim.Adam imports it)."""
    import subprocess
    import sys

    code = (
        "from clipmotion.envs import make_env\n"
        "e = make_env('pick-place-v3', render={'size': 32, 'camera': 'corner2'}); e.reset(seed=0); e.render()\n"
        "import torch\n"
        "torch.optim.Adam([torch.nn.Parameter(torch.zeros(3))])\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-1000:]


def test_renderer_rasterises_in_the_caller_unless_told_otherwise_and_the_pixels_do_not_change():
    """llvmpipe's thread setting is ours unless the user set it, and it changes speed only."""
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, os\n"
        "import numpy as np\n"
        "from clipmotion.envs import make_env\n"
        "e = make_env('drawer-open-v3', seed=0, render={'size': 48, 'camera': 'corner2'}); e.reset(seed=0)\n"
        "d = hashlib.sha1()\n"
        "for _ in range(5):\n"
        "    e.step(np.full(4, 0.5)); d.update(e.render().tobytes())\n"
        "print(os.environ['LP_NUM_THREADS'], d.hexdigest())\n"
    )
    outputs = {}
    for setting in (None, "2"):
        env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
        env["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
        if setting is not None:
            env["LP_NUM_THREADS"] = setting
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
        assert proc.returncode == 0, proc.stderr[-1000:]
        outputs[setting] = proc.stdout.split()
    assert outputs[None][0] == "0", "unset: rasterise in the rendering thread"
    assert outputs["2"][0] == "2", "a value the user set is kept"
    assert outputs[None][1] == outputs["2"][1], "the same frames either way"
