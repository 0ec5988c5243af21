"""Training the SN (Algorithm 1) and scoring camera-2 images with it (Eq. 6).

- `pretrain`: pairs of pre-samples labelled by their optimum / sub-optimum flags
  (same flag -> y = 0, different -> y = 1); Algorithm 1, line 1. It also sets the net's
  input centring from the pre-samples (kept through every later update).
- `train_on_trials`: pairs drawn among pre-samples and successful trials, y from the
  pixel-difference teaching signal (Section III-D; pre-sample pairs keep their flags);
  Algorithm 1, lines 2 and 14-16. The network is updated, never re-initialised (III-C).
- `score_images`: S and D of Eq. 6 against the optimum pre-samples, batched.
- `pretrain_from_inits` / `unless_collapsed`: both phases guarded against a collapse
  of the feature space (`collapsed`): another initialisation, or the update refused.

Both trainers use Adam (Section IV-C), a fresh optimiser per call (its moments are not part of
a checkpoint), in `cfg.train_precision` (bf16 autocasts the forward pass only), and draw every
pair and augmentation from generators seeded by `seed`: on the CPU with the same torch thread
count, precision, inputs and seed give bit-identical weights.
A NaN or infinite loss (or weights) raises `TrainingDiverged`; nothing is written to disk
here, and a net that raised must be discarded by the caller.
"""

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch

from siamgrasp.errors import ConfigError, DatasetError, TrainingDiverged
from siamgrasp.models.contrastive import contrastive_loss
from siamgrasp.models.device import resolve_precision
from siamgrasp.models.grasp_score import DEFAULT_SCORING, ScoreConfig, grasp_scores
from siamgrasp.models.optim import adam
from siamgrasp.models.siamese import SiameseConfig, SiameseNet, augment, to_input
from siamgrasp.models.teaching import TeachingSignal

# (first indices (B,), second indices (B,), y (B,) float32) for one optimiser step.
PairBatch = tuple[np.ndarray, np.ndarray, np.ndarray]

# Below this spread of the pre-samples in feature space (standard deviation, the largest over
# the dimensions) they all sit at one point: Eq. 6 then gives every trial S = 1 (the baseline's
# loss) and Eq. 5's push, -2D, is 0 there, so no later update leaves it.
COLLAPSED_SPREAD = 1e-3


def pretrain(
    net: SiameseNet,
    presample_images: np.ndarray,
    presample_optimal_flags: np.ndarray,
    cfg: SiameseConfig,
    seed: int,
) -> list[dict[str, float]]:
    """Pre-train on pre-sample pairs: y = 1 iff the two pre-samples' flags differ.

    presample_images: (P, H, W, 3) uint8 camera-2 images; presample_optimal_flags: (P,)
    bools. Runs `cfg.pretrain_steps` steps of `cfg.batch_pairs` pairs; returns one dict per
    step: {"step", "loss", "L_pos", "L_neg", "frac_different"}.
    """
    flags = _check_presamples(presample_images, presample_optimal_flags)
    rng = np.random.default_rng(seed)
    n = len(flags)

    def draw(_step: int) -> PairBatch:
        first, second = _distinct_pairs(rng, np.arange(n), n, cfg.batch_pairs)
        return first, second, (flags[first] != flags[second]).astype(np.float32)

    inputs = to_input(presample_images, cfg.input_size)
    net.set_input_mean(inputs.to(_device(net)))
    return _fit(net, inputs, draw, cfg.pretrain_steps, cfg, seed)


