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
    checkpoint: VersionInfo,
    camera: TopCamera,
    conf_threshold: float | None = None,
    fallback_to_best: bool = False,
) -> Proposer:
    """Camera-1 image -> grasp poses through the world's one pixel <-> table mapping.

    Candidates are the detected boxes (p(grasp) >= the checkpoint's conf_threshold, or
    `conf_threshold` when given) in the checkpoint's rank order (s by default). With
    `fallback_to_best`, an image with no detected box gets the single most confident box
    instead of no candidate (the test phase always tries the SSD's own best guess).

    Why not a threshold of 0 instead: the s head learns only at matched boxes, so ranking
    every box of the image by s picks background boxes (measured in the supervised check:
    condition (1) 18-62 % that way against 90-100 % for detected boxes ranked by s).
    """
    model, cfg = load_ssd(checkpoint.path)
    if conf_threshold is not None:
        cfg = dataclasses.replace(cfg, conf_threshold=conf_threshold)
    most_confident = dataclasses.replace(cfg, conf_threshold=0.0, rank_by="conf")

    def propose(top: np.ndarray) -> list[GraspPose]:
        candidates = predict(model, top, cfg)
        if not candidates and fallback_to_best:
            candidates = predict(model, top, most_confident, top_k=1)
        return [camera.pose_from_box(c.box) for c in candidates]

    return propose
