"""The CLIP-Motion image model: 6-channel CLIP, contrastive fine-tuning, image reward, ZSRM.

Importing this package registers the reward models ``motion-image`` and ``zsrm``
(:mod:`clipmotion.vision.reward`) and ``motion-image-progress`` (:mod:`clipmotion.vision.progress`)
with :func:`clipmotion.rewards.make_reward`.

>>> import clipmotion.vision                                                   # doctest: +SKIP
>>> reward = make_reward("motion-image", task, model="drawer.safetensors")     # doctest: +SKIP
>>> reward.render_config                                                       # doctest: +SKIP
RenderConfig(size=64, camera='corner2')
"""

from clipmotion.vision.checkpoint import ImageClassifier, ModelCard, load_model, read_card, save_model
from clipmotion.vision.model import ImageCLIP, ModelConfig, PretrainedSource, expand_input_channels, resolve_pretrained
from clipmotion.vision.pairs import PairSet
from clipmotion.vision.potential import ImagePotential, load_potential, train_potential
from clipmotion.vision.progress import ImageProgressReward, ImageStageObservation
from clipmotion.vision.reward import MotionImageReward, ZSRMReward
from clipmotion.vision.texts import UNWANTED_TEXT, class_texts
from clipmotion.vision.train import FinetuneConfig, finetune

__all__ = [
    "UNWANTED_TEXT",
    "FinetuneConfig",
    "ImageCLIP",
    "ImageClassifier",
    "ImagePotential",
    "ImageProgressReward",
    "ImageStageObservation",
    "ModelCard",
    "ModelConfig",
    "MotionImageReward",
    "PairSet",
    "PretrainedSource",
    "ZSRMReward",
    "class_texts",
    "expand_input_channels",
    "finetune",
    "load_model",
    "load_potential",
    "read_card",
    "resolve_pretrained",
    "save_model",
    "train_potential",
]