def train_on_trials(
    net: SiameseNet,
    presample_images: np.ndarray,
    presample_optimal_flags: np.ndarray,
    trial_side_images: np.ndarray,
    teaching: TeachingSignal,
    cfg: SiameseConfig,
    seed: int,
) -> list[dict[str, float]]:
    """Online update on pairs among pre-samples and successful trials (Algorithm 1).

    trial_side_images: (T, H, W, 3) uint8 camera-2 images of successful trials (failures
    are excluded by the caller, Section III-C), the same H, W as the pre-samples. A share
    `cfg.optimum_anchor_fraction` of each batch pairs an optimum pre-sample with any image;
    the rest are uniform over all images. y: pre-sample/pre-sample pairs keep their flags,
    any pair with a trial takes `teaching.is_different` on the raw images. Runs
    `cfg.train_steps` steps; returns per-step dicts as `pretrain`.
    """
    flags = _check_presamples(presample_images, presample_optimal_flags)
    trials = _check_images(trial_side_images, "trial_side_images")
    if trials.shape[1:] != presample_images.shape[1:]:
        raise DatasetError(
            f"trial images {trials.shape[1:]} and pre-samples {presample_images.shape[1:]} "
            "differ in size; the pixel-difference signal needs equal sizes"
        )
    raw = np.concatenate([presample_images, trials])  # (P + T, H, W, 3)
    label = _PairLabeller(raw, flags, teaching)
    rng = np.random.default_rng(seed)
    optimum = np.flatnonzero(flags)
    n_anchor = round(cfg.batch_pairs * cfg.optimum_anchor_fraction)

    def draw(_step: int) -> PairBatch:
        a1, a2 = _distinct_pairs(rng, optimum, len(raw), n_anchor)
        u1, u2 = _distinct_pairs(rng, np.arange(len(raw)), len(raw), cfg.batch_pairs - n_anchor)
        first, second = np.concatenate([a1, u1]), np.concatenate([a2, u2])
        return first, second, label(first, second)

    inputs = to_input(raw, cfg.input_size)
    return _fit(net, inputs, draw, cfg.train_steps, cfg, seed)


def collapsed(net: SiameseNet, presample_images: np.ndarray, cfg: SiameseConfig) -> bool:
    """Whether the SN maps every pre-sample to one point (`COLLAPSED_SPREAD`)."""
    spread = embed_images(net, presample_images, cfg).std(axis=0)
    return float(spread.max()) < COLLAPSED_SPREAD


def pretrain_from_inits(
    presample_images: np.ndarray,
    presample_optimal_flags: np.ndarray,
    cfg: SiameseConfig,
    init_seeds: Sequence[int],
    seed: int,
    device: str = "cpu",
) -> tuple[SiameseNet, int]:
    """`pretrain` from each initialisation in turn until one does not collapse.

    Returns `(net, tried)`: the first net that kept the pre-samples apart (the last one if
    none did: the caller sees it with `collapsed`) and how many initialisations it took.
    Nets are initialised on the CPU, then moved: the same start on every device.
    """
    if not init_seeds:
        raise ConfigError("pretrain_from_inits needs at least one initialisation seed")
    for tried, init_seed in enumerate(init_seeds, start=1):  # noqa: B007 (returned)
        net = SiameseNet(cfg, seed=init_seed).to(device)
        net.train()
        pretrain(net, presample_images, presample_optimal_flags, cfg, seed)
        if not collapsed(net, presample_images, cfg):
            break
    return net, tried


def unless_collapsed(
    net: SiameseNet,
    presample_images: np.ndarray,
    cfg: SiameseConfig,
    update: Callable[[], list[dict[str, float]]],
) -> tuple[list[dict[str, float]], bool]:
    """Run `update` (a training call on `net`, e.g. `train_on_trials`), refused when it
    collapses the feature space: `(its history, kept)`; when not kept, `net` holds its
    weights from before the update."""
    before = {name: value.clone() for name, value in net.state_dict().items()}
    history = update()
    if collapsed(net, presample_images, cfg):
        net.load_state_dict(before)
        return history, False
    return history, True


@torch.no_grad()
def embed_images(net: SiameseNet, images: np.ndarray, cfg: SiameseConfig) -> np.ndarray:
    """SN embeddings of (N, H, W, 3) uint8 images -> (N, embedding_dim) float64, batched."""
    images = _check_images(images, "images")
    net.eval()
    chunks = [np.zeros((0, cfg.embedding_dim))]
    for start in range(0, len(images), cfg.score_batch_size):
        batch = to_input(images[start : start + cfg.score_batch_size], cfg.input_size)
        chunks.append(net.embed(batch.to(_device(net))).double().cpu().numpy())
    return np.concatenate(chunks)


