"""Training the SSD on trial samples (Adam, Section IV-C), deterministic for a seed on CPU.

A sample is one successful trial: camera-1 image, the tried grasp box, its grasp score S and
the object count K. `SSDTrainer` keeps the optimiser and the random stream between calls, so
online learning (Algorithm 1: train, collect a scene, train on the grown set, ...) continues
the same run; `train_ssd` is the one-call form.
"""

import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np
import torch

from siamgrasp.errors import ConfigError, DatasetError, TrainingDiverged
from siamgrasp.models.device import resolve_precision
from siamgrasp.models.optim import adam
from siamgrasp.models.ssd.augment import augment
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.geometry import pixels_to_normalised, resize_matrix, transform_boxes
from siamgrasp.models.ssd.loss import SSDTargets, ssd_loss
from siamgrasp.models.ssd.network import GraspSSD, SSDOutput, images_to_tensor, resize_image


class GraspSample(NamedTuple):
    """One training trial (a plain tuple `(image, box, S, K)` works the same)."""

    image: np.ndarray  # camera-1 image, uint8 (H, W, 3)
    box: np.ndarray  # (5,) grasp box (cx, cy, w, h, theta) in that image's pixels
    score: float  # S of Eq. 1 in [0, 1] (1.0 for every success in the baseline)
    n_objects: int  # K: objects in the image (scene.n_objects)


class _Prepared(NamedTuple):
    image: np.ndarray  # uint8 (S, S, 3), resized to the network input
    box: np.ndarray  # (5,) in network-input pixels
    score: float
    n_objects: int


