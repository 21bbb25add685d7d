"""The one-frame image potential ψ̂: how far the next motion has got, read from one camera frame.

Why. ``motion-progress`` (:mod:`clipmotion.rewards.progress`) pays ``Φ(s', k') − Φ(s, k)`` with
``Φ(s, k) = w · (k + ψ_k(s))``: a stage term and a within-stage term ``ψ_k ∈ [0, 1]`` (the
closeness that the next motion closes: gripper to grip point for reach, object to target for
slide …). ``motion-image-progress`` (:mod:`clipmotion.vision.progress`) tracks the stage from
images but has no ``ψ`` — a camera reward has no distances — and ``results/stage-only-100k``
measured what that costs with perfect stages: motion-progress with ``ψ`` switched off
(``scale=1e-06``) ends at **0.0** on plate-slide-side where the plain one reaches 0.9 and 1.0.
The within-stage term is what teaches that task.

What. A regressor from one frame ``o`` (the camera the motion model sees) to the vector
``ψ̂(o) = (ψ̂_0(o), …, ψ̂_n(o))``, one value per stage, trained on frames whose states are known
(every dataset of ``clipmotion collect`` stores the state of each frame): the target of stage
``k`` is ``motion-progress``'s own ``ψ_k(s)``. ``ψ_k(s)`` is defined for every stage at every
state, so each frame supervises all ``n + 1`` outputs, whatever stage its episode was in. The
network is the image tower of an open_clip config with one frame (ZSRM's tower), a linear head
and a sigmoid (``ψ ∈ [0, 1]``); trained with mean squared error.

With it ``motion-image-progress`` (option ``potential=CKPT``) pays
``w · (k' + ψ̂_{k'}(o')) − w · (k + ψ̂_k(o))`` plus its goal term: a potential of (frame, stage),
so a loop of frames at one stage still sums to exactly 0 — nothing to farm, as with states. The
state labeller and the states are used only to make the training targets; a deployed reward sees
frames. Every model made here is randomly initialised unless ``--pretrained`` gives weights.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD
from safetensors.torch import load_file, save_file
from torch import nn
from tqdm import tqdm

from clipmotion.envs import RenderConfig
from clipmotion.files import atomic_write, atomic_write_json
from clipmotion.rewards import MotionLabeller, ProgressReward, StageTracker
from clipmotion.tasks import TaskSpec
from clipmotion.vision.checkpoint import META_KEY, ModelCard, check_card, read_card, spec_text
from clipmotion.vision.datasets import split_episodes
from clipmotion.vision.model import (
    ModelConfig,
    PretrainedSource,
    check_frame_shape,
    create_clip,
    ensure_eval,
    normalised_pixels,
    quiet_open_clip,
)

KIND = "potential"
"""The model card's ``kind`` of a potential checkpoint."""
TARGET_OPTIONS = ("scale", "grasp_closing", "grip_gated", "reach_open")
"""``motion-progress`` options that shape ``ψ`` and so the targets (recorded in the card)."""


