"""An annotated episode: camera frames with each step's motion label and reward.

Each frame shows the image after the step, a caption with the state labeller's motion
and reward (and, with an image model, the image model's, green where it agrees with the
state labeller and red where it does not), and a timeline strip of the whole episode's
labels with a cursor at the current step. Written as a GIF (Pillow) or MP4 (imageio with
its ffmpeg plugin), atomically: a temporary file renamed into place when complete.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from clipmotion.data import make_policy, resolve_policy_name
from clipmotion.data.policies import start_episode
from clipmotion.envs import DEFAULT_CAMERA, PAPER_EPISODE_STEPS, FastRenderer, RenderConfig, make_env
from clipmotion.envs.episode import run_episode
from clipmotion.files import atomic_path
from clipmotion.rewards import MotionLabeller, RewardModel, Transitions
from clipmotion.tasks import TaskSpec

PALETTE = [(120, 120, 120), (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194)]  # fmt: skip
"""Label colours of the timeline strip: grey for unwanted, then one per motion."""
FORMATS = (".gif", ".mp4")


@dataclass(frozen=True)
class AnnotatedEpisode:
    frames: np.ndarray
    """``(T+1, S, S, 3)`` display frames."""
    state_labels: np.ndarray
    image_labels: np.ndarray | None
    success: np.ndarray


DISPLAY_SIZE = 256
"""Side in pixels of the frames an annotated episode shows (not the image model's frames)."""


def record(
    task: TaskSpec,
    policy: str,
    seed: int = 0,
    size: int = DISPLAY_SIZE,
    camera: str = DEFAULT_CAMERA,
    episode_steps: int = PAPER_EPISODE_STEPS,
    image_model: RewardModel | None = None,
) -> AnnotatedEpisode:
    """Run one episode, rendering display frames (and the image model's own frames)."""
    env = make_env(task, episode_steps=episode_steps, render={"size": size, "camera": camera}, seed=seed)
    actor = make_policy(resolve_policy_name(policy), task, np.random.default_rng(seed))
    model_renderer = None
    if image_model is not None:
        config: RenderConfig = image_model.render_config  # type: ignore[attr-defined]
        model_renderer = FastRenderer(env.sim.model, config)

    def render() -> tuple[np.ndarray, np.ndarray | None]:  # the display frame, then the image model's
        return env.render(), model_renderer.render(env.sim.data) if model_renderer else None

    try:
        steps = run_episode(
            env, lambda obs, _t: actor.act(obs), seed=seed, render_fn=render, on_reset=lambda: start_episode(actor)
        )
    finally:
        if model_renderer:
            model_renderer.close()
        env.close()
    frames, model_frames = zip(*steps.frames, strict=True)  # type: ignore[misc]
    states = steps.observations
    state_labels = MotionLabeller(task).labels(states[:-1], states[1:])
    image_labels = None
    if image_model is not None:
        mf = np.stack(model_frames)
        image_labels = image_model.labels(Transitions(states[:-1], states[1:], frames=mf[:-1], next_frames=mf[1:]))
    return AnnotatedEpisode(np.stack(frames), state_labels, image_labels, steps.success)


def _font(px: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def annotate(ep: AnnotatedEpisode, task: TaskSpec, model_name: str = "image") -> list[Image.Image]:
    """One PIL image per step: frame after the step, caption, timeline strip."""
    T = len(ep.state_labels)
    size = ep.frames.shape[1]
    line = max(12, size // 18)
    caption_h = line * (3 if ep.image_labels is not None else 2) + 8
    strip_h = max(8, size // 24)
    font = _font(line - 2)
    strip = np.zeros((strip_h, size, 3), np.uint8)
    cols = (np.arange(size) * T // size).clip(0, T - 1)
    strip[:] = np.array([PALETTE[lab % len(PALETTE)] for lab in ep.state_labels[cols]], np.uint8)
    out = []
    for t in range(T):
        canvas = Image.new("RGB", (size, size + caption_h + strip_h), (255, 255, 255))
        canvas.paste(Image.fromarray(ep.frames[t + 1]), (0, 0))
        bar = strip.copy()
        x = int(t * size / T)
        bar[:, max(0, x - 1) : x + 2] = 0
        canvas.paste(Image.fromarray(bar), (0, size + caption_h))
        draw = ImageDraw.Draw(canvas)
        s = int(ep.state_labels[t])
        done = "success" if ep.success[t] else "no success yet"
        draw.text((4, size + 2), f"step {t + 1}/{T} · {done}", fill=(0, 0, 0), font=font)
        draw.text((4, size + 2 + line), f"state: {task.label_name(s)}  r={s / task.n:.2f}",
                  fill=PALETTE[s % len(PALETTE)], font=font)  # fmt: skip
        if ep.image_labels is not None:
            i = int(ep.image_labels[t])
            colour = (20, 140, 20) if i == s else (200, 20, 20)
            draw.text((4, size + 2 + 2 * line), f"{model_name}: {task.label_name(i)}  r={i / task.n:.2f}",
                      fill=colour, font=font)  # fmt: skip
        out.append(canvas)
    return out


def write_video(images: list[Image.Image], out: str | Path, fps: int = 10) -> Path:
    """Write the frames as GIF or MP4 by the file's suffix, atomically."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ValueError(f"{out}: unknown video format {out.suffix!r}; allowed: {', '.join(FORMATS)}")
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, suffix=out.suffix) as tmp:  # PIL and imageio pick the format by the suffix
        if out.suffix.lower() == ".gif":
            images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        else:
            import imageio.v3 as iio

            try:
                video = np.stack([np.asarray(im) for im in images])
                h, w = video.shape[1] // 2 * 2, video.shape[2] // 2 * 2  # yuv420p needs even sides
                iio.imwrite(tmp, video[:, :h, :w], fps=fps, plugin="pyav", codec="libx264")
            except (ImportError, ValueError, TypeError) as e:
                raise ValueError(f"{out}: writing MP4 needs PyAV (pip install av); write a .gif instead ({e})") from e
    return out
