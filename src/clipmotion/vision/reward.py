"""Image reward models: CLIP-Motion's (``motion-image``) and the ZSRM baseline (``zsrm``).

Both read camera frames from the batch (``needs_frames = True``) and expose the render
config their model was trained on (``render_config``), so a trainer makes its env render
the same camera at the same size:

>>> reward = make_reward("motion-image", task, model="runs/drawer.safetensors")   # doctest: +SKIP
>>> env = MotionReward(make_env(task, render=reward.render_config), reward=reward)  # doctest: +SKIP

``motion-image`` (Dang & Edelkamp): label ``I = argmax_k cos(F(o, o'), F(t_k))`` over the
class texts (0 = unwanted motion, 1..n the motions and the goal), reward ``I / n``. Option
``min_confidence=p`` (0 by default, the paper's rule): a pair whose class probability
``softmax(τ·cos)`` is below ``p`` is labelled unwanted and pays 0
(:func:`~clipmotion.vision.metrics.motion_labels`; ``eval-model --min-confidence val``
chooses ``p`` on the model's validation split). With on-policy refresh,
``refresh_confidence=true`` chooses ``p`` anew at every refresh, on the agent's pairs
just labelled (:mod:`clipmotion.vision.refresh`); ``min_confidence`` is then the first
window's.

``zsrm`` (Mahmoudieh et al. 2022, "Zero-Shot Reward Specification via Grounded Natural
Language"): a standard 3-channel CLIP fine-tuned on single frames to tell whether the
goal description holds (state goal predicate, label ``n``). Reward on the frame ``o'``
after the action::

    r(o') = softmax_k(τ · cos(F(o'), F(t_k)))[goal]
          = sigmoid(τ · (cos(F(o'), F(t_goal)) − cos(F(o'), F(t_not))))

with ``t_goal`` the task's goal text, ``t_not`` = "it is not the case that <goal text>"
and ``τ`` CLIP's learned temperature. ``score="cosine"`` gives the raw similarity
``cos(F(o'), F(t_goal))`` instead. Why this form: the paper rewards an observation by
its CLIP similarity to the goal text after fine-tuning CLIP on in-domain images; its code
is not public and only the abstract is on hand here, so we take the similarity
normalised against the one contrast text the classifier was fine-tuned with. It is a
monotone function of the goal similarity margin, bounded in [0, 1] like the other
rewards, and equals the fine-tuned classifier's goal probability. See the README section.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch

from clipmotion.envs import RenderConfig
from clipmotion.hardware import warn_if_bf16_is_slow
from clipmotion.rewards import NO_LABEL, Transitions, register_reward
from clipmotion.tasks import TaskSpec
from clipmotion.vision.checkpoint import SCORE_PRECISIONS, ImageClassifier, load_model
from clipmotion.vision.metrics import motion_labels, similarity_rewards
from clipmotion.vision.refresh import Refresher, refresh_config


@contextmanager
def _torch_threads(threads: int | None) -> Iterator[None]:
    """Compute with ``threads`` torch threads (``None``: as set), then restore the process's count."""
    if threads is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _device(device: str) -> str:
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


class _ImageReward:
    needs_frames = True
    kind = ""
    min_confidence = 0.0

    def __init__(
        self,
        task: TaskSpec,
        model: str | Path | None = None,
        device: str = "auto",
        batch_size: int = 256,
        threads: int | None = None,
        precision: str = "fp32",
        **refresh: Any,
    ) -> None:
        if model is None:
            raise ValueError(f"the {self.name!r} reward needs a trained image model: model=CKPT (--model CKPT)")
        leftover = sorted(k for k in refresh if not k.startswith("refresh_"))
        if leftover:
            raise TypeError(f"{self.name}: unexpected option(s) {leftover}")
        config = refresh_config(refresh)
        if precision not in SCORE_PRECISIONS:
            raise ValueError(f"{self.name}: precision must be one of {', '.join(SCORE_PRECISIONS)}, got {precision!r}")
        self.precision = precision
        """``bf16``: score under bf16 autocast (the CPU's matrix units); ``fp32`` (default)."""
        self.threads = threads
        """torch threads while the model scores a batch (``None``: the process's setting)."""
        self.task = task
        self.classifier: ImageClassifier = load_model(model, task=task, kind=self.kind, device=_device(device))
        if precision == "bf16":
            warn_if_bf16_is_slow(f"the {self.name!r} reward's precision='bf16'", self.classifier.device)
        self.batch_size = batch_size
        self.model_path = str(model)
        self._text: torch.Tensor | None = None
        self.refresher: Refresher | None = None
        if config:
            self.refresher = Refresher(self.classifier, config, min_confidence=self.min_confidence, score=self._score)
        """On-policy refresh (``refresh_every=K`` …, :mod:`clipmotion.vision.refresh`); None = off."""

    @property
    def render_config(self) -> RenderConfig:
        """Camera and image size the model was trained on; render the env with these."""
        return self.classifier.card.render

    def describe(self) -> str:
        c = self.classifier.card
        return (
            f"{self.name}: {self.model_path} ({c.model.arch} @ {c.model.image_size} px, "
            f"{c.render.size} px '{c.render.camera}' frames; {c.pretrained.describe()})"
        )

    def _similarities(self, batch: Transitions, *which: str) -> np.ndarray:
        """The classifier's similarities for the frames ``which`` of the batch."""
        frames = self._frames(batch, *which)
        with _torch_threads(self.threads):
            return self._score(*frames)

    def _score(self, *frames: np.ndarray) -> np.ndarray:
        return self.classifier.similarities(*frames, batch_size=self.batch_size, precision=self.precision)

    @property
    def fine_tunes(self) -> bool:
        """Whether on-policy refresh changes the model's weights (``refresh_steps > 0``)."""
        return self.refresher is not None and self.refresher.config.steps > 0

    def refresh_state(self) -> dict[str, Any] | None:
        """What a resumed run needs to go on refreshing (:meth:`Refresher.state_dict`); None without refresh."""
        return None if self.refresher is None else self.refresher.state_dict()

    def load_refresh_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`refresh_state` (of a copy of this reward with the same options)."""
        if self.refresher is None:
            raise ValueError(f"{self.name}: this reward does not refresh itself, the checkpoint holds a refresh state")
        self.refresher.load_state_dict(state)

    def load_refreshed_weights(self, state: dict[str, Any]) -> None:
        """Score with the weights of a checkpointed :meth:`refresh_state` (the fine-tuned ones)."""
        if not isinstance(state.get("model"), dict):
            raise ValueError("holds no fine-tuned model weights (a refresh state with 'model')")
        self.load_model_state(state["model"])

    def model_state(self) -> dict[str, torch.Tensor]:
        """The scoring model's weights as they are now (fine-tuned ones, after a refresh)."""
        return self.classifier.model.state_dict()

    def load_model_state(self, state: dict[str, torch.Tensor]) -> None:
        """Score with these weights (:meth:`model_state` of another copy of this reward, or the
        ``model`` of a checkpointed refresh state) from the next episode or batch on."""
        self.classifier.model.load_state_dict(state)

    def _observed(self, batch: Transitions, sims: np.ndarray) -> np.ndarray:
        """``sims`` after handing the scored batch to the refresher (which may fine-tune the model
        for the *next* batches); the batch itself keeps the rewards of the model that scored it."""
        if self.refresher is not None:
            with _torch_threads(self.threads):
                self.refresher.observe(batch, sims)
        return sims

    def _frames(self, batch: Transitions, *which: str) -> list[np.ndarray]:
        out = []
        for w in which:
            f = getattr(batch, w)
            if f is None:
                r = self.render_config
                raise ValueError(
                    f"the {self.name!r} reward needs {w} in the batch (render the env: "
                    f"render={{'size': {r.size}, 'camera': '{r.camera}'}})"
                )
            out.append(np.asarray(f))
        return out


