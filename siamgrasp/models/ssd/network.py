"""The SSD grasp detector: backbone + loc/conf/theta/s heads; `forward` returns tensors only.

Losses live in `loss.py`, decoding and NMS in `postprocess.py`; `forward` behaves the same in
train and eval mode (apart from batch-norm statistics).
"""

from typing import NamedTuple

import cv2
import numpy as np
import torch
from torch import nn

from siamgrasp.models.ssd.anchors import anchors_per_location, default_boxes
from siamgrasp.models.ssd.backbones import build_backbone
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.heads import (
    CONF_COLUMNS,
    LOC_COLUMNS,
    S_COLUMNS,
    THETA_COLUMNS,
    PredictionHead,
)

# Input normalisation (ImageNet statistics, as SSD300's VGG16 expects).
_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)
# NHWC convs: oneDNN runs them faster, with the same float sums here (the weights after
# training are bit-identical to NCHW's; docs/method.md, "Where a paper-size run's time goes").
_LAYOUT = torch.channels_last


class SSDOutput(NamedTuple):
    """Raw per-default-box predictions for a batch of N images and A default boxes."""

    loc: torch.Tensor  # (N, A, 4) SSD offsets, see box_coder.encode_loc
    conf_logits: torch.Tensor  # (N, A, 2) logits of (background, grasp position)
    theta: torch.Tensor  # (N, A, 2) (sin 2theta, cos 2theta), unnormalised
    s_logit: torch.Tensor  # (N, A) logit of the grasp score s


class GraspSSD(nn.Module):
    """SSD over camera-1 images predicting loc, conf, theta and s per default box."""

    def __init__(self, cfg: SSDConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.backbone = build_backbone(cfg)
        channels = list(self.backbone.out_channels)
        per_cell = anchors_per_location(cfg)
        self.loc_head = PredictionHead(channels, per_cell, LOC_COLUMNS)
        self.conf_head = PredictionHead(channels, per_cell, CONF_COLUMNS)
        self.theta_head = PredictionHead(channels, per_cell, THETA_COLUMNS)
        self.s_head = PredictionHead(channels, per_cell, S_COLUMNS)
        # Constants, not weights: kept out of the state dict (persistent=False).
        self.register_buffer("anchors", default_boxes(cfg), persistent=False)
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)
        self.to(memory_format=_LAYOUT)

    def forward(self, images: torch.Tensor) -> SSDOutput:
        """images: (N, 3, S, S) float in [0, 1], S = cfg.arch.input_size -> SSDOutput."""
        side = self.cfg.arch.input_size
        if images.shape[1:] != (3, side, side):
            raise ValueError(f"expected images (N, 3, {side}, {side}), got {tuple(images.shape)}")
        features = self.backbone(
            ((images - self.mean) / self.std).contiguous(memory_format=_LAYOUT)
        )
        sizes = tuple(f.shape[-1] for f in features)
        if sizes != self.cfg.arch.feature_map_sizes:  # anchors were laid out for these sizes
            raise AssertionError(
                f"feature maps {sizes} != config {self.cfg.arch.feature_map_sizes}"
            )
        return SSDOutput(
            loc=self.loc_head(features),
            conf_logits=self.conf_head(features),
            theta=self.theta_head(features),
            s_logit=self.s_head(features).squeeze(-1),
        )


def init_weights(model: nn.Module, seed: int) -> None:
    """Re-initialise every parameter from `torch.Generator().manual_seed(seed)` (no global RNG).

    Convs: Kaiming-normal (fan-out, ReLU) with zero bias; batch norm: weight 1, bias 0;
    the L2Norm scale keeps its constructor value (SSD's 20).
    """
    # A random fill runs in memory order: draw in NCHW, the order of every recorded checkpoint.
    model.to(memory_format=torch.contiguous_format)
    generator = torch.Generator().manual_seed(seed)
    for module in model.modules():  # modules() order is fixed by construction
        if isinstance(module, nn.Conv2d):
            nn.init.kaiming_normal_(
                module.weight, mode="fan_out", nonlinearity="relu", generator=generator
            )
            if module.bias is not None:
                nn.init.zeros_(module.bias)
        elif isinstance(module, nn.BatchNorm2d):
            nn.init.ones_(module.weight)
            nn.init.zeros_(module.bias)
            module.reset_running_stats()
    # Head convs are smaller at init (std 0.01, as SSD): predictions start near zero offsets.
    for head in (model.loc_head, model.conf_head, model.theta_head, model.s_head):
        for conv in head.convs:
            nn.init.normal_(conv.weight, std=0.01, generator=generator)
    model.to(memory_format=_LAYOUT)


def build_ssd(cfg: SSDConfig, seed: int) -> GraspSSD:
    """A freshly initialised detector; the same `(cfg, seed)` gives the same weights."""
    model = GraspSSD(cfg)
    init_weights(model, seed)
    return model


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def images_to_tensor(images: list[np.ndarray] | np.ndarray, input_size: int) -> torch.Tensor:
    """uint8 images [(H, W, 3)] (RGB) -> (N, 3, S, S) float32 in [0, 1], resized to S."""
    batch = np.stack([resize_image(np.asarray(image), input_size) for image in images])
    return torch.from_numpy(batch).permute(0, 3, 1, 2).float().div_(255.0)


def resize_image(image: np.ndarray, side: int) -> np.ndarray:
    """A uint8 (H, W, 3) image resized to (side, side, 3) (unchanged if it already is)."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    if image.shape[:2] == (side, side):
        return image
    # INTER_AREA for shrinking (no aliasing), linear for enlarging.
    shrinking = image.shape[0] > side or image.shape[1] > side
    interpolation = cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR
    return cv2.resize(image, (side, side), interpolation=interpolation)
