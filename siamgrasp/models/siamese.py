"""The Siamese network of Table I, its config, and its one input preprocessing function.

Architecture (Table I; all convs kernel 5, stride 1, padding 1):
    input (N, 3, S, S) -> conv 20 -> ReLU -> maxpool 2 -> conv 50 -> ReLU -> maxpool 2
    (run as conv -> maxpool -> ReLU: max and ReLU commute, so the values and gradients are
    bit-identical, and the ReLU touches a quarter of the elements)
    -> fc 500 -> ReLU -> fc 10 -> ReLU -> fc 2 -> tanh  (entries in [-1, 1], Section III-B)
The input is centred on the pre-samples' mean image first (`SiameseConfig.centre_inputs`).
The two "networks" of the Siamese pair are one module applied to both inputs (shared weights).
"""

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from siamgrasp.config_checks import (
    as_recorded,
    in_range,
    non_negative,
    omit_if,
    one_of,
    positive,
    require,
    with_omitted,
)
from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.models.checkpoint import check_state_dict_shapes, load_checkpoint, save_checkpoint
from siamgrasp.models.device import PRECISIONS, REFERENCE_PRECISION, Precision, resolve_precision
from siamgrasp.models.teaching import (
    DEFAULT_PIXEL_THRESHOLD,
    DEFAULT_TEACHING_RULE,
    TEACHING_RULES,
    TeachingRule,
    TeachingSignal,
)

# The smallest input whose feature map survives conv-pool-conv-pool with k5, p1.
MIN_INPUT_SIZE = 16
_MOVED_FIELDS = ("norm",)  # now ScoreConfig.norm