class SSDTrainer:
    """Adam on `ssd_loss`, with batches and augmentation drawn from one seeded generator.

    The model is trained in place (it may be freshly built or loaded from a checkpoint); the
    trainer lives on the model's device.
    """

    def __init__(
        self,
        model: GraspSSD,
        cfg: SSDConfig,
        seed: int,
        optimizer_state: dict[int, dict[str, torch.Tensor]] | None = None,
        iterations_done: int = 0,
    ) -> None:
        """`optimizer_state`: Adam's per-parameter state of an earlier run on these weights
        (`checkpoint.load_optimizer_state`), continued instead of a fresh Adam; the learning
        rate and decay are cfg's. `iterations_done`: the iterations these weights were
        trained for before (where the learning-rate schedule continues from)."""
        if not cfg.same_architecture(model.cfg):
            raise ConfigError("SSDTrainer: cfg describes another architecture than the model's")
        self.model = model
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.optimizer = adam(
            model.parameters(), lr=cfg.train.lr, weight_decay=cfg.train.weight_decay
        )
        if optimizer_state is not None:
            self._load_optimizer_state(optimizer_state)
        self.iteration = 0  # iterations run so far, over all calls
        self.iterations_done = iterations_done
        self.lr_horizon = cfg.train.lr_horizon  # None: set by each `train` call
        device = model.anchors.device.type
        self.bf16 = resolve_precision(cfg.train.train_precision, device) == "bf16"

    def _load_optimizer_state(self, state: dict[int, dict[str, torch.Tensor]]) -> None:
        params = [p for group in self.optimizer.param_groups for p in group["params"]]
        if sorted(state) != list(range(len(params))) or any(
            state[i]["exp_avg"].shape != p.shape for i, p in enumerate(params)
        ):
            raise DatasetError("SSD optimizer state does not fit the model's parameters")
        # Each moment in its parameter's memory layout (a checkpoint stores them contiguous):
        # the multi-tensor update is then one vectorised pass, not a strided loop per element.
        state = {
            i: {k: _in_layout_of(v, params[i]) for k, v in moments.items()}
            for i, moments in state.items()
        }
        groups = self.optimizer.state_dict()["param_groups"]
        self.optimizer.load_state_dict({"state": state, "param_groups": groups})

    def train(self, samples: Sequence[GraspSample], iterations: int) -> list[dict[str, float]]:
        """Run `iterations` steps on `samples`; returns one loss dict per step (+ "iteration").

        Raises TrainingDiverged when the loss is not finite (the weights of that step are not
        applied), DatasetError for an empty or malformed sample list.
        """
        prepared = prepare_samples(samples, self.cfg.arch.input_size)
        if self.cfg.train.lr_horizon is None:  # the schedule ends with this call
            self.lr_horizon = self.iterations_done + self.iteration + iterations
        history = []
        # Each batch is drawn (and augmented) in a second thread while the step before it
        # runs: one thread draws from self.rng in the same order as drawing each batch just
        # before its step, so the weights are the same, and cv2, numpy and torch release the
        # GIL for the work, which then uses a core the loop leaves idle part of the time.
        # (After TrainingDiverged the stream is one batch ahead; such a trainer is discarded.)
        with ThreadPoolExecutor(1, thread_name_prefix="ssd-batches") as batches:
            # never a draw past the last step: the stream continues in the next call
            upcoming = batches.submit(self.draw_batch, prepared) if iterations else None
            for i in range(iterations):
                batch = upcoming.result()
                if i + 1 < iterations:
                    upcoming = batches.submit(self.draw_batch, prepared)
                history.append(self.step(batch))
        return history

    def step(self, batch: tuple[torch.Tensor, SSDTargets]) -> dict[str, float]:
        """One Adam step on a prepared batch (images (N, 3, S, S) in [0, 1], targets)."""
        images, targets = batch
        device = self.model.anchors.device
        # Pinned batches (`draw_batch` on a GPU trainer) are copied while the host goes on.
        targets = SSDTargets(*(t.to(device, non_blocking=True) for t in targets))
        self.model.train()
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=self.bf16):
            output = self.model(images.to(device, non_blocking=True))
        output = SSDOutput(*(t.float() for t in output))  # the loss in fp32
        total, figures = ssd_loss(output, targets, self.model.anchors, self.cfg)
        if not math.isfinite(figures["loss"]):  # the figures are on the host already
            raise TrainingDiverged(
                f"SSD loss is {figures['loss']} at iteration {self.iteration + 1}; "
                "the weights were not updated"
            )
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate(self.iterations_done + self.iteration)
        self.optimizer.step()
        self.iteration += 1
        figures["iteration"] = float(self.iteration)
        return figures

    def learning_rate(self, iteration: int) -> float:
        """Adam's rate at the detector's `iteration` (0 = its first step) under cfg's schedule."""
        train = self.cfg.train
        if train.lr_schedule == "constant" or self.lr_horizon is None:
            return train.lr
        progress = min(iteration, self.lr_horizon) / self.lr_horizon
        return train.lr * 0.5 * (1.0 + math.cos(math.pi * progress))

    def draw_batch(self, prepared: list["_Prepared"]) -> tuple[torch.Tensor, SSDTargets]:
        """A batch of cfg.train.batch_size samples (a shuffled pass, repeated if too few)."""
        n = len(prepared)
        repeats = -(-self.cfg.train.batch_size // n)
        order = np.concatenate([self.rng.permutation(n) for _ in range(repeats)])
        chosen = [prepared[i] for i in order[: self.cfg.train.batch_size]]
        images, boxes = [], []
        for sample in chosen:
            image, box = augment(sample.image, sample.box, self.rng, self.cfg.train.augment)
            images.append(image)
            boxes.append(box)
        side = self.cfg.arch.input_size
        targets = SSDTargets(
            boxes=torch.from_numpy(pixels_to_normalised(np.stack(boxes), side)).float(),
            score=torch.tensor([s.score for s in chosen], dtype=torch.float32),
            n_objects=torch.tensor([s.n_objects for s in chosen], dtype=torch.int64),
        )
        batch = images_to_tensor(images, side), targets
        if self.model.anchors.device.type != "cuda":
            return batch
        # Page-locked, in the drawing thread: the step's copies to the card then run async.
        return batch[0].pin_memory(), SSDTargets(*(t.pin_memory() for t in targets))


def _in_layout_of(value: torch.Tensor, param: torch.Tensor) -> torch.Tensor:
    """`value` with `param`'s strides when it has its shape (the same numbers either way)."""
    if value.shape != param.shape:
        return value  # Adam's step count
    return torch.empty_like(param, dtype=value.dtype).copy_(value)


def train_ssd(
    model: GraspSSD,
    samples: Sequence[GraspSample],
    cfg: SSDConfig,
    iterations: int,
    seed: int,
) -> list[dict[str, float]]:
    """Train `model` in place for `iterations` steps with a fresh Adam; returns the loss log.

    The same (weights, samples, cfg, iterations, seed) give the same weights on CPU.
    """
    return SSDTrainer(model, cfg, seed).train(samples, iterations)


def prepare_samples(samples: Sequence[GraspSample], input_size: int) -> list[_Prepared]:
    """Validate samples and resize them once to the network input (boxes follow)."""
    if len(samples) == 0:
        raise DatasetError("SSD training needs at least one sample (a successful trial)")
    prepared = []
    for index, raw in enumerate(samples):
        image, box, score, n_objects = raw
        image = np.asarray(image)
        box = np.asarray(box, dtype=np.float64)
        _check_sample(index, image, box, float(score), int(n_objects))
        to_input = resize_matrix(image.shape[:2], (input_size, input_size))
        prepared.append(
            _Prepared(
                image=resize_image(image, input_size),
                box=transform_boxes(box, to_input),
                score=float(score),
                n_objects=int(n_objects),
            )
        )
    return prepared


def _check_sample(index: int, image: np.ndarray, box: np.ndarray, score: float, k: int) -> None:
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise DatasetError(f"sample {index}: image must be uint8 (H, W, 3), got {image.shape}")
    if box.shape != (5,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
        raise DatasetError(f"sample {index}: box must be finite (cx, cy, w>0, h>0, theta)")
    if not 0.0 <= score <= 1.0:
        raise DatasetError(f"sample {index}: grasp score S must be in [0, 1], got {score}")
    if k < 1:
        raise DatasetError(f"sample {index}: n_objects K must be >= 1, got {k}")
