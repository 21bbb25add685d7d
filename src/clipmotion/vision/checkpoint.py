"""Image-model checkpoints: safetensors weights plus a JSON model card, written atomically.

A checkpoint ``CKPT`` (any name; ``.safetensors`` suggested) is one safetensors file whose
header metadata holds the model card (key ``"clipmotion"``): format version, kind
(``motion`` or ``zsrm``), the task (name, spec source and text, class texts), the model
config, the render config of the training frames, the pretrained source and the training
config and history. Loading never unpickles anything. Training state for ``--resume``
(optimizer, epoch, RNG) lives next to it in ``CKPT.resume.pt``, read with
``torch.load(weights_only=True)``.

Both are written to a temporary file in the same folder and renamed over the target, so
a crash mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file

from clipmotion.envs import RenderConfig
from clipmotion.files import atomic_write
from clipmotion.tasks import TaskSpec, known_tasks, load_task
from clipmotion.vision.model import ImageCLIP, ModelConfig, PretrainedSource, ensure_eval, quiet_open_clip, tokenizer
from clipmotion.vision.texts import class_names, class_texts, targets

FORMAT = "clipmotion-vision/1"
META_KEY = "clipmotion"


def spec_text(task: TaskSpec) -> str:
    """The task's spec file as text, for a model card ("" where the spec is not a file)."""
    try:
        return Path(task.source).read_text()
    except OSError:
        return ""


@dataclass(frozen=True)
class ModelCard:
    """Everything needed to rebuild and check a trained image model."""

    kind: str
    task_name: str
    task_source: str
    texts: tuple[str, ...]
    model: ModelConfig
    render: RenderConfig
    pretrained: PretrainedSource
    spec_text: str = ""
    """The task's TOML at training time (empty when the source was not a readable file)."""
    training: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def new(
        cls, task: TaskSpec, kind: str, model: ModelConfig, render: RenderConfig, pretrained: PretrainedSource
    ) -> ModelCard:
        texts = class_texts(task, kind)
        return cls(kind, task.name, str(task.source), texts, model, render, pretrained, spec_text(task))

    def to_json(self) -> str:
        return json.dumps(
            {
                "format": FORMAT,
                "kind": self.kind,
                "task": {"name": self.task_name, "source": self.task_source, "spec_toml": self.spec_text},
                "texts": list(self.texts),
                "model": self.model.to_dict(),
                "render": {"size": self.render.size, "camera": self.render.camera},
                "pretrained": self.pretrained.to_dict(),
                "training": self.training,
            }
        )

    @classmethod
    def from_json(cls, text: str, where: str) -> ModelCard:
        try:
            d = json.loads(text)
            if d.get("format") != FORMAT:
                raise ValueError(f"format {d.get('format')!r}, expected {FORMAT!r}")
            return cls(
                kind=d["kind"],
                task_name=d["task"]["name"],
                task_source=d["task"]["source"],
                spec_text=d["task"].get("spec_toml", ""),
                texts=tuple(d["texts"]),
                model=ModelConfig(**d["model"]),
                render=RenderConfig(**d["render"]),
                pretrained=PretrainedSource(**d["pretrained"]),
                training=d.get("training", {}),
            )
        except (KeyError, TypeError, ValueError, json.JSONDecodeError) as e:
            raise ValueError(f"{where}: bad clipmotion model card: {e}") from None

    def replace_training(self, training: dict[str, Any]) -> ModelCard:
        return ModelCard(**{**self.__dict__, "training": training})


def _state_dict(model: ImageCLIP) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu").contiguous() for k, v in model.state_dict().items()}


def save_model(path: str | Path, model: ImageCLIP, card: ModelCard) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: save_file(_state_dict(model), str(tmp), metadata={META_KEY: card.to_json()}))


