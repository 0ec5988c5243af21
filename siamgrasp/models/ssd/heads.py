"""Per-box prediction heads: one 3x3 conv per feature map and per predicted quantity.

Each head maps feature maps [(N, C_k, H_k, W_k)] to one tensor (N, A, columns), A summed over
the maps in the order of `anchors.default_boxes`.
"""

import torch
from torch import nn

# Columns per default box of each head (Section III-A: loc, conf, theta and s per box).
LOC_COLUMNS = 4  # SSD offsets (cx, cy, w, h)
CONF_COLUMNS = 2  # logits of (background, grasp position)
THETA_COLUMNS = 2  # (sin 2theta, cos 2theta)
S_COLUMNS = 1  # logit of the grasp score s


class PredictionHead(nn.Module):
    """`columns` numbers per default box, from a 3x3 conv on every feature map."""

    def __init__(self, in_channels: list[int], anchors_per_cell: list[int], columns: int):
        super().__init__()
        self.columns = columns
        self.convs = nn.ModuleList(
            nn.Conv2d(c, a * columns, kernel_size=3, padding=1)
            for c, a in zip(in_channels, anchors_per_cell, strict=True)
        )

    def forward(self, features: list[torch.Tensor]) -> torch.Tensor:
        outputs = [self.flatten(conv(f)) for conv, f in zip(self.convs, features, strict=True)]
        return torch.cat(outputs, dim=1)

    def flatten(self, out: torch.Tensor) -> torch.Tensor:
        """One map's conv output (N, A_loc * K, H, W) -> (N, H*W*A_loc, K)."""
        n, _, height, width = out.shape
        out = out.view(n, -1, self.columns, height, width)  # (N, A_loc, K, H, W)
        out = out.permute(0, 3, 4, 1, 2)  # (N, H, W, A_loc, K)
        return out.reshape(n, -1, self.columns)
