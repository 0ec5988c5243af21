"""Grasp candidates from an SSD checkpoint, as table poses (Algorithm 1, line 6)."""

from collections.abc import Callable

import numpy as np

from siamgrasp.datasets import VersionInfo
from siamgrasp.models.ssd import load_ssd, predict
from siamgrasp.robot import GraspPose, TopCamera

# A proposer maps camera 1's image to grasp candidates, best (highest predicted s) first.
Proposer = Callable[[np.ndarray], list[GraspPose]]


def ssd_proposer(
    checkpoint: VersionInfo,
    camera: TopCamera,
    conf_threshold: float | None = None,
    fallback_to_best: bool = False,
    device: str = "cpu",
    top_k: int | None = None,
) -> Proposer:
    """Camera-1 image -> grasp poses through the world's one pixel <-> table mapping.

    Candidates are the checkpoint's `top_k` (default `max_candidates`) most confident boxes
    after NMS (with p(grasp) >= its conf_threshold, or `conf_threshold` when given; 0 by
    default) in its rank order (`rank_by`): `models.ssd.postprocess` says why. With
    `fallback_to_best`, an image
    with no candidate (possible only with a threshold) gets the single most confident box (the
    test phase always tries the SSD's own best guess).
    """
    model, cfg = load_ssd(checkpoint.path, device)
    if conf_threshold is not None:
        cfg = cfg.replace(conf_threshold=conf_threshold)
    most_confident = cfg.replace(conf_threshold=0.0, rank_by="conf")

    def propose(top: np.ndarray) -> list[GraspPose]:
        candidates = predict(model, top, cfg, top_k=top_k)
        if not candidates and fallback_to_best:
            candidates = predict(model, top, most_confident, top_k=1)
        return [camera.pose_from_box(c.box) for c in candidates]

    return propose
