"""Grasp candidates from an SSD checkpoint, as table poses (Algorithm 1, line 6)."""

import dataclasses
from collections.abc import Callable

import numpy as np

from siamgrasp.datasets import VersionInfo
from siamgrasp.models.ssd import load_ssd, predict
from siamgrasp.sim import GraspPose, TopCamera

# A proposer maps camera 1's image to grasp candidates, best (highest predicted s) first.
Proposer = Callable[[np.ndarray], list[GraspPose]]


def ssd_proposer(
    checkpoint: VersionInfo, camera: TopCamera, conf_threshold: float | None = None
) -> Proposer:
    """Camera-1 image -> grasp poses through the world's one pixel <-> table mapping.

    `conf_threshold` overrides the checkpoint's (0.0: always return the best boxes).
    """
    model, cfg = load_ssd(checkpoint.path)
    if conf_threshold is not None:
        cfg = dataclasses.replace(cfg, conf_threshold=conf_threshold)

    def propose(top: np.ndarray) -> list[GraspPose]:
        return [camera.pose_from_box(c.box) for c in predict(model, top, cfg)]

    return propose