@dataclass(frozen=True)
class SiameseConfig:
    """Everything that defines an SN and how it is trained. Saved with every checkpoint."""

    # Side of the square network input (pixels). The paper's 300 px gives fc 500 ~133M
    # weights (seconds a step on 2 CPU cores); 32 px keeps the droop cue (a 17 cm cylinder
    # is ~18 px long) and 64 px ranks no better (bench_sn_resolution.py, bench_siamese.py).
    input_size: int = 32
    conv_channels: tuple[int, int] = (20, 50)  # Table I: conv@20chs - conv@50chs
    kernel_size: int = 5  # Table I footnote
    stride: int = 1  # Table I footnote
    padding: int = 1  # Table I footnote
    fc_dims: tuple[int, int] = (500, 10)  # Table I: full@500 - full@10
    embedding_dim: int = 2  # Table I: full@2, the feature space of Eq. 3-6
    margin: float = 1.0  # Eq. 5, Section IV-C
    lr: float = 1e-3  # Adam step size (Section IV-C names Adam, not its rate; Adam's default)
    batch_pairs: int = 32  # image pairs per optimiser step
    # Steps on pre-sample pairs before any trial (Algorithm 1, line 1); with the wide
    # sub-optimal pre-samples (PresampleConfig) more gained nothing (bench_siamese.py).
    pretrain_steps: int = 100
    # Steps per online update on pre-samples + trials (per scene). The ordering of trials far
    # from the optimum comes from trial-trial pairs (Eq. 5 only pushes "different" pairs to
    # D^2 = margin), which needs more steps than pre-training (bench_siamese.py).
    train_steps: int = 200
    # Share of each online batch whose first image is an optimum pre-sample: S is measured
    # from that group, so pairs against it always get at least this share of the signal. The
    # rest are uniform pairs, mostly trial-trial, which carry the ordering; 0.25 keeps both
    # the ordering and the separation of condition (1) (bench_siamese.py).
    optimum_anchor_fraction: float = 0.25
    pixel_threshold: int = DEFAULT_PIXEL_THRESHOLD  # Section III-D per-pixel threshold (0-255)
    # y's test where camera 2 stacks several pictures (models/teaching.py): one count over the
    # image, as for the paper's one camera, or one per picture. Records before it lack it.
    teaching_rule: TeachingRule = field(
        default=DEFAULT_TEACHING_RULE, metadata=omit_if(DEFAULT_TEACHING_RULE)
    )
    # Augmentation (Section IV-C augments; kept mild, seeded, training only).
    augment: bool = True  # apply the three below to training inputs
    aug_shift_px: int = 2  # random translation, up to this many input pixels each way
    aug_brightness: float = 0.1  # multiply by a factor drawn from [1 - b, 1 + b]
    aug_noise_std: float = 0.01  # additive Gaussian noise on [0, 1] inputs
    score_batch_size: int = 256  # images per forward pass when scoring (memory only)
    # Training arithmetic (models/device.py). fp32 by default, the reference arithmetic.
    # "auto" / "bf16" stay choices (faster). Uncentred, both collapsed the embedding at alike
    # rates (benchmarks/investigations/bench_sn_collapse.py): the cure is `centre_inputs`, not the
    # arithmetic. Scoring stays fp32. Resolved before training (`resolved`) and recorded so;
    # fp32 is left out of records (earlier keys stay).
    train_precision: Precision = field(
        default=REFERENCE_PRECISION, metadata=omit_if(REFERENCE_PRECISION)
    )
    # Subtract the pre-samples' mean image (at the input size, set in pre-training) from every
    # input, and augment the deviation from it (`augment`). The paper is silent on
    # preprocessing. Uncentred, a freshly initialised net maps every image to nearly one
    # point, and Eq. 5's push (-2D) vanishes there: for small objects (pen, scissors, whose
    # images differ in few pixels) pre-training often falls into that point for good, S is
    # then 1 for every trial and the method is the baseline. Centred, the camera's fixed
    # background cancels and only the hand and object remain
    # (benchmarks/investigations/bench_sn_collapse.py). Records before it lack the field:
    # read as False.
    centre_inputs: bool = field(default=True, metadata=omit_if(False))

    def __post_init__(self) -> None:
        owner = "SiameseConfig"
        for name in ("input_size", "kernel_size", "stride", "embedding_dim", "batch_pairs"):
            _positive_int(owner, name, getattr(self, name))
        for name in ("padding", "pretrain_steps", "train_steps", "aug_shift_px"):
            _non_negative_int(owner, name, getattr(self, name))
        _positive_int(owner, "score_batch_size", self.score_batch_size)
        for name in ("conv_channels", "fc_dims"):
            value = getattr(self, name)
            require(
                isinstance(value, tuple) and len(value) == 2,
                f"{owner}.{name} must be a tuple of 2 ints, got {value!r}",
            )
            for item in value:
                _positive_int(owner, name, item)
        require(
            self.input_size >= MIN_INPUT_SIZE,
            f"{owner}.input_size must be >= {MIN_INPUT_SIZE}, got {self.input_size}",
        )
        require(
            feature_side(self) >= 1,
            f"{owner}: input_size {self.input_size} leaves no feature map after the convs",
        )
        positive(owner, "margin", self.margin)
        positive(owner, "lr", self.lr)
        in_range(owner, "optimum_anchor_fraction", self.optimum_anchor_fraction, 0.0, 1.0)
        _non_negative_int(owner, "pixel_threshold", self.pixel_threshold)
        in_range(owner, "pixel_threshold", self.pixel_threshold, 0, 254)
        one_of(owner, "teaching_rule", self.teaching_rule, TEACHING_RULES)
        require(isinstance(self.augment, bool), f"{owner}.augment must be a bool")
        require(isinstance(self.centre_inputs, bool), f"{owner}.centre_inputs must be a bool")
        in_range(owner, "aug_brightness", self.aug_brightness, 0.0, 0.5)
        non_negative(owner, "aug_noise_std", self.aug_noise_std)
        one_of(owner, "train_precision", self.train_precision, PRECISIONS)

    def resolved(self, device: str) -> "SiameseConfig":
        """This config with the precision `device` trains in named ("auto" resolved)."""
        return replace(self, train_precision=resolve_precision(self.train_precision, device))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict as records hold it (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in as_recorded(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SiameseConfig":
        """Rebuild from `to_dict`'s output; unknown or ill-typed fields raise ConfigError."""
        if not isinstance(data, dict):
            raise ConfigError(f"SiameseConfig must be a JSON object, got {type(data).__name__}")
        # Checkpoints written before Eq. 6's norm moved to ScoreConfig carry it: not the SN's.
        data = {k: v for k, v in data.items() if k not in _MOVED_FIELDS}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        require(not unknown, f"SiameseConfig has unknown fields {unknown}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**with_omitted(cls, values))


def feature_side(cfg: SiameseConfig) -> int:
    """Side of the conv-2 feature map after the second pool, for an S x S input."""
    side = cfg.input_size
    for _ in range(2):
        side = (side + 2 * cfg.padding - cfg.kernel_size) // cfg.stride + 1  # conv
        side //= 2  # maxpool 2
    return side


class SiameseNet(nn.Module):
    """The SN of Table I. `embed` maps images to points of [-1, 1]^embedding_dim.

    Weights are initialised from `torch.Generator().manual_seed(seed)` (PyTorch's default
    scheme), never from the global RNG, so the same config and seed give the same net.
    """

    def __init__(self, cfg: SiameseConfig, seed: int = 0) -> None:
        super().__init__()
        self.cfg = cfg
        c1, c2 = cfg.conv_channels
        k, s, p = cfg.kernel_size, cfg.stride, cfg.padding
        self.features = nn.Sequential(  # pool before ReLU: see the module docstring
            nn.Conv2d(3, c1, k, s, p),
            nn.MaxPool2d(2),
            nn.ReLU(),
            nn.Conv2d(c1, c2, k, s, p),
            nn.MaxPool2d(2),
            nn.ReLU(),
        )
        h1, h2 = cfg.fc_dims
        self.head = nn.Sequential(
            nn.Linear(c2 * feature_side(cfg) ** 2, h1),
            nn.ReLU(),
            nn.Linear(h1, h2),
            nn.ReLU(),
            nn.Linear(h2, cfg.embedding_dim),
            nn.Tanh(),  # Section III-B: entries in [-1, 1]
        )
        init_weights(self, torch.Generator().manual_seed(seed))
        # Zero (no centring) until `set_input_mean`; saved with the weights when centring.
        side = cfg.input_size
        self.register_buffer(
            "input_mean", torch.zeros(1, 3, side, side), persistent=cfg.centre_inputs
        )
        # NHWC convs: oneDNN runs the 5x5 convs over 3 and 20 channels faster than in NCHW
        # (docs/method.md, "Where a paper-size run's time goes"); the network is the same.
        self.to(memory_format=torch.channels_last)

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 3, S, S) float in [0, 1] -> (N, embedding_dim) in [-1, 1]."""
        side = self.cfg.input_size
        if x.ndim != 4 or tuple(x.shape[1:]) != (3, side, side):
            raise DatasetError(f"SN input must be (N, 3, {side}, {side}), got {tuple(x.shape)}")
        x = x - self.input_mean
        maps = self.features(x.contiguous(memory_format=torch.channels_last))
        # flatten in (C, H, W) order, as the fc weights expect whatever the memory layout
        return self.head(maps.contiguous().flatten(1))  # (N, C2*F*F) -> (N, E)

    @torch.no_grad()
    def set_input_mean(self, inputs: torch.Tensor) -> None:
        """Centre on the mean of (N, 3, S, S) inputs (the pre-samples), if the config says so."""
        if self.cfg.centre_inputs:
            self.input_mean.copy_(inputs.mean(dim=0, keepdim=True))

    def forward(self, x1: torch.Tensor, x2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both branches (shared weights): (N, 3, S, S) x 2 -> (f1, f2), each (N, E)."""
        both = self.embed(torch.cat([x1, x2], dim=0))  # one pass: (2N, E)
        return both[: x1.shape[0]], both[x1.shape[0] :]


def init_weights(net: nn.Module, generator: torch.Generator) -> None:
    """PyTorch's default Conv/Linear init, drawn from `generator` (in module order)."""
    for module in net.modules():
        if isinstance(module, nn.Conv2d | nn.Linear):
            nn.init.kaiming_uniform_(module.weight, a=math.sqrt(5), generator=generator)
            fan_in = module.weight[0].numel()
            bound = 1.0 / math.sqrt(fan_in)
            nn.init.uniform_(module.bias, -bound, bound, generator=generator)


def to_input(images: np.ndarray, input_size: int) -> torch.Tensor:
    """Camera-2 images -> SN input: (N, H, W, 3) uint8 -> (N, 3, S, S) float32 in [0, 1].

    Resized with cv2.INTER_AREA (pixel averaging: no aliasing when shrinking 300 -> 64).
    The only place images become network inputs.
    """
    if not isinstance(images, np.ndarray) or images.dtype != np.uint8:
        raise DatasetError("SN images must be a uint8 numpy array")
    if images.ndim != 4 or images.shape[-1] != 3:
        raise DatasetError(f"SN images must be (N, H, W, 3), got shape {images.shape}")
    size = (input_size, input_size)
    resized = np.empty((images.shape[0], input_size, input_size, 3), dtype=np.uint8)
    for i, image in enumerate(images):
        same = image.shape[:2] == size
        resized[i] = image if same else cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    tensor = torch.from_numpy(resized).permute(0, 3, 1, 2).contiguous()  # (N, 3, S, S)
    return tensor.to(torch.float32) / 255.0


def augment(
    x: torch.Tensor,
    cfg: SiameseConfig,
    generator: torch.Generator,
    centre: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mild training augmentation of (N, 3, S, S) inputs in [0, 1], drawn from `generator`.

    Per image: an integer shift up to `aug_shift_px` (edges replicated), a brightness factor
    in [1 - b, 1 + b], and Gaussian noise of std `aug_noise_std`; clamped back to [0, 1].
    With `centre` (the net's input centring, (1, 3, S, S)) the same draws act on the
    deviation from it, unclamped, and the centre is added back: the factor then scales the
    hand and object, not the fixed background, whose +-10 % alone would be several times a
    small object's signal and drowns it (benchmarks/investigations/bench_sn_collapse.py).
    """
    if not cfg.augment:
        return x
    if centre is not None:
        return centre + _jitter(x - centre, cfg, generator)
    return _jitter(x, cfg, generator).clamp(0.0, 1.0)


def _jitter(x: torch.Tensor, cfg: SiameseConfig, generator: torch.Generator) -> torch.Tensor:
    n = x.shape[0]
    if cfg.aug_shift_px > 0:
        x = _random_shift(x, cfg.aug_shift_px, generator)
    factor = 1.0 + cfg.aug_brightness * (2.0 * torch.rand(n, 1, 1, 1, generator=generator) - 1.0)
    noise = cfg.aug_noise_std * torch.randn(x.shape, generator=generator)
    return x * factor + noise


def _random_shift(x: torch.Tensor, max_shift: int, generator: torch.Generator) -> torch.Tensor:
    n, _, side, _ = x.shape
    padded = nn.functional.pad(x, (max_shift,) * 4, mode="replicate")  # (N, 3, S+2m, S+2m)
    offsets = torch.randint(0, 2 * max_shift + 1, (n, 2), generator=generator)
    rows = [
        padded[i, :, dy : dy + side, dx : dx + side] for i, (dy, dx) in enumerate(offsets.tolist())
    ]
    return torch.stack(rows)


def _positive_int(owner: str, name: str, value: Any) -> None:
    require(
        isinstance(value, int) and not isinstance(value, bool) and value > 0,
        f"{owner}.{name} must be a positive int, got {value!r}",
    )


def _non_negative_int(owner: str, name: str, value: Any) -> None:
    require(
        isinstance(value, int) and not isinstance(value, bool) and value >= 0,
        f"{owner}.{name} must be an int >= 0, got {value!r}",
    )


# --- Checkpoints ------------------------------------------------------------------------------

SIAMESE_MODEL_TAG = "siamese"


def save_siamese(
    directory: str | Path,
    net: SiameseNet,
    cfg: SiameseConfig,
    teaching: TeachingSignal,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write the SN's weights, config and calibrated teaching signal (plus `extra`)."""
    if net.cfg != cfg:
        raise ConfigError("save_siamese: the net was built from a different SiameseConfig")
    payload = dict(extra or {})
    payload.update({"model": SIAMESE_MODEL_TAG, "teaching": teaching.to_dict()})
    return save_checkpoint(directory, net.state_dict(), cfg.to_dict(), payload)


def load_siamese(
    directory: str | Path, device: str = "cpu"
) -> tuple[SiameseNet, SiameseConfig, TeachingSignal]:
    """Read a checkpoint of `save_siamese`: `(net in eval mode on device, cfg, teaching)`.

    Raises `DatasetError` (one line) when files are missing or malformed, the checkpoint is
    not an SN's, or the weights do not fit the stored config.
    """
    state_dict, config, extra = load_checkpoint(directory)
    if extra.get("model") != SIAMESE_MODEL_TAG:
        raise DatasetError(f"{directory}: not an SN checkpoint (model={extra.get('model')!r})")
    try:
        cfg = SiameseConfig.from_dict(config)
        teaching = TeachingSignal.from_dict(extra.get("teaching"))
    except (ConfigError, TypeError) as exc:
        raise DatasetError(f"{directory}: bad SN checkpoint config: {exc}") from None
    net = SiameseNet(cfg)
    check_state_dict_shapes(net.state_dict(), state_dict, str(directory))
    net.load_state_dict(state_dict, strict=True)
    return net.to(device).eval(), cfg, teaching