def score_images(
    net: SiameseNet,
    images: np.ndarray,
    optimum_images: np.ndarray,
    cfg: SiameseConfig,
    scoring: ScoreConfig = DEFAULT_SCORING,
    optimum_groups: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6 for each image: `(S, D)`, both (N,) float64, against the optimum pre-samples.

    images: (N, H, W, 3) uint8; optimum_images: (M, H, W, 3) uint8, M >= 1; optimum_groups:
    (M,) the groups Eq. 6 measures against (`ScoreConfig.groups`), D then to the nearest
    group's centre (`grasp_scores`). S uses `scoring.norm`; with "minmax" the scored set is
    `images`.
    """
    if len(optimum_images) == 0:
        raise DatasetError("score_images needs at least one optimum pre-sample")
    optimum = embed_images(net, optimum_images, cfg)
    embeddings = embed_images(net, images, cfg)
    return grasp_scores(embeddings, optimum, scoring.norm, cfg.margin, optimum_groups)


def _fit(
    net: SiameseNet,
    inputs: torch.Tensor,
    draw: Callable[[int], PairBatch],
    steps: int,
    cfg: SiameseConfig,
    seed: int,
) -> list[dict[str, float]]:
    """The optimisation loop shared by both phases: Adam on Eq. 3-5."""
    optimiser = adam(net.parameters(), lr=cfg.lr)
    # Batches and augmentation are drawn on the CPU from one generator, then moved: the same
    # draws on every device.
    generator = torch.Generator().manual_seed(seed)
    device = _device(net)
    bf16 = resolve_precision(cfg.train_precision, device.type) == "bf16"
    centre = net.input_mean.cpu() if cfg.centre_inputs else None  # augmented around it
    net.train()
    history: list[dict[str, float]] = []
    for step in range(steps):
        first, second, y = draw(step)
        x1 = augment(inputs[first], cfg, generator, centre).to(device)  # (B, 3, S, S)
        x2 = augment(inputs[second], cfg, generator, centre).to(device)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
            f1, f2 = net(x1, x2)  # (B, E) each
        y_t = torch.from_numpy(y).to(device)
        total, terms = contrastive_loss(f1.float(), f2.float(), y_t, cfg.margin)  # in fp32
        if not math.isfinite(terms["loss"]):
            raise TrainingDiverged(f"SN loss became {terms['loss']} at step {step}")
        optimiser.zero_grad(set_to_none=True)
        total.backward()
        optimiser.step()
        history.append({"step": step, **terms, "frac_different": float(y.mean())})
    _check_finite_weights(net, steps)
    net.eval()
    return history


def _device(net: SiameseNet) -> torch.device:
    return next(net.parameters()).device


class _PairLabeller:
    """y for index pairs into [pre-samples; trials], caching each pair's pixel count."""

    def __init__(self, raw: np.ndarray, flags: np.ndarray, teaching: TeachingSignal) -> None:
        self.raw, self.flags, self.teaching = raw, flags, teaching
        self.n_pre = len(flags)
        self.cache: dict[tuple[int, int], float] = {}

    def __call__(self, first: np.ndarray, second: np.ndarray) -> np.ndarray:
        return np.asarray([self.one(int(i), int(j)) for i, j in zip(first, second, strict=True)])

    def one(self, i: int, j: int) -> np.float32:
        if i < self.n_pre and j < self.n_pre:
            return np.float32(self.flags[i] != self.flags[j])
        key = (min(i, j), max(i, j))
        if key not in self.cache:
            self.cache[key] = float(self.teaching.is_different(self.raw[i], self.raw[j]))
        return np.float32(self.cache[key])


def _distinct_pairs(
    rng: np.random.Generator, first_pool: np.ndarray, n_total: int, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """`count` pairs: first from `first_pool`, second uniform over range(n_total), never equal."""
    first = rng.choice(first_pool, size=count)
    # Draw from n_total - 1 values and skip over `first`: uniform over the others.
    second = rng.integers(0, n_total - 1, size=count)
    second = second + (second >= first)
    return first.astype(np.int64), second.astype(np.int64)


def _check_presamples(images: np.ndarray, flags: np.ndarray) -> np.ndarray:
    images = _check_images(images, "presample_images")
    flags = np.asarray(flags, dtype=bool)
    if flags.shape != (len(images),):
        raise DatasetError(f"need one optimal flag per pre-sample: {flags.shape} vs {len(images)}")
    if flags.sum() < 2 or (~flags).sum() < 1:
        raise DatasetError(
            "SN training needs at least 2 optimum and 1 sub-optimum pre-sample, got "
            f"{int(flags.sum())} and {int((~flags).sum())}"
        )
    return flags


def _check_images(images: np.ndarray, name: str) -> np.ndarray:
    if not isinstance(images, np.ndarray) or images.dtype != np.uint8 or images.ndim != 4:
        raise DatasetError(f"{name} must be a (N, H, W, 3) uint8 array")
    if images.shape[-1] != 3:
        raise DatasetError(f"{name} must be (N, H, W, 3), got shape {images.shape}")
    return images


def _check_finite_weights(net: SiameseNet, steps: int) -> None:
    for name, param in net.named_parameters():
        if not bool(torch.isfinite(param).all()):
            raise TrainingDiverged(f"SN weight '{name}' became non-finite within {steps} steps")
