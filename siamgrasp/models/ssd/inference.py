"""Batch-1 inference: one camera-1 image -> grasp candidates ranked for Algorithm 1."""

import numpy as np
import torch

from siamgrasp.errors import ConfigError
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.network import GraspSSD, images_to_tensor
from siamgrasp.models.ssd.postprocess import Candidate, detect


def predict(
    model: GraspSSD, image: np.ndarray, cfg: SSDConfig | None = None, top_k: int | None = None
) -> list[Candidate]:
    """Candidates (best first) for one uint8 (H, W, 3) image, boxes in that image's pixels.

    `cfg` may change post-processing settings (thresholds, ranking); its architecture must be
    the model's. Empty when no box reaches cfg.post.conf_threshold (Algorithm 1 then tries random
    poses). The model's train/eval mode is restored afterwards.
    """
    cfg = model.cfg if cfg is None else cfg
    if not cfg.same_architecture(model.cfg):
        raise ConfigError("predict: cfg describes another architecture than the model's")
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            batch = images_to_tensor([image], cfg.arch.input_size).to(model.anchors.device)
            output = model(batch)
    finally:
        model.train(was_training)
    return detect(output, model.anchors, cfg, image.shape[:2], top_k)[0].candidates()
