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
        heads = (self.loc_head, self.conf_head, self.theta_head, self.s_head)
        if self.training and self.cfg.arch.backbone in _FUSED_HEADS_BACKBONES:
            loc, conf, theta, s = _fused_heads(heads, features)
        else:
            loc, conf, theta, s = (head(features) for head in heads)
        return SSDOutput(loc=loc, conf_logits=conf, theta=theta, s_logit=s.squeeze(-1))


# Training runs the heads fused (`_FusedHeads`) where that gives the separate convs' outputs
# (a test): the small backbone's maps. VGG16's wider maps make oneDNN pick other forward
# kernels for the stacked filters, so its heads stay separate.
_FUSED_HEADS_BACKBONES = ("small",)
_HEAD_CONV = ((1, 1), (1, 1), (1, 1), False, (0, 0), 1)  # stride, padding, dilation, ..., groups


class _FusedHeads(torch.autograd.Function):
    """The four heads' 3x3 convs on one feature map as one conv of their stacked filters.

    Narrow convs (4-24 output channels) run far below oneDNN's rate, so the forward and the
    weights' gradient run as one conv of all the heads' channels: each output channel is
    still its own sum over the same inputs. The outputs are bit-identical to the separate
    convs; the weights' gradients are too on AVX-512 cores, while on AVX2 oneDNN blocks the
    stacked channels' reduction otherwise and a few differ in the last bits (a test).
    The input's gradient is not fused: it sums over output channels, and the heads' four
    parts are added in the order autograd adds the separate convs' (s, theta, conf, loc), so
    the input's gradient, and the backbone's with it, are the separate heads' numbers.
    """

    @staticmethod
    def forward(ctx, feature, weight, bias, splits):
        ctx.save_for_backward(feature, weight)
        ctx.splits = splits
        return torch.ops.aten.convolution(feature, weight, bias, *_HEAD_CONV)

    @staticmethod
    def backward(ctx, grad):
        feature, weight = ctx.saved_tensors
        grad = grad.contiguous(memory_format=_LAYOUT)
        _, grad_weight, grad_bias = torch.ops.aten.convolution_backward(
            grad, feature, weight, [weight.shape[0]], *_HEAD_CONV, [False, True, True]
        )
        grad_feature = None
        if ctx.needs_input_grad[0]:
            grads, weights = torch.split(grad, ctx.splits, 1), torch.split(weight, ctx.splits, 0)
            for part_grad, part_weight in reversed(list(zip(grads, weights, strict=True))):
                part = torch.ops.aten.convolution_backward(
                    part_grad.contiguous(memory_format=_LAYOUT),
                    feature,
                    part_weight.contiguous(memory_format=_LAYOUT),
                    None,
                    *_HEAD_CONV,
                    [True, False, False],
                )[0]
                grad_feature = part if grad_feature is None else grad_feature + part
        return grad_feature, grad_weight, grad_bias, None


def _fused_heads(
    heads: tuple[PredictionHead, ...], features: list[torch.Tensor]
) -> list[torch.Tensor]:
    """Each head's (N, A, columns) output, its convs run through `_FusedHeads` per map."""
    outputs: list[list[torch.Tensor]] = [[] for _ in heads]
    device = features[0].device.type
    # Under autocast the separate convs would run in its dtype: cast as it would.
    dtype = torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) else None
    for level, feature in enumerate(features):
        convs = [head.convs[level] for head in heads]
        weight = torch.cat([conv.weight for conv in convs])
        bias = torch.cat([conv.bias for conv in convs])
        if dtype is not None:
            weight, bias, feature = weight.to(dtype), bias.to(dtype), feature.to(dtype)
        splits = [conv.out_channels for conv in convs]
        with torch.autocast(device, enabled=False):
            out = _FusedHeads.apply(feature, weight.contiguous(memory_format=_LAYOUT), bias, splits)
        for columns, head, part in zip(outputs, heads, torch.split(out, splits, 1), strict=True):
            columns.append(head.flatten(part))
    return [torch.cat(columns, dim=1) for columns in outputs]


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