def read_card(path: str | Path) -> ModelCard:
    """The model card of a checkpoint, without loading its weights."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image-model checkpoint not found: {path}")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
    except (SafetensorError, OSError) as e:
        raise ValueError(f"{path}: not a clipmotion image-model checkpoint (safetensors): {e}") from None
    if META_KEY not in meta:
        raise ValueError(f"{path}: a safetensors file without a clipmotion model card")
    return ModelCard.from_json(meta[META_KEY], str(path))


SCORE_PRECISIONS = ("fp32", "bf16")
"""Precisions :meth:`ImageClassifier.similarities` scores in."""


class ImageClassifier:
    """A trained image model with its task and tokenised class texts, ready to label frames."""

    def __init__(self, model: ImageCLIP, card: ModelCard, task: TaskSpec) -> None:
        self.model = model
        self.card = card
        self.task = task
        self.names = class_names(task, card.kind)
        self.tokens = tokenizer(card.model.arch)(list(card.texts))  # (K, L)

    @property
    def kind(self) -> str:
        return self.card.kind

    @property
    def device(self) -> torch.device:
        return self.model.mean.device

    def targets(self, state_labels: np.ndarray) -> np.ndarray:
        return targets(self.task, state_labels, self.kind)

    @torch.no_grad()
    def text_features(self, precision: str = "fp32") -> torch.Tensor:
        """``(K, E)`` unit-length embeddings of the class texts, as :meth:`similarities` computes them."""
        if precision not in SCORE_PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(SCORE_PRECISIONS)}, got {precision!r}")
        ensure_eval(self.model)
        bf16 = precision == "bf16"
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=bf16):
            text = self.model.encode_text(self.tokens.to(self.device))  # (K, E), unit length
        if bf16:  # the towers normalised in bf16: renormalise in fp32 (fp32 needs nothing more)
            text = F.normalize(text.float(), dim=-1)
        return text

    @torch.no_grad()
    def similarities(
        self, *frames: np.ndarray, batch_size: int = 256, precision: str = "fp32", text: torch.Tensor | None = None
    ) -> np.ndarray:
        """``(B, K)`` cosine similarities of the frames (B, H, W, 3 uint8 each) to the class texts.

        ``precision="bf16"``: the image and text towers under bf16 autocast (convolutions and
        matmuls on the CPU's bf16 matrix units); the similarities come back as fp32. ``text``:
        :meth:`text_features` computed before with the same weights and precision (a caller that
        scores one pair at a time keeps them instead of encoding the texts at every call).
        """
        if text is None:
            text = self.text_features(precision)
        ensure_eval(self.model)
        bf16 = precision == "bf16"
        autocast = torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=bf16)
        out = []
        n = len(frames[0])
        for i in range(0, n, batch_size):
            x = self.model.pixels(*(f[i : i + batch_size] for f in frames))
            with autocast:
                image = self.model.encode_image(x)
            if bf16:
                image = F.normalize(image.float(), dim=-1)
            out.append((image @ text.T).float().cpu())
        if not out:
            return np.zeros((0, len(self.names)), dtype=np.float32)
        return torch.cat(out).numpy()

    def predict(self, *frames: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """``(B,)`` int64 arg-max class per frame (pair)."""
        return self.similarities(*frames, batch_size=batch_size).argmax(axis=1).astype(np.int64)


def check_card(
    card: ModelCard, path: Path, task: TaskSpec | None = None, kind: str | None = None, arch: str | None = None
) -> TaskSpec:
    """The task the checkpoint belongs to, after checking it against what the caller expects."""
    if kind is not None and card.kind != kind:
        raise ValueError(f"{path}: a {card.kind!r} image model, but a {kind!r} model was asked for")
    if arch is not None and card.model.arch != ModelConfig(arch=arch, image_size=card.model.image_size).arch:
        raise ValueError(f"{path}: trained with config {card.model.arch!r}, not {arch!r}")
    if task is not None and task.name != card.task_name:
        raise ValueError(f"{path}: trained for task {card.task_name!r}, not {task.name!r}")
    if task is None:
        task = load_task(card.task_name if card.task_name in known_tasks() else card.task_source)
    if card.kind == "potential":  # one output per stage, no class texts (clipmotion.vision.potential)
        if kind is None:
            raise ValueError(f"{path}: an image potential (kind 'potential'), not a motion or ZSRM classifier")
        return task
    texts = class_texts(task, card.kind)
    if texts != card.texts:
        raise ValueError(
            f"{path}: the class texts of task {task.name} changed since training "
            f"(checkpoint: {list(card.texts)}, spec now: {list(texts)}); retrain the model"
        )
    return task


def load_model(
    path: str | Path,
    task: TaskSpec | None = None,
    kind: str | None = None,
    arch: str | None = None,
    device: str | torch.device = "cpu",
) -> ImageClassifier:
    """Load a checkpoint, checking that it belongs to ``task`` / ``kind`` / ``arch`` when given."""
    path = Path(path)
    card = read_card(path)
    task = check_card(card, path, task, kind, arch)
    with quiet_open_clip():  # its "initialized randomly" warning: the weights come next
        model = ImageCLIP.build(card.model, card.render, PretrainedSource("none"))
    state = load_file(str(path))
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as e:
        raise ValueError(f"{path}: weights do not fit config {card.model}: {e}") from None
    return ImageClassifier(model.to(device).eval(), card, task)