class ImagePotential(nn.Module):
    """``(B, H, W, 3)`` uint8 frames → ``(B, n + 1)`` ψ̂ in [0, 1], one value per stage."""

    def __init__(self, config: ModelConfig, render: RenderConfig, stages: int, visual: nn.Module) -> None:
        super().__init__()
        if config.frames != 1:
            raise ValueError(f"an image potential reads one frame, got a model config of {config.frames} frames")
        self.config, self.render, self.stages = config, render, int(stages)
        self.visual = visual
        self.head = nn.Linear(int(visual.output_dim), self.stages)
        self.register_buffer("mean", torch.tensor(OPENAI_DATASET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(OPENAI_DATASET_STD).view(1, 3, 1, 1), persistent=False)

    @classmethod
    def build(
        cls, config: ModelConfig, render: RenderConfig, stages: int, pretrained: PretrainedSource
    ) -> ImagePotential:
        return cls(config, render, stages, create_clip(config.arch, config.image_size, pretrained).visual)

    @property
    def device(self) -> torch.device:
        return self.mean.device

    def pixels(self, frames: np.ndarray | torch.Tensor) -> torch.Tensor:
        check_frame_shape(frames, self.render)
        return normalised_pixels([frames], self.config.image_size, self.mean, self.std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised ``(B, 3, S, S)`` pixels → ``(B, n + 1)`` ψ̂."""
        return torch.sigmoid(self.head(self.visual(x)))

    @torch.no_grad()
    def predict(self, frames: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """``(B, n + 1)`` float32 ψ̂ of uint8 frames."""
        ensure_eval(self)
        out = [self(self.pixels(frames[i : i + batch_size])).float().cpu() for i in range(0, len(frames), batch_size)]
        return torch.cat(out).numpy() if out else np.zeros((0, self.stages), dtype=np.float32)


def potential_targets(task: TaskSpec, states: np.ndarray, options: dict[str, Any] | None = None) -> np.ndarray:
    """``(F, n + 1)`` float32: ``motion-progress``'s ``ψ_k(s)`` of every state at every stage ``k``."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(TARGET_OPTIONS))
    if unknown:
        raise ValueError(f"potential targets: unknown option(s) {unknown}; allowed: {', '.join(TARGET_OPTIONS)}")
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != task.obs_dim:
        raise ValueError(f"task {task.name}: states must be (F, {task.obs_dim}), got {states.shape}")
    progress = ProgressReward(task, **options)
    scene = task.scene(states)
    cols = [progress.progress(scene, np.full(len(states), k)) for k in range(task.n + 1)]
    return np.stack(cols, axis=1).astype(np.float32)


# ---------------------------------------------------------------------------- checkpoints
def card_targets(card: ModelCard) -> dict[str, Any]:
    """The ``motion-progress`` options a potential's targets were made with (its card's training config)."""
    return dict(card.training.get("config", {}).get("targets", {}))


def save_potential(path: str | Path, model: ImagePotential, card: ModelCard) -> None:
    state = {k: v.detach().to("cpu").contiguous() for k, v in model.state_dict().items()}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: save_file(state, str(tmp), metadata={META_KEY: card.to_json()}))


def load_potential(
    path: str | Path, task: TaskSpec | None = None, device: str | torch.device = "cpu"
) -> tuple[ImagePotential, ModelCard]:
    """A potential checkpoint and its card, checked against ``task`` when given."""
    path = Path(path)
    card = read_card(path)
    if card.kind != KIND:
        raise ValueError(
            f"{path}: a {card.kind!r} image model, not an image potential (train one with `clipmotion train-potential`)"
        )
    task = check_card(card, path, task, kind=KIND)
    with quiet_open_clip():  # its "initialized randomly" warning: the weights come next
        model = ImagePotential.build(card.model, card.render, task.n + 1, PretrainedSource("none"))
    try:
        model.load_state_dict(load_file(str(path)), strict=True)
    except RuntimeError as e:
        raise ValueError(f"{path}: weights do not fit config {card.model} with {task.n + 1} stages: {e}") from None
    return model.to(device).eval(), card


# ---------------------------------------------------------------------------- training
@dataclass(frozen=True)
class PotentialConfig:
    arch: str = "clipmotion-small"
    image_size: int = 64
    epochs: int = 6
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int | None = None
    targets: dict[str, Any] = field(default_factory=dict)
    """``motion-progress`` options of the targets (:data:`TARGET_OPTIONS`); the reward's defaults if empty."""
    pair_weight: float = 0.0
    """λ of the step term (0: frames only). With λ > 0 every batch is ``batch_size / 2`` pairs of
    consecutive frames ``(o, o')`` of one episode, and the loss adds
    ``λ · mean_k((Δψ̂_k − Δψ_k)² / E[Δψ_k²])`` with ``Δ = ψ(o') − ψ(o)``: the within-stage reward is
    that difference, about 25 times smaller than a frame's error (heldout ``within`` mae against
    ``mean_state``), so a frame loss alone leaves it noise; the step term asks neighbouring frames to
    be wrong by the same amount. Normalised by the step's mean square, λ = 1 weighs it like the frames."""

    def __post_init__(self) -> None:
        for key in ("epochs", "batch_size"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"potential training: {key} must be an integer >= 1, got {value!r}")
        if not (isinstance(self.lr, int | float) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"potential training: lr must be a number > 0, got {self.lr!r}")
        w = self.pair_weight
        if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w) or w < 0:
            raise ValueError(f"potential training: pair_weight must be a number >= 0, got {w!r}")
        if w > 0 and self.batch_size < 2:
            raise ValueError(f"potential training: pair_weight > 0 needs batch_size >= 2, got {self.batch_size}")
        unknown = sorted(set(self.targets) - set(TARGET_OPTIONS))
        if unknown:
            raise ValueError(f"potential targets: unknown option(s) {unknown}; allowed: {', '.join(TARGET_OPTIONS)}")