class MotionImageReward(_ImageReward):
    """CLIP-Motion's image reward: arg-max motion class of ``(o, o')``, reward ``I / n``."""

    name = "motion-image"
    kind = "motion"

    def __init__(self, task: TaskSpec, model: str | Path | None = None, min_confidence: float = 0.0, **kw) -> None:
        if (
            not isinstance(min_confidence, int | float)
            or isinstance(min_confidence, bool)
            or not 0.0 <= min_confidence < 1.0
        ):
            raise ValueError(f"motion-image option 'min_confidence' must be a number in [0, 1), got {min_confidence!r}")
        self.min_confidence = float(min_confidence)
        """Below this class probability a pair is labelled unwanted (0: the arg-max, the paper's rule)."""
        super().__init__(task, model=model, **kw)

    def similarities(self, batch: Transitions) -> np.ndarray:
        """``(B, n+1)`` cosine similarities of each pair to the class texts."""
        return self._similarities(batch, "frames", "next_frames")

    @property
    def paid_confidence(self) -> float:
        """The threshold the next pairs are labelled with: ``min_confidence``, or with
        ``refresh_confidence`` the one the last refresh chose."""
        return self.min_confidence if self.refresher is None else self.refresher.min_confidence

    def _labels(self, sims: np.ndarray) -> np.ndarray:
        return motion_labels(sims, float(self.classifier.model.temperature.item()), self.paid_confidence)

    def labels(self, batch: Transitions) -> np.ndarray:
        return self._labels(self.similarities(batch))

    def rewards(self, batch: Transitions) -> np.ndarray:
        sims = self.similarities(batch)
        labels = self._labels(sims)  # before the refresher sees the batch: it may choose a new threshold
        self._observed(batch, sims)
        return (labels / self.task.n).astype(np.float32)


class ZSRMReward(_ImageReward):
    """The ZSRM baseline: goal probability (or goal-text similarity) of the frame ``o'``."""

    name = "zsrm"
    kind = "zsrm"

    def __init__(self, task: TaskSpec, model: str | Path | None = None, score: str = "prob", **kw) -> None:
        if score not in ("prob", "cosine"):
            raise ValueError(f"zsrm score must be 'prob' or 'cosine', got {score!r}")
        super().__init__(task, model=model, **kw)
        self.score = score

    def similarities(self, batch: Transitions) -> np.ndarray:
        """``(B, 2)`` cosine similarities of ``o'`` to (not-goal text, goal text)."""
        return self._similarities(batch, "next_frames")

    def goal(self, batch: Transitions) -> np.ndarray:
        """``(B,)`` bool: the classifier says the goal holds in ``o'``."""
        return self.similarities(batch).argmax(1) == 1

    def labels(self, batch: Transitions) -> np.ndarray:
        """ZSRM labels no motions: ``NO_LABEL`` (use :meth:`goal` for its goal decision)."""
        return np.full(batch.size, NO_LABEL, dtype=np.int64)

    def rewards(self, batch: Transitions) -> np.ndarray:
        sim = self._observed(batch, self.similarities(batch))
        if self.score == "cosine":
            return sim[:, 1].astype(np.float32)
        return similarity_rewards("zsrm", sim, self.task.n, float(self.classifier.model.temperature.item()))


register_reward(MotionImageReward.name, MotionImageReward)
register_reward(ZSRMReward.name, ZSRMReward)
