"""Configuration of the SSD grasp detector (Section III-A, Table I) and its training.

`SSDConfig` has four parts, one per concern: `arch` (what fixes the weights: backbone, input
size, default boxes), `loss` (Eq. 1-2 and SSD's matching), `post` (post-processing:
threshold, NMS, candidate order) and `train` (optimiser, batch, precision, augmentation).
Only `arch` must match between training and inference; the rest may change.

Two backbones are settings of one `SSDArchitecture`: `"vgg16"` is the paper's SSD300 (VGG16
at 300x300, GPU territory: ~24M parameters), `"small"` a CPU-trainable network (~1.9M
parameters at 128x128). `SSDConfig.ssd300()` returns the paper's configuration with SSD300's
default boxes; `SSDConfig()` the small one. Fields left None take their backbone's default
(`_DEFAULTS`) in `__post_init__`.

A checkpoint stores the config flat (`to_dict`: the fields of the four parts in order), as
it did before the split, so checkpoints and their content hashes are unchanged.
"""

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from siamgrasp.config_checks import (
    OMIT_IF_DEFAULT,
    as_recorded,
    in_range,
    non_negative,
    one_of,
    positive,
    require,
)
from siamgrasp.models.device import PRECISIONS, Precision

Backbone = Literal["small", "vgg16"]
LrSchedule = Literal["constant", "cosine"]
NmsKind = Literal["envelope", "rotated"]
RankKey = Literal["s", "conf"]
BACKBONES = get_args(Backbone)
LR_SCHEDULES = get_args(LrSchedule)
NMS_KINDS, RANK_KEYS = get_args(NmsKind), get_args(RankKey)
# Per-backbone defaults of the fields left None. Small: maps of 16, 8, 4, 2 cells at 128 px,
# smallest boxes 0.1 * 128 = 13 px (a grasp box at 300 px is ~20-60 px). vgg16: SSD300's own
# default boxes (Liu et al. 2016) at 300 px.
_DEFAULTS: dict[str, dict[str, Any]] = {
    "small": {
        "input_size": 128,
        "anchor_scales": (0.1, 0.2, 0.38, 0.6, 0.85),
        "aspect_ratios": ((2.0,), (2.0, 3.0), (2.0, 3.0), (2.0,)),
    },
    "vgg16": {
        "input_size": 300,
        "anchor_scales": (0.07, 0.15, 0.33, 0.51, 0.69, 0.87, 1.05),
        "aspect_ratios": ((2.0,), (2.0, 3.0), (2.0, 3.0), (2.0, 3.0), (2.0,), (2.0,)),
    },
}


@dataclass(frozen=True)
class AugmentConfig:
    """Seeded augmentation that keeps grasp boxes and angles consistent (Section IV-C)."""

    enabled: bool = True  # augment training images at all
    hflip_prob: float = 0.5  # probability of a horizontal flip (theta -> pi - theta)
    vflip_prob: float = 0.5  # probability of a vertical flip (theta -> -theta)
    rot90: bool = True  # rotate by a uniformly drawn multiple of 90 deg (square images only)
    max_rotation_deg: float = 10.0  # extra rotation drawn uniformly in [-max, max] deg
    brightness: float = 0.1  # additive brightness shift, uniform in +-brightness * 255
    contrast: float = 0.1  # contrast gain, uniform in [1 - contrast, 1 + contrast]
    channel_gain: float = 0.05  # independent per-channel gain, uniform in [1 - g, 1 + g]

    def __post_init__(self) -> None:
        owner = "AugmentConfig"
        in_range(owner, "hflip_prob", self.hflip_prob, 0.0, 1.0)
        in_range(owner, "vflip_prob", self.vflip_prob, 0.0, 1.0)
        in_range(owner, "max_rotation_deg", self.max_rotation_deg, 0.0, 45.0)
        in_range(owner, "brightness", self.brightness, 0.0, 1.0)
        in_range(owner, "contrast", self.contrast, 0.0, 1.0)
        in_range(owner, "channel_gain", self.channel_gain, 0.0, 1.0)


