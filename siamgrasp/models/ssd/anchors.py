"""SSD default boxes (anchors): axis-aligned (cx, cy, w, h), normalised to the input side.

Order: feature maps in the order the heads see them; within a map, cells row by row
(y outer, x inner); within a cell the (w, h) pairs of `anchor_shapes`. The heads flatten
their outputs the same way: (N, A_loc*K, H, W) -> (N, H, W, A_loc, K) -> (N, H*W*A_loc, K).
"""

import math

import torch

from siamgrasp.models.ssd.config import SSDConfig


def anchor_shapes(cfg: SSDConfig, level: int) -> list[tuple[float, float]]:
    """(w, h) pairs of one feature map's cell: s_k square, sqrt(s_k s_k+1) square, then
    (s_k sqrt(r), s_k / sqrt(r)) and its transpose for every aspect ratio r."""
    s_k = cfg.arch.anchor_scales[level]
    s_next = math.sqrt(s_k * cfg.arch.anchor_scales[level + 1])
    shapes = [(s_k, s_k), (s_next, s_next)]
    for ratio in cfg.arch.aspect_ratios[level]:
        root = math.sqrt(ratio)
        shapes += [(s_k * root, s_k / root), (s_k / root, s_k * root)]
    # Sizes beyond the image are clipped, as in SSD300.
    return [(min(w, 1.0), min(h, 1.0)) for w, h in shapes]


def anchors_per_location(cfg: SSDConfig) -> list[int]:
    """Number of default boxes per cell on each feature map: 2 + 2 * len(ratios)."""
    return [2 + 2 * len(ratios) for ratios in cfg.arch.aspect_ratios]


def default_boxes(cfg: SSDConfig) -> torch.Tensor:
    """All default boxes `(A, 4)` float32 as (cx, cy, w, h) in [0, 1] input units."""
    boxes = []
    for level, side in enumerate(cfg.arch.feature_map_sizes):
        centres = (torch.arange(side, dtype=torch.float64) + 0.5) / side
        cy, cx = torch.meshgrid(centres, centres, indexing="ij")
        cells = torch.stack([cx.reshape(-1), cy.reshape(-1)], dim=1)  # (H*W, 2)
        shapes = torch.tensor(anchor_shapes(cfg, level), dtype=torch.float64)  # (A_loc, 2)
        n_cells, n_shapes = cells.shape[0], shapes.shape[0]
        level_boxes = torch.cat(
            [
                cells[:, None, :].expand(n_cells, n_shapes, 2),
                shapes[None, :, :].expand(n_cells, n_shapes, 2),
            ],
            dim=2,
        )  # (H*W, A_loc, 4)
        boxes.append(level_boxes.reshape(-1, 4))
    return torch.cat(boxes).to(torch.float32)


def cxcywh_to_xyxy(boxes: torch.Tensor) -> torch.Tensor:
    """(..., 4) centre/size boxes to corner boxes (x1, y1, x2, y2)."""
    centre, size = boxes[..., :2], boxes[..., 2:4]
    return torch.cat([centre - size / 2, centre + size / 2], dim=-1)
