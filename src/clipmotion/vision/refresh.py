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

``rehearse=S`` draws a share ``S`` of every fine-tuning batch from the model's own training
split instead of the pool (class-balanced there too). The pool holds only what the agent does
now; fine-tuned on it alone, a model forgets the motions the agent has stopped showing (on
button-press: no push and no goal pair in the pool at 100K, and the refreshed model's goal F1 on
its own validation episodes fell from 0.98 to 0.03), and then never pays them again.

With several sampler workers each worker refreshes its own copy of the model.

:meth:`Refresher.state_dict` holds all a resumed run needs to go on refreshing as the
uninterrupted run would (the fine-tuned weights, the optimiser, the pool, the window since
the last refresh, the counters and the batch generator); the trainer keeps it in every
checkpoint (``reward-<worker>.pt``), so a refreshing run resumes after a crash.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from clipmotion.files import atomic_write
from clipmotion.rewards import MotionLabeller, Transitions
from clipmotion.vision.checkpoint import ImageClassifier
from clipmotion.vision.metrics import choose_min_confidence, predicted_labels, reward_agreement, scores

REFRESH_FIELDS = (
    "refresh", "samples", "pairs", "accuracy", "macro_f1", "majority_rate",
    "model_reward", "state_reward", "reward_gap", "pool", "steps", "loss", "min_confidence",
)  # fmt: skip
"""Columns of the refresh log, one row per refresh."""

HELD_OUT_EVERY = 5
"""With ``confidence``, every fifth pair of a window is kept out of that refresh's fine-tuning:
the fine-tuned model re-scores them and the threshold is chosen on them (they join the pool after)."""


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
    confidence: bool = False
    """Motion models: after each refresh, choose the reward's ``min_confidence`` anew (the
    threshold of :data:`~clipmotion.vision.metrics.CONFIDENCE_GRID` whose reward is closest to
    the state labeller's) on the window's held-out fifth, re-scored by the fine-tuned model
    (by the unchanged model with ``steps=0``, on the whole window)."""
    rehearse: float = 0.0
    """Share of every fine-tuning batch drawn (class-balanced) from the model's own training split
    rather than from the pool, so that the motions the agent no longer shows are not forgotten
    (0 = off, every pair from the pool). On button-press a refresh pool held no push and no goal
    pair, and the model fine-tuned on it alone lost both (``results/image-100k/refresh-forgetting.md``)."""
    rehearse_data: str | None = None
    """The dataset folder rehearsed from; ``None``: the one the model's card says it was trained on
    (``training.data.dir``). Its training split (the card's ``val_fraction`` and ``split_seed``) is
    used, so the model's validation episodes stay held out."""

    def __post_init__(self) -> None:
        check_refresh_counts(self, "refresh_")
        if not isinstance(self.confidence, bool):
            raise ValueError(f"refresh_confidence must be true or false, got {self.confidence!r}")
        if not isinstance(self.rehearse, int | float) or isinstance(self.rehearse, bool) or not 0 <= self.rehearse < 1:
            raise ValueError(f"refresh_rehearse must be a share in [0, 1), got {self.rehearse!r}")
        if self.rehearse_data is not None and not isinstance(self.rehearse_data, str):
            raise ValueError(f"refresh_rehearse_data must be a dataset folder, got {self.rehearse_data!r}")
        if self.rehearse_data is not None and not self.rehearse:
            raise ValueError("refresh_rehearse_data is only read with refresh_rehearse > 0 (the share of each batch)")
        n_old = self.rehearsed_per_batch
        if self.rehearse and not 0 < n_old < self.batch_size:
            raise ValueError(
                f"refresh_rehearse={self.rehearse} of refresh_batch_size={self.batch_size} is {n_old} rehearsed pairs "
                f"and {self.batch_size - n_old} pool pairs per step; each must be at least 1"
            )

    @property
    def rehearsed_per_batch(self) -> int:
        """Pairs of every fine-tuning batch drawn from the training split (0 without ``rehearse``)."""
        return round(self.rehearse * self.batch_size)


