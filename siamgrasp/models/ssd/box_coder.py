"""Box coder and matcher: grasp boxes <-> per-anchor regression targets.

Normalised grasp boxes are `(..., 5)` tensors (cx, cy, w, h, theta): centre and size in
[0, 1] input units, theta in radians (the input image frame, modulo pi). Anchors are
`(A, 4)` (cx, cy, w, h) from `anchors.default_boxes`.

- loc: SSD offsets of the rotation-free (cx, cy, w, h) with variances (v_c, v_s):
  t = ((cx - a_cx) / (v_c a_w), (cy - a_cy) / (v_c a_h), log(w / a_w) / v_s, log(h / a_h) / v_s).
- theta: grasps are symmetric modulo pi, so the head regresses (sin 2theta, cos 2theta) and
  theta = atan2(sin, cos) / 2, which is continuous across the +-pi/2 seam.
- matcher: by IoU of the grasp box's axis-aligned envelope with each anchor.
"""

import torch
from torchvision.ops import box_iou

from siamgrasp.models.ssd.anchors import cxcywh_to_xyxy

# Keeps exp() of a wild size offset finite (log(1000/16), as torchvision's BoxCoder).
_MAX_LOG_SIZE = 4.135


def encode_loc(boxes: torch.Tensor, anchors: torch.Tensor, variances: tuple[float, float]):
    """Offsets `(..., A, 4)` of boxes `(..., A, >=4)` (cx, cy, w, h) relative to `anchors`."""
    v_c, v_s = variances
    centre = (boxes[..., :2] - anchors[..., :2]) / (v_c * anchors[..., 2:4])
    size = torch.log(boxes[..., 2:4] / anchors[..., 2:4]) / v_s
    return torch.cat([centre, size], dim=-1)


def decode_loc(offsets: torch.Tensor, anchors: torch.Tensor, variances: tuple[float, float]):
    """Inverse of `encode_loc`: (cx, cy, w, h) `(..., A, 4)` from offsets `(..., A, 4)`."""
    v_c, v_s = variances
    centre = anchors[..., :2] + offsets[..., :2] * v_c * anchors[..., 2:4]
    size = anchors[..., 2:4] * torch.exp((offsets[..., 2:4] * v_s).clamp(max=_MAX_LOG_SIZE))
    return torch.cat([centre, size], dim=-1)


def encode_theta(theta: torch.Tensor) -> torch.Tensor:
    """(...,) angles -> (..., 2) targets (sin 2theta, cos 2theta)."""
    return torch.stack([torch.sin(2 * theta), torch.cos(2 * theta)], dim=-1)


def decode_theta(code: torch.Tensor) -> torch.Tensor:
    """(..., 2) outputs (sin 2theta, cos 2theta), any scale -> (...,) theta in (-pi/2, pi/2]."""
    return torch.atan2(code[..., 0], code[..., 1]) / 2


def rotated_envelope_xyxy(boxes: torch.Tensor) -> torch.Tensor:
    """Axis-aligned envelopes (x1, y1, x2, y2) `(..., 4)` of rotated boxes `(..., 5)`."""
    half_w, half_h = boxes[..., 2] / 2, boxes[..., 3] / 2
    cos, sin = torch.cos(boxes[..., 4]).abs(), torch.sin(boxes[..., 4]).abs()
    extent_x = half_w * cos + half_h * sin
    extent_y = half_w * sin + half_h * cos
    cx, cy = boxes[..., 0], boxes[..., 1]
    return torch.stack([cx - extent_x, cy - extent_y, cx + extent_x, cy + extent_y], dim=-1)


def match_anchors(gt_boxes: torch.Tensor, anchors: torch.Tensor, iou_threshold: float):
    """Positive-anchor mask `(N, A)` bool for one ground-truth grasp box per image.

    gt_boxes: `(N, 5)` normalised grasp boxes; anchors: `(A, 4)`. An anchor is positive when
    the IoU of its box with the gt's axis-aligned envelope is >= `iou_threshold`; the best
    anchor of each gt is always positive, so every image has at least one positive.
    """
    iou = box_iou(rotated_envelope_xyxy(gt_boxes), cxcywh_to_xyxy(anchors))  # (N, A)
    positive = iou >= iou_threshold
    best = iou.argmax(dim=1)  # first maximum on ties: deterministic
    positive[torch.arange(gt_boxes.shape[0]), best] = True
    return positive
