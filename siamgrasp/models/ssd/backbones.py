"""Feature extractors: each returns the list of feature maps the SSD heads run on.

- `SmallBackbone`: a plain conv/BN/ReLU stack for CPUs; maps at strides 8, 16, 32, ...
- `VGG16Backbone`: SSD300's VGG16 (Liu et al. 2016): conv4_3 (38x38, L2-normalised),
  fc6/fc7 as a dilated conv (19x19), and four extra layers (10, 5, 3, 1). Built from scratch
  with random weights: nothing is downloaded at run time.
"""

import torch
from torch import nn

from siamgrasp.models.ssd.config import SSDConfig


def _conv_bn_relu(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class SmallBackbone(nn.Module):
    """Stride-8 stem, then one stride-2 stage per further feature map.

    Channels: width -> 2w -> 4w for the stem (first map has 4w channels), 5w for later maps.
    """

    def __init__(self, width: int, n_maps: int) -> None:
        super().__init__()
        w = width
        self.stem = nn.Sequential(
            _conv_bn_relu(3, w, stride=2),
            _conv_bn_relu(w, 2 * w, stride=2),
            _conv_bn_relu(2 * w, 2 * w),
            _conv_bn_relu(2 * w, 4 * w, stride=2),
            _conv_bn_relu(4 * w, 4 * w),
        )
        self.out_channels = [4 * w] + [5 * w] * (n_maps - 1)
        self.stages = nn.ModuleList(
            nn.Sequential(
                _conv_bn_relu(self.out_channels[k], self.out_channels[k + 1], stride=2),
                _conv_bn_relu(self.out_channels[k + 1], self.out_channels[k + 1]),
            )
            for k in range(n_maps - 1)
        )

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        features = [self.stem(x)]
        for stage in self.stages:
            features.append(stage(features[-1]))
        return features


# VGG16 configuration "D" up to conv5_3; "M" = 2x2 max pool, "C" = the same with ceil_mode
# (SSD300's pool3, which turns 75 into 38).
_VGG16_LAYERS: tuple[int | str, ...] = (
    64, 64, "M", 128, 128, "M", 256, 256, 256, "C", 512, 512, 512, "M", 512, 512, 512,
)  # fmt: skip


class _L2Norm(nn.Module):
    """Channel-wise L2 normalisation with a learned per-channel scale (SSD's conv4_3 norm)."""

    def __init__(self, channels: int, scale: float = 20.0) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.full((channels,), scale))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.normalize(x, dim=1) * self.weight[None, :, None, None]


def _vgg_layers() -> nn.Sequential:
    layers: list[nn.Module] = []
    c_in = 3
    for item in _VGG16_LAYERS:
        if item in ("M", "C"):
            layers.append(nn.MaxPool2d(2, 2, ceil_mode=item == "C"))
        else:
            layers += [nn.Conv2d(c_in, int(item), 3, padding=1), nn.ReLU(inplace=True)]
            c_in = int(item)
    return nn.Sequential(*layers)


def _extra(c_in: int, c_mid: int, c_out: int, stride: int, padding: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_mid, 1),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_mid, c_out, 3, stride=stride, padding=padding),
        nn.ReLU(inplace=True),
    )


class VGG16Backbone(nn.Module):
    """SSD300's feature extractor: maps of 38, 19, 10, 5, 3, 1 cells at a 300x300 input."""

    out_channels = (512, 1024, 512, 256, 256, 256)

    def __init__(self) -> None:
        super().__init__()
        vgg = _vgg_layers()
        split = _index_after_conv4_3(vgg)
        self.to_conv4_3 = vgg[:split]
        self.conv4_3_norm = _L2Norm(512)
        self.to_fc7 = nn.Sequential(
            *vgg[split:],
            nn.MaxPool2d(3, stride=1, padding=1),  # pool5
            nn.Conv2d(512, 1024, 3, padding=6, dilation=6),  # fc6
            nn.ReLU(inplace=True),
            nn.Conv2d(1024, 1024, 1),  # fc7
            nn.ReLU(inplace=True),
        )
        self.extras = nn.ModuleList(
            [
                _extra(1024, 256, 512, stride=2, padding=1),  # 19 -> 10
                _extra(512, 128, 256, stride=2, padding=1),  # 10 -> 5
                _extra(256, 128, 256, stride=1, padding=0),  # 5 -> 3
                _extra(256, 128, 256, stride=1, padding=0),  # 3 -> 1
            ]
        )

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        conv4_3 = self.to_conv4_3(x)
        features = [self.conv4_3_norm(conv4_3), self.to_fc7(conv4_3)]
        for extra in self.extras:
            features.append(extra(features[-1]))
        return features


def _index_after_conv4_3(vgg: nn.Sequential) -> int:
    """Index just past conv4_3's ReLU: the 10th conv of VGG16 (before pool4)."""
    convs_seen = 0
    for index, layer in enumerate(vgg):
        if isinstance(layer, nn.Conv2d):
            convs_seen += 1
        if convs_seen == 10 and isinstance(layer, nn.ReLU):
            return index + 1
    raise AssertionError("VGG16 layer list lacks conv4_3")


def build_backbone(cfg: SSDConfig) -> SmallBackbone | VGG16Backbone:
    """The backbone named by `cfg.arch.backbone`; `.out_channels` lists each map's channels."""
    if cfg.arch.backbone == "vgg16":
        return VGG16Backbone()
    return SmallBackbone(cfg.arch.width, len(cfg.arch.feature_map_sizes))