@dataclass(frozen=True)
class FrameSet:
    """Frames with their states and, per episode, the stage the state labeller tracked."""

    frames: np.ndarray
    """``(F, H, W, 3)`` uint8."""
    states: np.ndarray
    """``(F, D)`` the state of each frame."""
    stages: np.ndarray
    """``(F,)`` int: the stage at each frame (running maximum of the episode's labels, 0 first)."""
    episodes: np.ndarray
    """``(F,)`` int: the episode of each frame."""
    policies: np.ndarray
    """``(F,)`` str: the policy that collected each frame."""
    render: RenderConfig

    def __len__(self) -> int:
        return len(self.frames)

    def pairs(self) -> np.ndarray:
        """``(N,)`` rows ``t`` whose next row ``t + 1`` is the same episode's next frame."""
        return np.flatnonzero(self.episodes[:-1] == self.episodes[1:])


def read_frames(
    data_dir: str | Path, task: TaskSpec | None, split: str, val_fraction: float = 0.1, seed: int = 0
) -> FrameSet:
    """The ``split`` (``train``, ``val`` or ``all``, by episode as :func:`~clipmotion.vision.datasets.read_split`)
    of a dataset folder, frame by frame with states and stages."""
    spec, camera, split_eps = split_episodes(data_dir, task, split, val_fraction, seed)
    tracker = StageTracker(spec)
    frames, states, stages, episodes, policies = [], [], [], [], []
    for e in split_eps:
        frames.append(e.frames)
        states.append(e.observations)
        stages.append(tracker.stages(e.labels))
        episodes.append(np.full(len(e.frames), e.episode, dtype=np.int64))
        policies.append(np.full(len(e.frames), e.policy, dtype=object))
    render = RenderConfig(size=int(frames[0].shape[1]), camera=camera)
    return FrameSet(
        np.concatenate(frames),
        np.concatenate(states),
        np.concatenate(stages),
        np.concatenate(episodes),
        np.concatenate(policies).astype(str),
        render,
    )


def correlation(a: np.ndarray, b: np.ndarray) -> float | None:
    """Pearson's r of two series, ``None`` where it is undefined (fewer than two values, or one constant)."""
    return float(np.corrcoef(a, b)[0, 1]) if len(a) > 1 and a.std() > 0 and b.std() > 0 else None


def potential_metrics(
    model: ImagePotential, data: FrameSet, task: TaskSpec, targets: dict[str, Any] | None = None
) -> dict[str, Any]:
    """How well ψ̂ matches ψ on ``data``: per frame, and as the shaping reward it pays along the episodes.

    ``mae``/``r2``: over every frame and stage output; ``at_stage``: ψ̂ against ψ at the stage
    each frame's episode was in; ``shaping``: the within-episode rewards ``Φ(o', k') − Φ(o, k)``
    (``w = 1``) from ψ̂ and from ψ on the same transitions — their mean, the mean absolute
    difference and the correlation; ``within``: the same for the transitions that stay in their
    stage, whose reward is the ψ term alone.
    """
    psi = potential_targets(task, data.states, targets)
    pred = model.predict(data.frames)
    rows = np.arange(len(data))
    at, at_hat = psi[rows, data.stages], pred[rows, data.stages]
    t = data.pairs()
    phi, phi_hat = data.stages + at, data.stages + at_hat
    r, r_hat = phi[t + 1] - phi[t], phi_hat[t + 1] - phi_hat[t]
    within = data.stages[t + 1] == data.stages[t]

    def _rewards(mask: np.ndarray) -> dict[str, Any]:
        return {
            "transitions": int(mask.sum()),
            "mean_state": float(r[mask].mean()) if mask.any() else None,
            "mean_image": float(r_hat[mask].mean()) if mask.any() else None,
            "mae": float(np.abs(r_hat[mask] - r[mask]).mean()) if mask.any() else None,
            "corr": correlation(r[mask], r_hat[mask]),
        }

    ss_res, ss_tot = float(((pred - psi) ** 2).sum()), float(((psi - psi.mean(0)) ** 2).sum())
    return {
        "frames": len(data),
        "episodes": int(len(np.unique(data.episodes))),
        "mae": float(np.abs(pred - psi).mean()),
        "mae_per_stage": [float(v) for v in np.abs(pred - psi).mean(0)],
        "r2": 1.0 - ss_res / ss_tot if ss_tot > 0 else None,
        "at_stage": {"mae": float(np.abs(at_hat - at).mean()), "corr": correlation(at, at_hat)},
        "shaping": _rewards(np.ones(len(t), dtype=bool)),
        "within": _rewards(within),
    }


