"""On-policy refresh of an image reward model: fine-tuned on the agent's own transitions.

An agent trained on an image reward finds the states where the model is wrong (on
pick-place the agents' transitions were 72% *goal* to the motion model and 0.5% to the
state labeller). While such an agent trains *in simulation*, the state labeller is at
hand: every ``every`` samples the transitions the reward scored since the last refresh,
labelled by the state labeller, join a bounded pool of recent agent pairs, and the model
takes ``steps`` fine-tuning steps on class-balanced batches from that pool. The agent
keeps training on the refreshed model (its earlier transitions keep the rewards they were
given). A deployed image reward never sees states; this is a training-time device only.

>>> reward = make_reward("motion-image", task, model="m.safetensors", refresh_every=10_000)   # doctest: +SKIP

Each refresh first measures the model on the new transitions, *before* fine-tuning on
them (held out from what it was trained on): accuracy, macro-F1, and the mean per-step
reward it gave against the state labeller's. ``steps=0`` only measures, which is the
"without refresh" arm of the comparison. The rows go to ``history`` and, with
``log=PATH``, to a CSV file.

With several sampler workers each worker refreshes its own copy of the model.
"""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from clipmotion.rewards import MotionLabeller, Transitions
from clipmotion.vision.checkpoint import ImageClassifier
from clipmotion.vision.metrics import reward_agreement, scores

REFRESH_FIELDS = (
    "refresh", "samples", "pairs", "accuracy", "macro_f1", "majority_rate",
    "model_reward", "state_reward", "reward_gap", "pool", "steps", "loss",
)  # fmt: skip
"""Columns of the refresh log, one row per refresh."""


@dataclass(frozen=True)
class RefreshConfig:
    every: int
    """Refresh after this many scored samples (transitions)."""
    steps: int = 20
    """Fine-tuning steps per refresh; 0 = only measure the model on the agent's transitions."""
    batch_size: int = 64
    """Pairs per fine-tuning step, drawn class-balanced from the pool."""
    capacity: int = 20_000
    """Pairs kept in the pool (the newest; older ones drop out)."""
    lr: float = 1e-5
    """AdamW learning rate of the refresh steps."""
    seed: int = 0
    """Seeds the batches drawn from the pool."""
    log: str | None = None
    """CSV file the refresh rows are appended to (created with a header)."""

    def __post_init__(self) -> None:
        for name, low in (("every", 1), ("steps", 0), ("batch_size", 1), ("capacity", 1), ("seed", 0)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"refresh_{name} must be an integer >= {low}, got {value!r}")
        if not isinstance(self.lr, int | float) or isinstance(self.lr, bool) or not self.lr > 0:
            raise ValueError(f"refresh_lr must be a number > 0, got {self.lr!r}")


