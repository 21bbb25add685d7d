"""Contrastive fine-tuning of the image model on labelled pairs.

Each step takes a class-balanced batch of pairs (or single frames ``o'`` for ZSRM),
embeds them and the texts of *all* the task's classes, and minimises the cross-entropy
of ``τ · cos(F(o,o'), F(t_k))`` over the classes ``k`` with the true class as target,
``τ`` being CLIP's learned temperature (``logit_scale``, clamped at 100). This is CLIP's
image→text contrastive loss with the task's fixed set of class texts as the candidates
(both towers are trained). Sampling is class-balanced (with replacement, weight
``1 / count(class)``) because unwanted steps can dominate a dataset.

After every epoch the model is evaluated on the held-out episodes and the checkpoint
(and the resume state) are written atomically, so ``--resume`` continues after the last
finished epoch. The forward pass runs under bf16 autocast on a GPU, and on the CPU with
``precision="bf16"`` (its matrix units: 1.36x the pairs/s of fp32 for the small config,
``benchmarks/bench_vision.py``); weights, AdamW state and the loss stay fp32.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from clipmotion.envs import RenderConfig
from clipmotion.files import atomic_write
from clipmotion.hardware import warn_if_bf16_is_slow
from clipmotion.seeds import epoch_seed
from clipmotion.tasks import TaskSpec
from clipmotion.vision.checkpoint import (
    ImageClassifier,
    ModelCard,
    save_model,
)
from clipmotion.vision.metrics import scores
from clipmotion.vision.model import (
    ImageCLIP,
    ModelConfig,
    PretrainedSource,
    default_image_size,
    resolve_arch,
    resolve_pretrained,
    tokenizer,
)
from clipmotion.vision.pairs import PairSet
from clipmotion.vision.texts import check_kind, class_names, targets

RESUME_SUFFIX = ".resume.pt"
PRECISIONS = ("auto", "fp32", "bf16")


@dataclass(frozen=True)
class FinetuneConfig:
    """Fine-tuning settings; the resolved config is stored in the checkpoint."""

    kind: str = "motion"
    """``motion`` (CLIP-Motion, pairs) or ``zsrm`` (the baseline, single frames ``o'``)."""
    arch: str = "small"
    """Image-model config: ``small`` or ``RN50-quickgelu``."""
    image_size: int = 0
    """Network input side; 0 = the config's default (64 small, 224 RN50)."""
    pretrained: str = "none"
    """open_clip tag (e.g. ``openai``), a local weights file, or ``none`` (random init)."""
    epochs: int = 5
    batch_size: int = 64
    lr: float = 0.0
    """AdamW learning rate; 0 = 1e-3 from random init, 1e-5 from pretrained weights."""
    weight_decay: float = 1e-4
    warmup_steps: int = 50
    """Linear warm-up, then cosine decay to 0 over all epochs."""
    balanced: bool = True
    """Class-balanced sampling (weight 1/count per class, with replacement)."""
    pairs_per_epoch: int = 0
    """Pairs drawn per epoch; 0 = the size of the training split."""
    seed: int = 0
    threads: int = 1
    """torch CPU threads. 1 by default: on 2 shared cores, 2 threads measured 3x slower."""
    freeze_token_embedding: bool = True
    """Keep the text token embedding (49408 rows, 79% of the small model) fixed: the class
    texts use a few dozen tokens, and AdamW would otherwise update every row each step."""
    device: str = "auto"
    """``auto`` (cuda when present), ``cpu`` or ``cuda``."""
    eval_batch_size: int = 256
    reversed_pairs: bool = False
    """Train also on every training pair played backwards, ``(o', o)``, labelled by the state
    labeller on ``(s', s)`` (``motion`` only; the caller reads them: ``read_split(...,
    reversed_pairs=True)``). The held-out pairs stay forward."""
    precision: str = "auto"
    """``auto`` (bf16 autocast on a GPU, fp32 on the CPU), ``fp32`` or ``bf16`` (autocast on either)."""

    def __post_init__(self) -> None:
        check_kind(self.kind)
        object.__setattr__(self, "arch", resolve_arch(self.arch))
        if self.image_size == 0:
            object.__setattr__(self, "image_size", default_image_size(self.arch))
        for name in ("epochs", "batch_size", "threads", "eval_batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.lr < 0 or self.weight_decay < 0 or self.pairs_per_epoch < 0 or self.warmup_steps < 0:
            raise ValueError("lr, weight_decay, warmup_steps and pairs_per_epoch must be >= 0")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device must be auto, cpu or cuda, got {self.device!r}")
        if self.reversed_pairs and self.kind != "motion":
            raise ValueError("reversed_pairs needs a pair model (kind motion); ZSRM sees one frame")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        ModelConfig(self.arch, self.image_size, self.frames)  # validates the size

    @property
    def frames(self) -> int:
        return 2 if self.kind == "motion" else 1

    def learning_rate(self, pretrained: PretrainedSource) -> float:
        if self.lr > 0:
            return self.lr
        return 1e-3 if pretrained.random_init else 1e-5

    def autocast(self, device: torch.device) -> bool:
        """Whether the forward pass runs under bf16 autocast on ``device``."""
        return self.precision == "bf16" or (self.precision == "auto" and device.type == "cuda")

    def resolve_device(self) -> torch.device:
        if self.device == "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        if self.device == "cuda" and not torch.cuda.is_available():
            raise ValueError("device cuda asked for, but no GPU is available")
        return torch.device(self.device)


def model_inputs(model: ImageCLIP, pairs: PairSet, idx: np.ndarray) -> torch.Tensor:
    """Normalised network input for pairs ``idx``: (o, o') for CLIP-Motion, o' for ZSRM."""
    o, o2 = pairs.pairs(idx)
    return model.pixels(o, o2) if model.config.frames == 2 else model.pixels(o2)


@torch.no_grad()
def predict(
    model: ImageCLIP, tokens: torch.Tensor, pairs: PairSet, batch_size: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """``(N, K)`` logits and ``(N,)`` arg-max class of every pair."""
    model.eval()
    text = model.encode_text(tokens)
    out = []
    for i in range(0, len(pairs), batch_size):
        x = model_inputs(model, pairs, np.arange(i, min(i + batch_size, len(pairs))))
        out.append((model.temperature * model.encode_image(x) @ text.T).float().cpu())
    logits = torch.cat(out).numpy() if out else np.zeros((0, tokens.shape[0]), dtype=np.float32)
    return logits, logits.argmax(1)


def evaluate_split(
    model: ImageCLIP, tokens: torch.Tensor, pairs: PairSet, task: TaskSpec, kind: str, batch_size: int = 256
) -> dict[str, Any]:
    y = targets(task, pairs.labels, kind)
    logits, pred = predict(model, tokens, pairs, batch_size)
    out = scores(y, pred, class_names(task, kind))
    out["loss"] = float(F.cross_entropy(torch.from_numpy(logits), torch.from_numpy(y)).item()) if len(y) else math.nan
    return out


def _sample(y: np.ndarray, classes: int, count: int, balanced: bool, gen: torch.Generator) -> np.ndarray:
    if not balanced:
        reps = -(-count // len(y))
        return torch.cat([torch.randperm(len(y), generator=gen) for _ in range(reps)])[:count].numpy()
    counts = np.bincount(y, minlength=classes).astype(np.float64)
    w = 1.0 / counts[y]
    return torch.multinomial(torch.from_numpy(w), count, replacement=True, generator=gen).numpy()


def _resume_path(out: Path) -> Path:
    return out.with_name(out.name + RESUME_SUFFIX)


def _same_setup(saved: ModelCard, card: ModelCard, where: Path) -> None:
    pairs = [
        ("kind", saved.kind, card.kind),
        ("task", saved.task_name, card.task_name),
        ("model config", saved.model, card.model),
        ("render config", saved.render, card.render),
        ("class texts", saved.texts, card.texts),
    ]
    for what, a, b in pairs:
        if a != b:
            raise ValueError(f"{where}: cannot resume: the checkpoint's {what} is {a}, this run's is {b}")


def _check_pairs(task: TaskSpec, train: PairSet, val: PairSet, config: FinetuneConfig) -> None:
    if bool(train.reverse.any()) != config.reversed_pairs:
        raise ValueError(
            "the config says reversed_pairs=True but the training pairs hold none: read them with "
            "read_split(..., reversed_pairs=True)" if config.reversed_pairs else
            "the training pairs hold reversed pairs but the config says reversed_pairs=False"
        )  # fmt: skip
    if val.reverse.any():
        raise ValueError("the held-out pairs must be forward pairs (o, o'), as the reward sees them")
    if train.task != task.name or val.task != task.name:
        raise ValueError(f"pairs of task {train.task!r}/{val.task!r}, but fine-tuning for {task.name!r}")
    if train.render != val.render:
        raise ValueError(f"train and val frames differ in render config: {train.render} vs {val.render}")


class _Start(NamedTuple):
    """Where a fine-tuning run starts: a fresh model card, or a resume state and its card."""

    card: ModelCard
    pretrained: PretrainedSource
    state: dict[str, Any] | None
    saved: ModelCard | None


def _start(
    task: TaskSpec, model_cfg: ModelConfig, render: RenderConfig, config: FinetuneConfig, out: Path, resume: bool
) -> _Start:
    resume_file = _resume_path(out)
    state: dict[str, Any] | None = None
    saved: ModelCard | None = None
    if resume:
        if not resume_file.is_file():
            raise FileNotFoundError(f"--resume: no resume state {resume_file} (was {out} written by finetune?)")
        state = torch.load(resume_file, map_location="cpu", weights_only=True)
        saved = ModelCard.from_json(state["card"], str(resume_file))
        pretrained = saved.pretrained
    else:
        pretrained = resolve_pretrained(config.pretrained, config.arch)
    card = ModelCard.new(task, config.kind, model_cfg, render, pretrained)
    if saved is not None:
        _same_setup(saved, card, resume_file)
    return _Start(card, pretrained, state, saved)


def _optimizer(
    model: ImageCLIP, config: FinetuneConfig, lr: float, total: int
) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LambdaLR]:
    """AdamW with linear warm-up, then a cosine decay to 0 over ``total`` steps."""
    if config.freeze_token_embedding:
        model.clip.token_embedding.requires_grad_(False)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=config.weight_decay)

    def schedule(step: int) -> float:
        if step < config.warmup_steps:
            return (step + 1) / config.warmup_steps
        t = (step - config.warmup_steps) / max(1, total - config.warmup_steps)
        return 0.5 * (1 + math.cos(math.pi * min(1.0, t)))

    return opt, torch.optim.lr_scheduler.LambdaLR(opt, schedule)


def train_step(
    model: ImageCLIP, x: torch.Tensor, y: torch.Tensor, tokens: torch.Tensor, opt: torch.optim.Optimizer, amp: bool
) -> tuple[float, torch.Tensor]:
    """One contrastive step: cross-entropy of the ``(B, K)`` image-text logits against the class
    indices ``y``; returns the loss and the logits."""
    with torch.autocast(device_type=x.device.type, dtype=torch.bfloat16, enabled=amp):
        logits = model(x, tokens)  # (B, K)
        loss = F.cross_entropy(logits.float(), y)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return float(loss.item()), logits


def _train_epoch(
    model: ImageCLIP,
    train: PairSet,
    y_train: np.ndarray,
    order: np.ndarray,
    tokens: torch.Tensor,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LambdaLR,
    steps: int,
    batch_size: int,
    amp: bool,
    bar_desc: str | None,
) -> tuple[list[float], int, int]:
    """One epoch of updates over the batches of ``order``: ``(losses, correct, seen)``."""
    model.train()
    device = tokens.device
    losses, correct, seen = [], 0, 0
    bar = tqdm(range(steps), desc=bar_desc, disable=bar_desc is None, leave=False, dynamic_ncols=True)
    for step in bar:
        idx = order[step * batch_size : (step + 1) * batch_size]
        x = model_inputs(model, train, idx)
        y = torch.from_numpy(y_train[idx]).to(device)
        loss, logits = train_step(model, x, y, tokens, opt, amp)
        sched.step()
        losses.append(loss)
        correct += int((logits.argmax(1) == y).sum())
        seen += len(idx)
        if step % 10 == 0:
            bar.set_postfix(loss=f"{np.mean(losses[-50:]):.3f}", acc=f"{correct / seen:.3f}")
    return losses, correct, seen


def _load_resume_state(
    state: dict[str, Any],
    saved: ModelCard,
    model: ImageCLIP,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LambdaLR,
) -> tuple[list[dict[str, Any]], int]:
    """Load a resume state into the model, optimiser and schedule: ``(history, epochs done)``."""
    model.load_state_dict(state["model"])
    opt.load_state_dict(state["optimizer"])
    sched.load_state_dict(state["scheduler"])
    return list(saved.training.get("history", [])), int(state["epoch"])


def _setup_lines(train: PairSet, val: PairSet, names: tuple[str, ...], y_train: np.ndarray, device: str, lr: float,
                 steps: int, config: FinetuneConfig) -> tuple[str, str]:  # fmt: skip
    """What the run trains on and how, in two log lines."""
    counts = dict(zip(names, np.bincount(y_train, minlength=len(names)).tolist(), strict=True))
    return (
        f"train: {len(train)} pairs ({int(train.reverse.sum())} of them reversed) from "
        f"{len(np.unique(train.episodes))} episodes, val: {len(val)} pairs from "
        f"{len(np.unique(val.episodes))} held-out episodes; classes {counts}",
        f"device {device}, lr {lr:g}, {steps} steps/epoch of "
        f"{config.batch_size}, {'class-balanced' if config.balanced else 'uniform'} sampling",
    )


def _save_resume_state(
    path: Path,
    model: ImageCLIP,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LambdaLR,
    epochs_done: int,
    card: ModelCard,
) -> None:
    state = {
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "optimizer": opt.state_dict(),
        "scheduler": sched.state_dict(),
        "epoch": epochs_done,
        "card": card.to_json(),
    }
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def finetune(
    task: TaskSpec,
    train: PairSet,
    val: PairSet,
    out: str | Path,
    config: FinetuneConfig,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
    data_meta: dict[str, Any] | None = None,
) -> ImageClassifier:
    """Fine-tune on ``train``, evaluate on ``val`` each epoch, write ``out`` after each epoch."""
    out = Path(out)
    _check_pairs(task, train, val, config)
    torch.set_num_threads(config.threads)
    device = config.resolve_device()
    names = class_names(task, config.kind)
    k = len(names)
    y_train = targets(task, train.labels, config.kind)
    if len(np.unique(y_train)) < 2:
        raise ValueError(f"the training pairs contain only class(es) {np.unique(y_train).tolist()}; need at least 2")
    model_cfg = ModelConfig(config.arch, config.image_size, config.frames)
    card, pretrained, state, saved = _start(task, model_cfg, train.render, config, out, resume)
    log(
        f"image model: {model_cfg.arch} @ {model_cfg.image_size} px, {model_cfg.frames} frame(s), "
        f"{'resumed from ' + str(_resume_path(out)) + '; initial ' if state else ''}{pretrained.describe()}"
    )
    torch.manual_seed(config.seed)
    initial = pretrained if state is None else PretrainedSource("none")  # a resumed run loads its own weights
    model = ImageCLIP.build(model_cfg, train.render, initial).to(device)
    tokens = tokenizer(model_cfg.arch)(list(card.texts)).to(device)  # (K, L)
    lr = config.learning_rate(pretrained)
    per_epoch = config.pairs_per_epoch or len(train)
    steps_per_epoch = -(-per_epoch // config.batch_size)
    opt, sched = _optimizer(model, config, lr, steps_per_epoch * config.epochs)
    history: list[dict[str, Any]] = []
    start_epoch = 0  # epochs done
    if state is not None and saved is not None:
        history, start_epoch = _load_resume_state(state, saved, model, opt, sched)
        if start_epoch >= config.epochs:
            log(f"already trained {start_epoch} of {config.epochs} epochs; nothing to do")
    amp = config.autocast(device)
    if amp:
        warn_if_bf16_is_slow("FinetuneConfig.precision='bf16' (finetune --precision bf16)", device)
    for line in _setup_lines(train, val, names, y_train, f"{device}{' (bf16 autocast)' if amp else ''}", lr,
                             steps_per_epoch, config):  # fmt: skip
        log(line)
    for epoch in range(start_epoch, config.epochs):
        gen = torch.Generator().manual_seed(epoch_seed(config.seed, epoch))
        order, t0 = _sample(y_train, k, per_epoch, config.balanced, gen), time.perf_counter()
        losses, correct, seen = _train_epoch(model, train, y_train, order, tokens, opt, sched, steps_per_epoch,
                                             config.batch_size, amp, f"epoch {epoch + 1}/{config.epochs}" if progress
                                             else None)  # fmt: skip
        train_s = time.perf_counter() - t0
        ev = evaluate_split(model, tokens, val, task, config.kind, config.eval_batch_size)
        row = _epoch_row(epoch + 1, losses, correct, seen, ev, train_s, time.perf_counter() - t0, model)
        history.append(row)
        log(_epoch_message(row, config.epochs))
        card = card.replace_training(_training_record(config, lr, epoch + 1, train, val, data_meta, history))
        save_model(out, model, card)
        _save_resume_state(_resume_path(out), model, opt, sched, epoch + 1, card)
    if saved is not None and start_epoch >= config.epochs:
        card = saved
    return ImageClassifier(model.eval(), card, task)


def _epoch_row(
    epochs_done: int,
    losses: list[float],
    correct: int,
    seen: int,
    ev: dict[str, Any],
    train_s: float,
    seconds: float,
    model: ImageCLIP,
) -> dict[str, Any]:
    """One epoch of the training history: training loss and accuracy, the validation scores, speed."""
    return {
        "epoch": epochs_done,
        "train_loss": float(np.mean(losses)),
        "train_accuracy": correct / seen,
        "val_loss": ev["loss"],
        "val_accuracy": ev["accuracy"],
        "val_macro_f1": ev["macro_f1"],
        "val_majority_rate": ev["majority_rate"],
        "train_pairs_per_s": seen / train_s,
        "seconds": seconds,
        "temperature": float(model.temperature.item()),
    }


def _epoch_message(row: dict[str, Any], epochs: int) -> str:
    return (
        f"epoch {row['epoch']}/{epochs}: train loss {row['train_loss']:.4f} acc {row['train_accuracy']:.3f} | "
        f"val loss {row['val_loss']:.4f} acc {row['val_accuracy']:.3f} macro-F1 {row['val_macro_f1']:.3f} "
        f"(majority {row['val_majority_rate']:.3f}) | {row['train_pairs_per_s']:.0f} pairs/s, "
        f"{row['seconds']:.0f} s"
    )


def _training_record(
    config: FinetuneConfig,
    lr: float,
    epochs_done: int,
    train: PairSet,
    val: PairSet,
    data_meta: dict[str, Any] | None,
    history: list[dict[str, Any]],
) -> dict[str, Any]:
    """The model card's ``training`` section: how the model was trained, epoch by epoch."""
    return {
        "config": asdict(config),
        "lr": lr,
        "epochs_done": epochs_done,
        "train_pairs": len(train),
        "val_pairs": len(val),
        "train_episodes": int(len(np.unique(train.episodes))),
        "val_episodes": int(len(np.unique(val.episodes))),
        "data": data_meta or {},
        "history": history,
    }