def gate_thresholds(model: ImagePotential, data: FrameSet, task: TaskSpec, quantile: float = 0.05) -> dict[str, Any]:
    """Where ψ̂ says each motion has really begun: per stage ``k < n``, the ``quantile`` of ψ̂_k(o')
    over the pairs where the state labeller first calls motion ``k + 1`` in each episode of ``data``.

    ``motion-image-progress``'s option ``gate`` (a list of these thresholds) moves the stage from
    ``k`` to ``k + 1`` only on a frame with ψ̂_k ≥ τ_k: a motion-model call of hook with the gripper
    nowhere near the handle does not look like any real hook's start. A stage with no such pair in
    ``data`` gets τ = 0 (no gate). Returns ``{"quantile", "thresholds", "counts"}``."""
    if not 0.0 <= quantile < 1.0:
        raise ValueError(f"gate quantile must be in [0, 1), got {quantile!r}")
    labeller = MotionLabeller(task)
    pred = model.predict(data.frames)
    firsts: list[list[float]] = [[] for _ in range(task.n)]
    for episode in np.unique(data.episodes):
        rows = np.flatnonzero(data.episodes == episode)
        if len(rows) < 2:
            continue
        labels = labeller.labels(data.states[rows[:-1]], data.states[rows[1:]])
        for k in range(task.n):
            hits = np.flatnonzero(labels == k + 1)
            if len(hits):
                firsts[k].append(float(pred[rows[hits[0] + 1], k]))
    thresholds = [float(np.quantile(v, quantile)) if v else 0.0 for v in firsts]
    return {"quantile": quantile, "thresholds": [round(t, 4) for t in thresholds], "counts": [len(v) for v in firsts]}


def potential_loss(
    pred: torch.Tensor, target: torch.Tensor, pair_weight: float = 0.0, step_scale: torch.Tensor | None = None
) -> torch.Tensor:
    """The training loss of ψ̂: the frames' mean squared error, and with ``pair_weight`` λ > 0 the
    step term of :attr:`PotentialConfig.pair_weight`; then the ``2P`` rows are ``P`` pairs, the
    first frames first (rows ``0..P-1`` are ``o``, ``P..2P-1`` their ``o'``), and ``step_scale`` is
    ``(n + 1,)`` E[Δψ_k²] (ones if not given)."""
    loss = F.mse_loss(pred, target)
    if pair_weight <= 0:
        return loss
    if len(pred) % 2:
        raise ValueError(f"a step term needs pairs: an even number of rows, got {len(pred)}")
    half = len(pred) // 2
    step_hat, step = pred[half:] - pred[:half], target[half:] - target[:half]
    scale = torch.ones(pred.shape[1]) if step_scale is None else step_scale
    return loss + pair_weight * ((step_hat - step) ** 2 / scale).mean()