class Refresher:
    """The pool of labelled agent pairs and the refresh steps of one :class:`ImageClassifier`."""

    def __init__(self, classifier: ImageClassifier, config: RefreshConfig) -> None:
        self.classifier = classifier
        self.config = config
        self.labeller = MotionLabeller(classifier.task)
        self.history: list[dict[str, Any]] = []
        self._frames: list[np.ndarray] = []  # per pool entry: (2, H, W, 3) (o, o') or (1, H, W, 3) (o')
        self._targets: list[int] = []
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # (similarities, targets) since the last refresh
        self._since = 0
        self._samples = 0
        self._gen = torch.Generator().manual_seed(config.seed)
        self._opt: torch.optim.Optimizer | None = None

    def observe(self, batch: Transitions, similarities: np.ndarray) -> None:
        """Record scored transitions (their state labels, frames and the model's similarities);
        refresh when ``every`` samples have been scored since the last refresh."""
        y = self.classifier.targets(self.labeller.labels(batch.obs, batch.next_obs))
        frames = (batch.frames, batch.next_frames) if self.classifier.card.model.frames == 2 else (batch.next_frames,)
        stacked = np.stack([np.asarray(f) for f in frames], axis=1)  # (B, m, H, W, 3)
        self._frames.extend(stacked)
        self._targets.extend(int(v) for v in y)
        extra = len(self._targets) - self.config.capacity
        if extra > 0:
            del self._frames[:extra], self._targets[:extra]
        self._pending.append((np.asarray(similarities), y))
        self._since += len(y)
        self._samples += len(y)
        if self._since >= self.config.every:
            self.refresh()

    def refresh(self) -> dict[str, Any]:
        """Measure the model on the transitions since the last refresh, then fine-tune it."""
        sims = np.concatenate([s for s, _ in self._pending])
        y = np.concatenate([t for _, t in self._pending])
        clf = self.classifier
        measured = scores(y, sims.argmax(1), clf.names)
        reward = reward_agreement(clf.kind, sims, y, clf.task.n, float(clf.model.temperature.item()))
        loss = self._fine_tune() if self.config.steps else float("nan")
        row = {
            "refresh": len(self.history) + 1, "samples": self._samples, "pairs": len(y),
            "accuracy": measured["accuracy"], "macro_f1": measured["macro_f1"],
            "majority_rate": measured["majority_rate"], "model_reward": reward["model"],
            "state_reward": reward["state"], "reward_gap": reward["gap"], "pool": len(self._targets),
            "steps": self.config.steps, "loss": loss,
        }  # fmt: skip
        self.history.append(row)
        self._pending, self._since = [], 0
        if self.config.log:
            self._write(row)
        return row

    def _fine_tune(self) -> float:
        from clipmotion.vision.train import train_step

        model = self.classifier.model
        tokens = self.classifier.tokens.to(self.classifier.device)
        if self._opt is None:
            model.clip.token_embedding.requires_grad_(False)  # as in finetune
            params = [p for p in model.parameters() if p.requires_grad]
            self._opt = torch.optim.AdamW(params, lr=self.config.lr)
        y_all = np.asarray(self._targets)
        counts = np.bincount(y_all, minlength=len(self.classifier.names)).astype(np.float64)
        weights = torch.from_numpy(1.0 / counts[y_all])  # class-balanced: the rare motions count
        losses = []
        model.train()
        try:
            for _ in range(self.config.steps):
                idx = torch.multinomial(weights, self.config.batch_size, replacement=True, generator=self._gen).numpy()
                frames = np.stack([self._frames[i] for i in idx])  # (B, m, H, W, 3)
                x = model.pixels(*(frames[:, j] for j in range(frames.shape[1])))
                target = torch.from_numpy(y_all[idx]).to(self.classifier.device)
                loss, _ = train_step(model, x, target, tokens, self._opt, amp=False)
                losses.append(loss)
        finally:
            model.eval()
        return float(np.mean(losses))

    def _write(self, row: dict[str, Any]) -> None:
        path = Path(self.config.log)  # type: ignore[arg-type]
        path.parent.mkdir(parents=True, exist_ok=True)
        new = not path.is_file()
        with path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=REFRESH_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)


def refresh_config(options: dict[str, Any]) -> RefreshConfig | None:
    """A :class:`RefreshConfig` from reward options ``refresh_every``, ``refresh_steps`` … (``None``
    when there are none); an unknown ``refresh_*`` option, or one without ``refresh_every``, is an error."""
    mine = {k.removeprefix("refresh_"): v for k, v in options.items() if k.startswith("refresh_")}
    if not mine:
        return None
    known = sorted(asdict(RefreshConfig(every=1)))
    allowed = ", ".join(f"refresh_{k}" for k in known)
    unknown = sorted(f"refresh_{k}" for k in set(mine) - set(known))
    if unknown:
        raise ValueError(f"unknown image reward option(s) {unknown}; refresh options: {allowed}")
    if "every" not in mine:
        raise ValueError(f"refresh options need refresh_every (samples between refreshes); refresh options: {allowed}")
    return RefreshConfig(**mine)
