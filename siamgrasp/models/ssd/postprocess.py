"""Post-processing: raw SSD outputs -> ranked grasp candidates in original-image pixels.

Per image: decode loc and theta, softmax conf, keep boxes with p(grasp) >= conf_threshold
(at most pre_nms_top_n of them), NMS (torchvision.ops.nms on the rotated boxes' axis-aligned
envelopes, or OpenCV's rotated NMS), keep the `candidate_pool` most confident survivors (all by
default), order them by `rank_by` (p(grasp) by default, or the predicted s) and return the
first `top_k`: Algorithm 1's candidates d_pred.

Why no absolute threshold by default: with one positive box per trial among several equally
graspable places, p(grasp) of a good box stays far below 0.5 for thousands of iterations, so a
threshold silently turns Algorithm 1 into random collection. Why p(grasp) orders them: Eq. 1
weights every positive term by S, so p(grasp) itself grows where S is high; the s head,
taught only at matched boxes, ranked worse (measured on the same checkpoints, docs/method.md).
Converting pixel boxes to table poses is the world's camera model's job (pipeline/).
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch
from torchvision.ops import nms

from siamgrasp.models.ssd.box_coder import decode_loc, decode_theta, rotated_envelope_xyxy
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.geometry import normalised_to_pixels, resize_matrix, transform_boxes
from siamgrasp.models.ssd.network import SSDOutput


@dataclass(frozen=True)
class Candidate:
    """One grasp candidate: box (cx, cy, w, h, theta) in original-image pixels and radians."""

    box: tuple[float, float, float, float, float]
    conf: float  # p(grasp position) of the box
    s: float  # predicted grasp score, sigmoid of the s head, in (0, 1)


@dataclass(frozen=True)
class Detections:
    """Candidates of one image in ranked order (best first)."""

    boxes: np.ndarray  # (M, 5) float64 (cx, cy, w, h, theta), original-image pixels
    conf: np.ndarray  # (M,) p(grasp)
    s: np.ndarray  # (M,) predicted grasp score

    def candidates(self) -> list[Candidate]:
        return [
            Candidate(box=tuple(float(v) for v in box), conf=float(c), s=float(s))  # type: ignore[arg-type]
            for box, c, s in zip(self.boxes, self.conf, self.s, strict=True)
        ]


def detect(
    output: SSDOutput,
    anchors: torch.Tensor,
    cfg: SSDConfig,
    image_size: tuple[int, int],
    top_k: int | None = None,
) -> list[Detections]:
    """Ranked candidates per image; boxes are mapped back to an `image_size` (H, W) original.

    output: a batch of N; anchors: (A, 4). `top_k` defaults to cfg.post.max_candidates.
    """
    top_k = cfg.post.max_candidates if top_k is None else top_k
    with torch.no_grad():
        boxes = decode_boxes(output, anchors, cfg)  # (N, A, 5) normalised
        p_grasp = torch.softmax(output.conf_logits.float(), dim=-1)[..., 1]
        s = torch.sigmoid(output.s_logit.float())
    to_original = _input_to_original(cfg.arch.input_size, image_size)
    return [
        _detect_one(boxes[i], p_grasp[i], s[i], cfg, top_k, to_original)
        for i in range(boxes.shape[0])
    ]


def decode_boxes(output: SSDOutput, anchors: torch.Tensor, cfg: SSDConfig) -> torch.Tensor:
    """(N, A, 5) normalised grasp boxes (cx, cy, w, h, theta) from the loc and theta heads."""
    loc = decode_loc(output.loc.float(), anchors, cfg.arch.variances)
    return torch.cat([loc, decode_theta(output.theta.float())[..., None]], dim=-1)


def _detect_one(
    boxes: torch.Tensor,
    p_grasp: torch.Tensor,
    s: torch.Tensor,
    cfg: SSDConfig,
    top_k: int,
    to_original: np.ndarray,
) -> Detections:
    keep = torch.nonzero(p_grasp >= cfg.post.conf_threshold).squeeze(1)
    # Highest p(grasp) first; stable sort keeps anchor order on ties (deterministic).
    order = torch.sort(p_grasp[keep], descending=True, stable=True).indices[
        : cfg.post.pre_nms_top_n
    ]
    keep = keep[order]
    kept = _nms(boxes[keep], p_grasp[keep], cfg)
    keep = keep[kept][: cfg.post.candidate_pool]  # nms returns them by decreasing p(grasp)
    if cfg.post.rank_by == "s":
        keep = keep[torch.sort(s[keep], descending=True, stable=True).indices]
    keep = keep[:top_k]
    return Detections(
        boxes=_to_pixels(boxes[keep].cpu().double().numpy(), cfg.arch.input_size, to_original),
        conf=p_grasp[keep].cpu().double().numpy(),
        s=s[keep].cpu().double().numpy(),
    )


def _nms(boxes: torch.Tensor, scores: torch.Tensor, cfg: SSDConfig) -> torch.Tensor:
    """Indices of the boxes NMS keeps, by decreasing score."""
    if cfg.post.nms == "envelope":
        return nms(rotated_envelope_xyxy(boxes), scores, cfg.post.nms_iou)
    # OpenCV's rotated IoU, in input pixels (its angle sign convention is the same for every
    # box, so overlaps are unaffected by it); ties keep the anchor order (stable sort first).
    side = float(cfg.arch.input_size)
    rects = [
        ((float(b[0]) * side, float(b[1]) * side), (float(b[2]) * side, float(b[3]) * side),
         math.degrees(float(b[4])))
        for b in boxes.cpu().double()
    ]  # fmt: skip
    kept = cv2.dnn.NMSBoxesRotated(rects, scores.cpu().tolist(), 0.0, cfg.post.nms_iou)
    kept = np.asarray(kept, dtype=np.int64).reshape(-1)
    order = torch.from_numpy(kept)
    return order[torch.sort(scores[order], descending=True, stable=True).indices]


def _input_to_original(input_size: int, image_size: tuple[int, int]) -> np.ndarray:
    return resize_matrix((input_size, input_size), (int(image_size[0]), int(image_size[1])))


def _to_pixels(boxes: np.ndarray, input_size: int, to_original: np.ndarray) -> np.ndarray:
    """Normalised boxes (M, 5) -> network-input pixels -> original-image pixels."""
    if boxes.shape[0] == 0:
        return np.zeros((0, 5))
    return np.atleast_2d(transform_boxes(normalised_to_pixels(boxes, input_size), to_original))
