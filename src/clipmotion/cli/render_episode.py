"""``clipmotion render-episode``: an annotated GIF/MP4 of one episode."""

from __future__ import annotations

import argparse

from clipmotion.envs import DEFAULT_CAMERA, PAPER_EPISODE_STEPS
from clipmotion.experiments.episode_video import DISPLAY_SIZE, annotate, record, write_video
from clipmotion.tasks import load_task


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render-episode", help="render one episode with its motion labels and rewards")
    p.add_argument("--task", required=True)
    p.add_argument("--policy", default="expert", help="expert, noisy, random, or a training run folder (RUN_DIR)")
    p.add_argument("--model", help="an image-model checkpoint (motion-image): its labels are shown beside the state's")
    p.add_argument("--out", required=True, help="FILE.gif or FILE.mp4")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", type=int, default=DISPLAY_SIZE, help="display frame size in pixels")
    p.add_argument("--camera", default=DEFAULT_CAMERA)
    p.add_argument("--episode-steps", type=int, default=PAPER_EPISODE_STEPS)
    p.add_argument("--fps", type=int, default=10)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    model = None
    if args.model:
        import clipmotion.vision  # noqa: F401  (registers the image rewards)
        from clipmotion.rewards import make_reward

        model = make_reward("motion-image", task, model=args.model)
    ep = record(task, args.policy, args.seed, args.size, args.camera, args.episode_steps, model)
    path = write_video(annotate(ep, task), args.out, args.fps)
    agree = ""
    if ep.image_labels is not None:
        agree = f", image model agrees with the state labeller on {(ep.image_labels == ep.state_labels).mean():.0%}"
    print(f"wrote {path} ({len(ep.state_labels)} steps{agree})")
    return 0