@dataclass(frozen=True)
class SSDArchitecture:
    """What fixes the weights' shapes and their meaning: the backbone and the default boxes.

    Default boxes: feature map k has side `feature_map_sizes[k]` (fixed by the backbone and
    `input_size`), boxes of scale `anchor_scales[k]` (fraction of the input side) with aspect
    ratios 1, every r in `aspect_ratios[k]` and 1/r, plus one square box of scale
    sqrt(s_k * s_{k+1}) (SSD, Liu et al. 2016, Sec. 2.2). Hence len(anchor_scales) is one more
    than the number of feature maps.
    """

    backbone: Backbone = "small"  # "small" (CPU, default) or "vgg16" (the paper's SSD300, Table I)
    input_size: int | None = None  # square input side (px); None: 128 small, 300 vgg16 (SSD300)
    width: int = 32  # small backbone: channels of its first stage (x2, x4, x5 later); vgg16 ignores
    anchor_scales: tuple[float, ...] | None = None  # s_k per map (+1 for s'_k); None: _DEFAULTS
    aspect_ratios: tuple[tuple[float, ...], ...] | None = None  # per map; None: _DEFAULTS
    variances: tuple[float, float] = (0.1, 0.2)  # SSD box-coder variances (centre, size)

    def __post_init__(self) -> None:
        owner = "SSDArchitecture"
        one_of(owner, "backbone", self.backbone, BACKBONES)
        for name, default in _DEFAULTS[self.backbone].items():
            if getattr(self, name) is None:  # resolve the backbone's default (frozen: setattr)
                object.__setattr__(self, name, default)
        if self.backbone == "vgg16":
            require(self.input_size == 300, f"{owner}.input_size must be 300 for vgg16 (SSD300)")
        else:
            require(
                isinstance(self.input_size, int) and self.input_size >= 32,
                f"{owner}.input_size must be an int >= 32, got {self.input_size!r}",
            )
        positive(owner, "width", self.width)
        require(isinstance(self.width, int), f"{owner}.width must be an int")
        n_maps = len(self.feature_map_sizes)
        require(
            len(self.aspect_ratios) == n_maps,
            f"{owner}.aspect_ratios needs {n_maps} entries (one per feature map), "
            f"got {len(self.aspect_ratios)}",
        )
        require(
            len(self.anchor_scales) == n_maps + 1,
            f"{owner}.anchor_scales needs {n_maps + 1} entries, got {len(self.anchor_scales)}",
        )
        for scale in self.anchor_scales:
            in_range(owner, "anchor_scales[i]", scale, 1e-3, 2.0)
        for ratios in self.aspect_ratios:
            for ratio in ratios:
                positive(owner, "aspect_ratios[i][j]", ratio)
        for variance in self.variances:
            positive(owner, "variances[i]", variance)

    @property
    def feature_map_sizes(self) -> tuple[int, ...]:
        """Side of each feature map the heads run on, as the backbone produces it."""
        if self.backbone == "vgg16":
            return (38, 19, 10, 5, 3, 1)  # SSD300: conv4_3, fc7, then four extra layers
        # Small backbone: three stride-2 3x3 convs (pad 1: n -> ceil(n/2)) reach stride 8, then
        # one more halving per extra map.
        sizes = []
        side = self.input_size
        for _ in range(3):
            side = -(-side // 2)
        for _ in range(len(self.aspect_ratios)):
            sizes.append(side)
            side = -(-side // 2)
        return tuple(sizes)


@dataclass(frozen=True)
class SSDLossConfig:
    """SSD's matching and hard-negative mining, and the feedback terms of Eq. 1-2."""

    match_iou: float = 0.5  # anchor is positive when IoU(envelope of the grasp box) >= this
    neg_pos_ratio: int = 3  # SSD hard-negative mining: negatives kept per positive
    potential_alpha: bool = True  # Eq. 2: alpha_k for the top K-1 negatives; False: alpha_k = 1
    use_score_weight: bool = True  # Eq. 1: S weights the positive terms; False: S = 1 (baseline)
    theta_loss_weight: float = 1.0  # weight of the angle term inside L_pos (not in the paper)
    s_loss_weight: float = 1.0  # weight of the s-head regression term L_s (not in the paper)

    def __post_init__(self) -> None:
        owner = "SSDLossConfig"
        in_range(owner, "match_iou", self.match_iou, 0.0, 1.0)
        require(
            isinstance(self.neg_pos_ratio, int) and self.neg_pos_ratio >= 1,
            f"{owner}.neg_pos_ratio must be an int >= 1, got {self.neg_pos_ratio!r}",
        )
        non_negative(owner, "theta_loss_weight", self.theta_loss_weight)
        non_negative(owner, "s_loss_weight", self.s_loss_weight)

    @property
    def baseline(self) -> bool:
        """True when Eq. 1-2 reduce to the plain SSD loss (alpha_k = 1 and S = 1)."""
        return not self.potential_alpha and not self.use_score_weight


@dataclass(frozen=True)
class SSDPostprocessConfig:
    """From the heads' outputs to the ordered grasp candidates (`postprocess`)."""

    # Boxes need p(grasp) >= this to be candidates; 0 = Algorithm 1's own rule (the
    # max_candidates most confident boxes after NMS, whatever their p(grasp)).
    conf_threshold: float = 0.0
    pre_nms_top_n: int = 200  # highest-p(grasp) boxes passed to NMS
    nms_iou: float = 0.45  # NMS IoU threshold
    # NMS overlap of "envelope" (the rotated boxes' axis-aligned envelopes) or "rotated" (the
    # rotated boxes themselves: another angle at the same place survives as a candidate).
    nms: NmsKind = "envelope"
    # Order of the candidates: "conf" (p(grasp), which Eq. 1's S-weighted positives make the
    # optimality score) or "s" (Algorithm 1's literal rule: measured worse, docs/method.md).
    rank_by: RankKey = "conf"
    # The most confident NMS survivors that rank_by orders (None: all of them).
    candidate_pool: int | None = None
    # Candidates per image when the caller asks for no number (collect asks for N_trial).
    max_candidates: int = 5

    def __post_init__(self) -> None:
        owner = "SSDPostprocessConfig"
        one_of(owner, "rank_by", self.rank_by, RANK_KEYS)
        one_of(owner, "nms", self.nms, NMS_KINDS)
        in_range(owner, "conf_threshold", self.conf_threshold, 0.0, 1.0)
        positive(owner, "pre_nms_top_n", self.pre_nms_top_n)
        in_range(owner, "nms_iou", self.nms_iou, 0.0, 1.0)
        positive(owner, "max_candidates", self.max_candidates)
        if self.candidate_pool is not None:
            positive(owner, "candidate_pool", self.candidate_pool)


@dataclass(frozen=True)
class SSDTrainingConfig:
    """The optimiser, the batch, the arithmetic and the augmentation of SSD training."""

    # "bf16": autocast of the network's forward pass (weights, loss and Adam stay fp32), ~1.8x
    # faster where the device has bf16 units and as accurate on the ladder (docs/method.md); "fp32";
    # "auto": bf16 where the device has those units, else fp32 (models/device.py), resolved
    # before training and recorded so, since the two give other weights.
    train_precision: Precision = "auto"
    lr: float = 1e-3  # Adam learning rate (Section IV-C names Adam; the rate is not given)
    # Adam's rate over the detector's iterations: "cosine" falls by a half cosine from lr to 0
    # at `lr_horizon`; "constant" keeps lr. The paper is silent; at a constant rate the last
    # checkpoint's angle is still SGD noise (docs/method.md, "Learning rate").
    lr_schedule: LrSchedule = field(default="constant", metadata=OMIT_IF_DEFAULT)
    # The iteration (counted from the detector's first) where "cosine" reaches 0: a run sets
    # its total, n_env x iterations; None: the end of the training call.
    lr_horizon: int | None = field(default=None, metadata=OMIT_IF_DEFAULT)
    weight_decay: float = 0.0  # Adam L2 weight decay
    batch_size: int = 16  # images per training iteration
    augment: AugmentConfig = field(default_factory=AugmentConfig)  # training augmentation

    def __post_init__(self) -> None:
        owner = "SSDTrainingConfig"
        one_of(owner, "train_precision", self.train_precision, PRECISIONS)
        positive(owner, "lr", self.lr)
        one_of(owner, "lr_schedule", self.lr_schedule, LR_SCHEDULES)
        if self.lr_horizon is not None:
            require(
                isinstance(self.lr_horizon, int) and self.lr_horizon >= 1,
                f"{owner}.lr_horizon must be an int >= 1 or None, got {self.lr_horizon!r}",
            )
        non_negative(owner, "weight_decay", self.weight_decay)
        require(
            isinstance(self.batch_size, int) and self.batch_size >= 1,
            f"{owner}.batch_size must be an int >= 1, got {self.batch_size!r}",
        )


# The parts in the order their fields are stored flat in a checkpoint (`to_dict`).
_PARTS = {
    "arch": SSDArchitecture,
    "loss": SSDLossConfig,
    "post": SSDPostprocessConfig,
    "train": SSDTrainingConfig,
}


@dataclass(frozen=True)
class SSDConfig:
    """Everything that builds, trains and post-processes one SSD grasp detector."""

    arch: SSDArchitecture = field(default_factory=SSDArchitecture)  # fixes the weights
    loss: SSDLossConfig = field(default_factory=SSDLossConfig)  # Eq. 1-2 and matching
    post: SSDPostprocessConfig = field(default_factory=SSDPostprocessConfig)  # candidates
    train: SSDTrainingConfig = field(default_factory=SSDTrainingConfig)  # optimiser, batch

    @classmethod
    def of(cls, **fields: Any) -> "SSDConfig":
        """A config from field names alone (each names one part's field: `batch_size`,
        `conf_threshold`, ...); the rest keep their defaults."""
        return cls.from_dict(fields)

    def replace(self, **fields: Any) -> "SSDConfig":
        """This config with the named fields (of any part) changed."""
        return self.from_dict(self.to_dict() | fields)

    @classmethod
    def ssd300(cls, **fields: Any) -> "SSDConfig":
        """The paper's detector: SSD300 (VGG16, 300x300) with SSD300's default boxes."""
        return cls.of(backbone="vgg16", **fields)

    def same_architecture(self, other: "SSDConfig") -> bool:
        """Whether weights trained under `other` fit (and decode the same) under this config."""
        return self.arch == other.arch

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready flat dict of every part's fields (a checkpoint's layout); `from_dict`
        inverts it."""
        flat: dict[str, Any] = {}
        for name in _PARTS:
            flat.update(as_recorded(getattr(self, name)))
        return flat

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SSDConfig":
        """Rebuild a config from `to_dict` output (as read back from JSON)."""
        owners = {f.name: part for part, kind in _PARTS.items() for f in dataclasses.fields(kind)}
        unknown = sorted(set(data) - set(owners))
        require(not unknown, f"SSDConfig has no field(s) {unknown}")
        values: dict[str, dict[str, Any]] = {part: {} for part in _PARTS}
        for name, value in data.items():
            values[owners[name]][name] = _from_json(name, value)
        return cls(**{part: _PARTS[part](**v) for part, v in values.items()})


def _from_json(name: str, value: Any) -> Any:
    """A field's value as JSON gave it back, with its tuples and nested config restored."""
    if name == "augment":
        return value if isinstance(value, AugmentConfig) else AugmentConfig(**value)
    if name in ("anchor_scales", "variances") and value is not None:
        return tuple(float(v) for v in value)
    if name == "aspect_ratios" and value is not None:
        return tuple(tuple(float(r) for r in ratios) for ratios in value)
    return value
