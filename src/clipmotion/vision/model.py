"""The CLIP-Motion image model: an open_clip CLIP whose ResNet sees ``m`` frames at once.

CLIP-Motion (Dang & Edelkamp) rewards a transition from two consecutive camera images
``o, o'``. They are stacked along the channel axis, ``(B, 6, H, W)``, and fed to a CLIP
ResNet whose first stem convolution was widened by *channel expansion*: the pretrained
``(C_out, 3, k, k)`` kernel is repeated ``m`` times along the input channels and scaled by
``1/m``, so at initialisation

    conv6([o, o']) = conv3(o) / m + conv3(o') / m = conv3((o + o') / m)      (m = 2)

i.e. the widened network computes the original one on the mean frame; for ``o = o'`` it
is exactly the original network on ``o`` (up to float rounding). The image embedding
``F(o, o')`` is compared by cosine similarity with the text embeddings of the task's
classes (:mod:`clipmotion.vision.texts`).

Configs (``--config``):

* ``RN50-quickgelu`` — the paper's ResNet-50 CLIP; OpenAI's weights (tag ``openai``)
  need QuickGELU. 224 px by default.
* ``small`` (``clipmotion-small``, ``model_configs/clipmotion-small.json``) — a tiny
  ResNet CLIP that fine-tunes on 2 CPU cores: stem width 16, one bottleneck per stage,
  a 128-d embedding, a 2-layer text transformer of width 128 and context 32; 64 px by
  default, 8.1 M parameters (1.4 M in the image tower). No pretrained weights exist for
  it: it is always randomly initialised unless you pass a file of your own.

``ZSRM`` (the baseline, :mod:`clipmotion.vision.reward`) uses the same class with
``frames = 1``: a standard 3-channel CLIP on the single frame ``o'``.
"""

from __future__ import annotations

import hashlib
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import open_clip
import torch
import torch.nn.functional as F
from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD
from torch import nn

from clipmotion.envs import RenderConfig

CONFIG_DIR = Path(__file__).parent / "model_configs"
open_clip.add_model_config(CONFIG_DIR)

CONFIG_ALIASES = {"small": "clipmotion-small", "RN50": "RN50-quickgelu"}
"""Short names accepted by ``--config``."""
ARCHS = ("clipmotion-small", "RN50-quickgelu")
"""The configs we support: ResNet image towers (the channel expansion needs ``visual.conv1``)."""


class PretrainedError(ValueError):
    """Pretrained weights could not be had (no network for a tag, a file that does not fit)."""


def resolve_arch(name: str) -> str:
    arch = CONFIG_ALIASES.get(name, name)
    if arch not in ARCHS:
        known = ", ".join([*CONFIG_ALIASES, *ARCHS])
        raise ValueError(f"unknown image-model config {name!r}; known: {known}")
    return arch


def default_image_size(arch: str) -> int:
    cfg = open_clip.get_model_config(resolve_arch(arch))
    return int(cfg["vision_cfg"]["image_size"])