def train_potential(
    task: TaskSpec,
    data_dir: str | Path,
    out: str | Path,
    config: PotentialConfig = PotentialConfig(),
    pretrained: PretrainedSource | None = None,
    heldout_dir: str | Path | None = None,
    val_fraction: float = 0.1,
    split_seed: int = 0,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Train an image potential on a dataset's training split, evaluate it on its validation split
    (and on ``heldout_dir``, another dataset of the task: e.g. agents the training set never saw),
    write the checkpoint ``out`` and ``<out stem>-metrics.json`` next to it; return the metrics."""
    out = Path(out)
    pretrained = pretrained or PretrainedSource("none")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    before = torch.get_num_threads()
    if config.threads:
        torch.set_num_threads(config.threads)
    try:
        train = read_frames(data_dir, task, "train", val_fraction, split_seed)
        val = read_frames(data_dir, task, "val", val_fraction, split_seed)
        heldout = read_frames(heldout_dir, task, "all") if heldout_dir is not None else None
        model_cfg = ModelConfig(arch=config.arch, image_size=config.image_size, frames=1)
        with quiet_open_clip():
            model = ImagePotential.build(model_cfg, train.render, task.n + 1, pretrained)
        y = torch.from_numpy(potential_targets(task, train.states, config.targets))
        pairs = train.pairs()
        if config.pair_weight > 0 and len(pairs) == 0:
            raise ValueError(f"{data_dir}: pair_weight > 0 needs episodes of at least two frames in the training split")
        step_scale = ((y[pairs + 1] - y[pairs]) ** 2).mean(0).clamp_min(1e-8) if config.pair_weight > 0 else None
        steps_per_epoch = max(1, len(train) // config.batch_size)
        total = steps_per_epoch * config.epochs
        opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 0.5 * (1 + math.cos(math.pi * min(s, total) / total)))
        history = []
        start = time.perf_counter()
        bar = tqdm(total=total, desc=f"potential {task.name}", unit="step", disable=not progress)
        for epoch in range(config.epochs):
            model.train()
            order = rng.permutation(len(pairs) if config.pair_weight > 0 else len(train))
            losses = []
            for s in range(steps_per_epoch):
                if config.pair_weight > 0:  # as many frames a step, so an epoch sees a random half of the pairs
                    half = config.batch_size // 2
                    t = pairs[np.sort(order[(s * half) % len(order) :][:half])]
                    rows = np.concatenate([t, t + 1])  # every o first, then their o'
                else:
                    rows = np.sort(order[s * config.batch_size : (s + 1) * config.batch_size])
                pred = model(model.pixels(train.frames[rows]))
                loss = potential_loss(pred, y[rows], config.pair_weight, step_scale)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                losses.append(loss.item())
                bar.update(1)
                bar.set_postfix(epoch=epoch + 1, loss=f"{np.mean(losses[-50:]):.4f}")
            val_mae = potential_metrics(model, val, task, config.targets)["mae"]
            history.append({"epoch": epoch + 1, "train_mse": float(np.mean(losses)), "val_mae": val_mae,
                            "wall_s": round(time.perf_counter() - start, 1)})  # fmt: skip
            log(f"epoch {epoch + 1}/{config.epochs}: train mse {history[-1]['train_mse']:.4f}, val mae {val_mae:.4f}")
        bar.close()
        training = {"config": asdict(config), "data": str(data_dir), "val_fraction": val_fraction,
                    "split_seed": split_seed, "frames": len(train), "history": history}  # fmt: skip
        card = ModelCard(KIND, task.name, str(task.source), (), model_cfg, train.render, pretrained,
                         spec_text(task), training)  # fmt: skip
        metrics = {"model": str(out), "pretrained": pretrained.describe(), "task": task.name,
                   "targets": config.targets, "val": potential_metrics(model, val, task, config.targets)}  # fmt: skip
        if heldout is not None:
            metrics["heldout"] = {"data": str(heldout_dir), **potential_metrics(model, heldout, task, config.targets)}
        metrics["gate"] = gate_thresholds(model, train, task)  # for motion-image-progress's option gate
        save_potential(out, model, card)
        atomic_write_json(metrics_path(out), metrics)
        return metrics
    finally:
        torch.set_num_threads(before)


def metrics_path(checkpoint: str | Path) -> Path:
    """Where :func:`train_potential` writes a checkpoint's metrics: ``<stem>-metrics.json`` next to it."""
    p = Path(checkpoint)
    return p.with_name(p.stem + "-metrics.json")


def describe_metrics(metrics: dict[str, Any]) -> str:
    """A few lines: ψ̂ against ψ on each evaluated set."""
    lines = [f"image potential {metrics['model']} ({metrics['pretrained']})"]
    for name in ("val", "heldout"):
        m = metrics.get(name)
        if m is None:
            continue
        sh, wi = m["shaping"], m["within"]
        r2 = "-" if m["r2"] is None else f"{m['r2']:.3f}"
        corr = "-" if sh["corr"] is None else f"{sh['corr']:.3f}"
        wcorr = "-" if wi["corr"] is None else f"{wi['corr']:.3f}"
        lines.append(
            f"  {name:8s} {m['frames']} frames: psi mae {m['mae']:.4f}, r2 {r2}; "
            f"at the stage mae {m['at_stage']['mae']:.4f}; "
            f"shaping per step: state {sh['mean_state']:+.4f}, image {sh['mean_image']:+.4f}, |diff| {sh['mae']:.4f}, "
            f"corr {corr} (within a stage: corr {wcorr})"
        )
    gate = metrics.get("gate")
    if gate is not None:
        thresholds = json.dumps(gate["thresholds"], separators=(",", ":"))
        lines.append(
            f"  stage gate (motion-image-progress option gate=...): {thresholds} (the {gate['quantile']} quantile "
            f"of psi-hat where motions 1..n first happen, from {gate['counts']} episodes)"
        )
    return "\n".join(lines)