def check_refresh_counts(config: Any, prefix: str) -> None:
    """The settings every refresher has: ``every``, ``steps``, ``batch_size``, ``capacity``, ``seed`` whole
    numbers (``every``, ``batch_size``, ``capacity`` at least 1) and ``lr`` > 0; an error names the option
    (``prefix`` + name)."""
    for name, low in (("every", 1), ("steps", 0), ("batch_size", 1), ("capacity", 1), ("seed", 0)):
        value = getattr(config, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ValueError(f"{prefix}{name} must be an integer >= {low}, got {value!r}")
    if not isinstance(config.lr, int | float) or isinstance(config.lr, bool) or not config.lr > 0:
        raise ValueError(f"{prefix}lr must be a number > 0, got {config.lr!r}")


class Refresher:
    """The pool of labelled agent pairs and the refresh steps of one :class:`ImageClassifier`."""

    def __init__(
        self,
        classifier: ImageClassifier,
        config: RefreshConfig,
        min_confidence: float = 0.0,
        score: Callable[..., np.ndarray] | None = None,
    ) -> None:
        if config.confidence and classifier.kind != "motion":
            kind = classifier.kind
            raise ValueError(f"refresh_confidence chooses a motion model's min_confidence; a {kind} model has none")
        self.classifier = classifier
        self.config = config
        self.min_confidence = min_confidence
        """The reward's ``min_confidence`` (motion models): the logged labels and rewards are the ones it
        paid; with ``confidence`` the refresher chooses it anew at each refresh and the reward reads it here."""
        self._score = score or classifier.similarities
        """Frames -> similarities, as the reward scores them (its batch size and precision)."""
        self.labeller = MotionLabeller(classifier.task)
        self.history: list[dict[str, Any]] = []
        self._frames: list[np.ndarray] = []  # per pool entry: (2, H, W, 3) (o, o') or (1, H, W, 3) (o')
        self._targets: list[int] = []
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # (similarities, targets) since the last refresh
        self._held: list[np.ndarray] = []  # confidence: the window's held-out pairs' frames, kept out of the pool
        self._held_targets: list[int] = []
        self._since = 0
        self._samples = 0
        self._gen = torch.Generator().manual_seed(config.seed)
        self._opt: torch.optim.Optimizer | None = None
        self._rehearsal: tuple[np.ndarray, np.ndarray] | None = None  # (pairs' frames (N, m, H, W, 3), targets)
        self._rehearsal_weights: torch.Tensor | None = None  # class-balanced draw weights of those pairs
        if config.rehearse and config.steps:
            self._rehearsal = rehearsal_set(classifier, config.rehearse_data)
            self._rehearsal_weights = _balanced_weights(self._rehearsal[1], len(classifier.names))

    def observe(self, batch: Transitions, similarities: np.ndarray) -> None:
        """Record scored transitions (their state labels, frames and the model's similarities);
        refresh when ``every`` samples have been scored since the last refresh."""
        y = self.classifier.targets(self.labeller.labels(batch.obs, batch.next_obs))
        held = np.zeros(len(y), dtype=bool)
        if self.config.steps:  # only fine-tuning reads the frames: a measure-only pool keeps the labels
            pair = self.classifier.card.model.frames == 2
            frames = (batch.frames, batch.next_frames) if pair else (batch.next_frames,)
            stacked = np.stack([np.asarray(f) for f in frames], axis=1)  # (B, m, H, W, 3)
            if self.config.confidence:
                held = (self._samples + np.arange(len(y))) % HELD_OUT_EVERY == HELD_OUT_EVERY - 1
                self._held.extend(stacked[held])
                self._held_targets.extend(int(v) for v in y[held])
            self._frames.extend(stacked[~held])
        self._targets.extend(int(v) for v in y[~held])
        self._trim()
        self._pending.append((np.asarray(similarities), y))
        self._since += len(y)
        self._samples += len(y)
        if self._since >= self.config.every:
            self.refresh()

    def _trim(self) -> None:
        """The pool back to its capacity (the oldest pairs drop out)."""
        extra = len(self._targets) - self.config.capacity
        if extra > 0:
            del self._frames[:extra], self._targets[:extra]

    def refresh(self) -> dict[str, Any]:
        """Measure the model on the transitions since the last refresh, then fine-tune it (and, with
        ``confidence``, choose the threshold the next window is paid with)."""
        sims = np.concatenate([s for s, _ in self._pending])
        y = np.concatenate([t for _, t in self._pending])
        clf = self.classifier
        tau = float(clf.model.temperature.item())
        measured = scores(y, predicted_labels(clf.kind, sims, tau, self.min_confidence), clf.names)
        reward = reward_agreement(clf.kind, sims, y, clf.task.n, tau, self.min_confidence)
        loss = self._fine_tune() if self.config.steps else float("nan")
        paid = self.min_confidence
        if self.config.confidence:
            self._choose_confidence(sims, y)
            self._release_held()
        row = {
            "refresh": len(self.history) + 1, "samples": self._samples, "pairs": len(y),
            "accuracy": measured["accuracy"], "macro_f1": measured["macro_f1"],
            "majority_rate": measured["majority_rate"], "model_reward": reward["model"],
            "state_reward": reward["state"], "reward_gap": reward["gap"], "pool": len(self._targets),
            "steps": self.config.steps, "loss": loss, "min_confidence": paid,
        }  # fmt: skip
        self.history.append(row)
        self._pending, self._since = [], 0
        if self.config.log:
            self._write(row)
        return row

    def _choose_confidence(self, sims: np.ndarray, y: np.ndarray) -> None:
        """``min_confidence`` anew: on the held-out pairs re-scored by the fine-tuned model;
        without fine-tuning (``steps=0``), or with none held out, on the window's own similarities."""
        if self.config.steps and self._held:
            sims, y = self._score(*_columns(np.stack(self._held))), np.asarray(self._held_targets)
        tau = float(self.classifier.model.temperature.item())
        self.min_confidence = choose_min_confidence(sims, y, self.classifier.task.n, tau)

    def _release_held(self) -> None:
        """The window's held-out pairs join the pool, once the threshold has been chosen on them."""
        self._frames.extend(self._held)
        self._targets.extend(self._held_targets)
        self._held, self._held_targets = [], []
        self._trim()

    def _fine_tune(self) -> float:
        from clipmotion.vision.train import train_step

        model = self.classifier.model
        tokens = self.classifier.tokens.to(self.classifier.device)
        opt = self._optimizer()
        y_all = np.asarray(self._targets)
        weights = _balanced_weights(y_all, len(self.classifier.names))  # the rare motions count
        n_old = self.config.rehearsed_per_batch if self._rehearsal is not None else 0
        n_pool = self.config.batch_size - n_old
        losses = []
        model.train()
        try:
            for _ in range(self.config.steps):
                idx = torch.multinomial(weights, n_pool, replacement=True, generator=self._gen).numpy()
                frames = np.stack([self._frames[i] for i in idx])  # (B, m, H, W, 3)
                y = y_all[idx]
                if self._rehearsal is not None:  # the rest of the batch from the model's own training split
                    old_frames, old_y = self._rehearsal
                    j = torch.multinomial(self._rehearsal_weights, n_old, replacement=True, generator=self._gen).numpy()
                    frames, y = np.concatenate([frames, old_frames[j]]), np.concatenate([y, old_y[j]])
                x = model.pixels(*_columns(frames))
                target = torch.from_numpy(y).to(self.classifier.device)
                loss, _ = train_step(model, x, target, tokens, opt, amp=False)
                losses.append(loss)
        finally:
            model.eval()
        return float(np.mean(losses))

    def _optimizer(self) -> torch.optim.Optimizer:
        """The refresh steps' AdamW, made on first use (the token embedding stays frozen, as in finetune)."""
        if self._opt is None:
            model = self.classifier.model
            model.clip.token_embedding.requires_grad_(False)
            self._opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=self.config.lr)
        return self._opt

    def state_dict(self) -> dict[str, Any]:
        """Tensors and plain values (``torch.load(weights_only=True)`` reads them back): what
        :meth:`load_state_dict` needs to go on exactly as this refresher would. A measure-only
        refresher (``steps=0``) never changes its model, so it keeps neither weights nor frames."""
        tuned = self.config.steps > 0
        return {
            "config": asdict(self.config) | {"log": None},
            "model": self.classifier.model.state_dict() if tuned else None,
            "optimizer": None if self._opt is None else self._opt.state_dict(),
            "generator": self._gen.get_state(),
            "frames": torch.from_numpy(np.stack(self._frames)) if self._frames else None,
            "targets": torch.tensor(self._targets, dtype=torch.int64),
            "pending": [(torch.from_numpy(sims), torch.from_numpy(y)) for sims, y in self._pending],
            "held": torch.from_numpy(np.stack(self._held)) if self._held else None,
            "held_targets": torch.tensor(self._held_targets, dtype=torch.int64),
            "min_confidence": self.min_confidence,
            "since": self._since,
            "samples": self._samples,
            "history": [dict(row) for row in self.history],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; a state from a refresher of other settings is a ``ValueError``
        (resuming with it would not be the run that was checkpointed)."""
        mine = asdict(self.config) | {"log": None}
        if state.get("config") != mine:
            raise ValueError(f"the checkpointed refresh state has settings {state.get('config')}, this reward {mine}")
        if state["model"] is not None:
            self.classifier.model.load_state_dict(state["model"])
        if state["optimizer"] is not None:
            self._optimizer().load_state_dict(state["optimizer"])
        self._gen.set_state(state["generator"])
        self._frames = [] if state["frames"] is None else list(state["frames"].numpy())
        self._targets = [int(v) for v in state["targets"].tolist()]
        self._pending = [(sims.numpy(), y.numpy()) for sims, y in state["pending"]]
        self._held = [] if state.get("held") is None else list(state["held"].numpy())
        self._held_targets = [int(v) for v in state["held_targets"].tolist()] if "held_targets" in state else []
        self.min_confidence = float(state.get("min_confidence", self.min_confidence))
        self._since, self._samples = int(state["since"]), int(state["samples"])
        self.history = [dict(row) for row in state["history"]]

    def _write(self, row: dict[str, Any]) -> None:
        append_row(self.config.log, row)  # type: ignore[arg-type]


def rehearsal_set(classifier: ImageClassifier, data: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The training split of the dataset a model was trained on (or of ``data``) as refresh pool
    entries: ``(N, m, H, W, 3)`` uint8 frames ((o, o') for a motion model, (o') for ZSRM) and the
    model's ``(N,)`` targets."""
    from clipmotion.vision.datasets import read_split

    trained_on = classifier.card.training.get("data") or {}
    where = data or trained_on.get("dir")
    if not where:
        raise ValueError(
            "refresh_rehearse: the model's card does not say which dataset it was trained on; "
            "give it as refresh_rehearse_data=DIR"
        )
    if not Path(where).is_dir():
        raise FileNotFoundError(f"refresh_rehearse: dataset folder {where} not found (refresh_rehearse_data=DIR)")
    split = (trained_on.get("val_fraction", 0.1), trained_on.get("split_seed", 0))
    pairs = read_split(where, classifier.task, "train", *split)
    render = classifier.card.render
    if (pairs.render.size, pairs.render.camera) != (render.size, render.camera):
        raise ValueError(
            f"refresh_rehearse: {where} holds {pairs.render.size} px '{pairs.render.camera}' frames, "
            f"the model takes {render.size} px '{render.camera}'"
        )
    columns = (pairs.first, pairs.first + 1) if classifier.card.model.frames == 2 else (pairs.first + 1,)
    frames = np.stack([pairs.frames[c] for c in columns], axis=1)
    return frames, classifier.targets(pairs.labels)


def _balanced_weights(targets: np.ndarray, n_classes: int) -> torch.Tensor:
    """Per-pair draw weights that give every class present the same total (1 / its count)."""
    counts = np.bincount(targets, minlength=n_classes).astype(np.float64)
    return torch.from_numpy(1.0 / np.maximum(counts, 1)[targets])


def _columns(frames: np.ndarray) -> list[np.ndarray]:
    """``(B, m, H, W, 3)`` pool entries -> the ``m`` frame arrays ``(B, H, W, 3)`` a model takes ((o, o') or (o'))."""
    return [frames[:, j] for j in range(frames.shape[1])]


def write_log(path: str | Path, rows: list[dict[str, Any]], fields: tuple[str, ...] = REFRESH_FIELDS) -> None:
    """``path`` anew with a header of ``fields`` and ``rows`` (a resumed run's history), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: _write_rows(tmp, rows, fields, mode="w", header=True))


def append_row(path: str | Path, row: dict[str, Any], fields: tuple[str, ...] = REFRESH_FIELDS) -> None:
    """One row onto a refresh log, the header first if the file is new."""
    path = Path(path)
    _write_rows(path, [row], fields, mode="a", header=not path.is_file())


def _write_rows(path: Path, rows: list[dict[str, Any]], fields: tuple[str, ...], mode: str, header: bool) -> None:
    """``rows`` of a refresh log into ``path`` (opened with ``mode``), its header first if asked."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open(mode, newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        if header:
            w.writeheader()
        w.writerows(rows)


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
