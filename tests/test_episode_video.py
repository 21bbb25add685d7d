"""The annotated episode renderer."""

import numpy as np
import pytest
from PIL import Image

from clipmotion.data import resolve_policy_name
from clipmotion.envs import RenderConfig
from clipmotion.experiments.episode_video import annotate, record, write_video
from clipmotion.rewards import MotionLabeller
from clipmotion.tasks import load_task


class ShiftedStateModel:
    """A stand-in image model: the state labels, zeroed on every other step; checks its frames."""

    name = "motion-image"
    needs_frames = True
    render_config = RenderConfig(size=32, camera="corner2")

    def __init__(self, task):
        self.task = task
        self.labeller = MotionLabeller(task)

    def labels(self, batch):
        assert batch.frames.shape[1:] == (32, 32, 3) and batch.frames.shape == batch.next_frames.shape
        labels = self.labeller.labels(batch.obs, batch.next_obs)
        labels[::2] = 0  # disagree on every other step
        return labels


def test_record_and_annotate_with_an_image_model(tmp_path):
    task = load_task("pick-place-v3")
    ep = record(task, "expert", seed=0, size=64, episode_steps=20, image_model=ShiftedStateModel(task))
    assert ep.frames.shape == (21, 64, 64, 3)
    np.testing.assert_array_equal(ep.state_labels, MotionLabeller(task).labels(*_states(task)))
    assert (ep.image_labels[::2] == 0).all()
    images = annotate(ep, task)
    assert len(images) == 20 and images[0].size[0] == 64 and images[0].size[1] > 64
    path = write_video(images, tmp_path / "ep.gif", fps=5)
    with Image.open(path) as gif:
        assert gif.n_frames == 20


def _states(task):
    """The same expert episode's states, re-run without rendering (rendering must not change them)."""
    from clipmotion.data import make_policy, rollout
    from clipmotion.envs import make_env

    expert = make_policy("expert", task, np.random.default_rng(0))
    ep = rollout(make_env(task, episode_steps=20, seed=0), expert, seed=0)
    return ep.obs, ep.next_obs


def test_mp4_output(tmp_path):
    task = load_task("button-press-v3")
    ep = record(task, "random", seed=1, size=48, episode_steps=10)
    path = write_video(annotate(ep, task), tmp_path / "ep.mp4")
    import imageio.v3 as iio

    assert iio.imread(path, plugin="pyav").shape[0] == 10


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match=r"unknown video format '.avi'; allowed: .gif, .mp4"):
        write_video([Image.new("RGB", (8, 8))], tmp_path / "x.avi")
    with pytest.raises(ValueError, match="neither expert, noisy, random nor a training run folder"):
        resolve_policy_name(str(tmp_path / "no-such-run"))
    assert not list(tmp_path.iterdir()), "nothing half-written left behind"