@dataclass(frozen=True)
class ModelConfig:
    """What the network is: architecture, input size and how many frames it stacks."""

    arch: str = "clipmotion-small"
    """An open_clip config with a ResNet image tower, one of :data:`ARCHS` (or an alias)."""
    image_size: int = 64
    """Side of the square network input; frames of another size are resized to it."""
    frames: int = 2
    """Frames stacked along the channels: 2 for CLIP-Motion (o, o'), 1 for ZSRM (o')."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "arch", resolve_arch(self.arch))
        if not isinstance(self.image_size, int) or isinstance(self.image_size, bool) or self.image_size < 32:
            raise ValueError(f"image_size must be an integer >= 32 (the ResNet's stride), got {self.image_size!r}")
        if self.image_size % 32:
            raise ValueError(f"image_size must be a multiple of 32 (the ResNet's total stride), got {self.image_size}")
        if self.frames not in (1, 2):
            raise ValueError(f"frames must be 1 (ZSRM) or 2 (CLIP-Motion), got {self.frames!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PretrainedSource:
    """Where the initial CLIP weights came from; recorded in every checkpoint."""

    kind: str
    """``"tag"`` (open_clip's hub), ``"file"`` (a local state dict) or ``"none"`` (random init)."""
    value: str = ""
    """The tag, or the file's absolute path."""
    sha256: str = ""
    """Of the file, for ``kind == "file"``."""

    def __post_init__(self) -> None:
        if self.kind not in ("tag", "file", "none"):
            raise ValueError(f"pretrained kind must be tag, file or none, got {self.kind!r}")

    @property
    def random_init(self) -> bool:
        return self.kind == "none"

    def describe(self) -> str:
        if self.kind == "none":
            return "RANDOMLY INITIALISED (no pretrained weights)"
        if self.kind == "tag":
            return f"pretrained weights: open_clip tag {self.value!r}"
        return f"pretrained weights: file {self.value} (sha256 {self.sha256[:12]}…)"

    def to_dict(self) -> dict:
        return asdict(self)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resolve_pretrained(value: str | None, arch: str) -> PretrainedSource:
    """``None``/``"none"`` → random init; an existing file → file; a known tag → tag."""
    arch = resolve_arch(arch)
    if value is None or value == "" or value.lower() == "none":
        return PretrainedSource("none")
    path = Path(value).expanduser()
    if path.is_file():
        return PretrainedSource("file", str(path.resolve()), _sha256(path))
    tags = open_clip.list_pretrained_tags_by_model(arch)
    if value in tags:
        return PretrainedSource("tag", value)
    looks_like_path = os.sep in value or path.suffix in (".pt", ".pth", ".bin", ".safetensors")
    if looks_like_path:
        raise FileNotFoundError(f"pretrained weights file not found: {path}")
    raise ValueError(
        f"{value!r} is neither a file nor a pretrained tag of {arch}; "
        f"tags: {', '.join(tags) or '(none: this config has no published weights)'}, or 'none'"
    )


def expand_input_channels(conv: nn.Conv2d, m: int) -> nn.Conv2d:
    """A copy of ``conv`` taking ``m`` times its input channels (the paper's channel expansion).

    Weight ``(C_out, C_in, k, k)`` → ``(C_out, m·C_in, k, k)``: the kernel repeated ``m``
    times along the input channels and scaled by ``1/m``. Frame ``j`` of the stacked input
    meets the copy ``j``, so the output is the original conv of the frames' mean.
    """
    if m < 1:
        raise ValueError(f"channel expansion factor must be >= 1, got {m}")
    if m == 1:
        return conv
    wide = nn.Conv2d(
        conv.in_channels * m,
        conv.out_channels,
        conv.kernel_size,
        stride=conv.stride,
        padding=conv.padding,
        dilation=conv.dilation,
        groups=conv.groups,
        bias=conv.bias is not None,
        padding_mode=conv.padding_mode,
    ).to(device=conv.weight.device, dtype=conv.weight.dtype)
    with torch.no_grad():
        wide.weight.copy_(conv.weight.repeat(1, m, 1, 1) / m)  # (C_out, m*C_in, k, k)
        if conv.bias is not None:
            wide.bias.copy_(conv.bias)
    return wide


def ensure_eval(module: nn.Module) -> nn.Module:
    """``module`` in eval mode, switched only if it is not already: ``eval()`` walks every submodule
    (~120 in the ``small`` config, ~2 ms), which a reward that scores one pair per env step paid at
    every step (``BENCHMARKS.md``). ``train()`` and ``eval()`` set the whole tree, so the top
    module's flag stands for it."""
    if module.training:
        module.eval()
    return module


def create_clip(arch: str, image_size: int, pretrained: PretrainedSource) -> nn.Module:
    """The standard 3-channel open_clip model with the requested weights."""
    source = None if pretrained.kind == "none" else pretrained.value
    try:
        return open_clip.create_model(resolve_arch(arch), pretrained=source, force_image_size=image_size)
    except (RuntimeError, AssertionError, KeyError) as e:  # open_clip's errors for weights that do not fit
        if pretrained.kind == "tag" and isinstance(e, RuntimeError):
            raise PretrainedError(
                f"could not load pretrained tag {pretrained.value!r} for {arch} (no network here?): {e}. "
                "Pass a local weights file with --pretrained PATH, or --pretrained none."
            ) from e
        if pretrained.kind == "file":
            raise PretrainedError(f"pretrained file {pretrained.value} does not fit config {arch}: {e}") from e
        raise


def check_frame_shape(frames: np.ndarray | torch.Tensor, render: RenderConfig, what: str = "frames") -> None:
    """``frames`` must be ``(B, S, S, 3)`` for the render size ``S`` a model was trained on."""
    s = render.size
    shape = tuple(frames.shape)
    if len(shape) != 4 or shape[1:] != (s, s, 3):
        raise ValueError(
            f"{what} must have shape (B, {s}, {s}, 3) (uint8 RGB, the {s} px '{render.camera}' camera "
            f"the model was trained on), got {shape}"
        )


def normalised_pixels(frames: tuple | list, image_size: int, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """uint8 ``(B, H, W, 3)`` frames, stacked along the channels → ``(B, 3·m, S, S)`` float,
    resized to the network's ``S`` and normalised with CLIP's per-channel ``mean``/``std``
    (``(1, 3·m, 1, 1)`` tensors, on the model's device)."""
    parts = [torch.as_tensor(f).to(mean.device).permute(0, 3, 1, 2) for f in frames]  # (B, 3, H, W) uint8 each
    x = torch.cat(parts, dim=1).float().div_(255.0)  # (B, 3m, H, W)
    if x.shape[-1] != image_size:
        x = F.interpolate(x, size=(image_size, image_size), mode="bilinear", antialias=True, align_corners=False)
    return (x - mean) / std


class ImageCLIP(nn.Module):
    """CLIP over ``frames`` stacked camera images and the texts of a task's classes.

    ``forward(frames_tensor, tokens)`` gives ``(B, K)`` logits ``τ · cos(F(o,o'), F(t_k))``
    with CLIP's learned temperature ``τ = exp(logit_scale)`` (clamped at 100 as in CLIP).
    """

    def __init__(self, config: ModelConfig, render: RenderConfig, clip: nn.Module) -> None:
        super().__init__()
        self.config = config
        self.render = render
        visual = clip.visual
        if not hasattr(visual, "conv1") or not isinstance(visual.conv1, nn.Conv2d):
            raise ValueError(f"{config.arch}: the image tower has no ResNet stem conv1 to widen")
        visual.conv1 = expand_input_channels(visual.conv1, config.frames)
        self.clip = clip
        mean = torch.tensor(OPENAI_DATASET_MEAN * config.frames).view(1, -1, 1, 1)
        std = torch.tensor(OPENAI_DATASET_STD * config.frames).view(1, -1, 1, 1)
        self.register_buffer("mean", mean, persistent=False)
        self.register_buffer("std", std, persistent=False)

    @classmethod
    def build(cls, config: ModelConfig, render: RenderConfig, pretrained: PretrainedSource) -> ImageCLIP:
        return cls(config, render, create_clip(config.arch, config.image_size, pretrained))

    # ------------------------------------------------------------------ inputs
    def check_frames(self, frames: np.ndarray | torch.Tensor, what: str = "frames") -> None:
        check_frame_shape(frames, self.render, what)

    def pixels(self, *frames: np.ndarray | torch.Tensor) -> torch.Tensor:
        """``frames`` uint8 ``(B, H, W, 3)`` each → normalised ``(B, 3·m, S, S)`` float."""
        if len(frames) != self.config.frames:
            raise ValueError(f"this model stacks {self.config.frames} frame(s), got {len(frames)}")
        for i, f in enumerate(frames):
            self.check_frames(f, "frames" if len(frames) == 1 else ("frames", "next_frames")[i])
        return normalised_pixels(frames, self.config.image_size, self.mean, self.std)

    # ------------------------------------------------------------------ towers
    def encode_image(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, 3m, S, S)`` → unit ``(B, E)``."""
        return F.normalize(self.clip.encode_image(x), dim=-1)

    def encode_text(self, tokens: torch.Tensor) -> torch.Tensor:
        """``(K, L)`` tokens → unit ``(K, E)``."""
        return F.normalize(self.clip.encode_text(tokens), dim=-1)

    @property
    def temperature(self) -> torch.Tensor:
        return self.clip.logit_scale.exp().clamp(max=100.0)

    def forward(self, x: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        """``(B, K)`` logits: temperature times the cosine similarities."""
        return self.temperature * self.encode_image(x) @ self.encode_text(tokens).T


@contextmanager
def quiet_open_clip() -> Iterator[None]:
    """Silence open_clip's factory log (used when weights are loaded right after creation)."""
    log = logging.getLogger("open_clip.factory")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def tokenizer(arch: str):  # noqa: ANN201 (open_clip's tokenizer type varies by config)
    """open_clip's tokenizer for the config (works offline)."""
    return open_clip.get_tokenizer(resolve_arch(arch))
