"""The contrastive loss of the SNs, Eq. 3-5 (Section III-B), in the paper's own form.

    L   = sum 1/2 ((1 - y) L_+ + y L_-)                       (Eq. 3)
    L_+ = D(x1, x2)^2                                          (Eq. 4)
    L_- = max(0, margin - D(x1, x2)^2)                         (Eq. 5)

y = 1 means the pair is different, y = 0 the same. Note Eq. 5 hinges on margin - D^2, not
on the more common (margin - D)^2 of Hadsell et al.: different pairs are pushed apart until
D^2 reaches the margin, with a push (-2D in D) that grows with D and vanishes as D -> 0.
Nothing orders pairs beyond the margin: the ranking of far grasps comes from chains of
trial-trial pairs (see SiameseConfig.optimum_anchor_fraction). We implement the paper's form.
The sum over pairs is taken as a mean over the batch, so the loss scale and the
Adam step do not depend on `batch_pairs`.
"""

import torch


def contrastive_loss(
    f1: torch.Tensor, f2: torch.Tensor, y: torch.Tensor, margin: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """Eq. 3-5 for a batch of embedding pairs.

    f1, f2: (N, E) embeddings; y: (N,) with 1 = different, 0 = same (any numeric dtype).
    Returns `(total, {"L_pos": ..., "L_neg": ..., "loss": ...})`: total is the batch mean of
    Eq. 3 (a scalar tensor with grad); L_pos and L_neg are the batch means of its two halves,
    1/2 (1 - y) L_+ and 1/2 y L_-, so L_pos + L_neg = loss.
    """
    if f1.shape != f2.shape or f1.ndim != 2:
        raise ValueError(f"f1 and f2 must be equal (N, E) tensors, got {f1.shape}, {f2.shape}")
    if y.shape != f1.shape[:1]:
        raise ValueError(f"y must be (N,) = ({f1.shape[0]},), got {tuple(y.shape)}")
    y = y.to(f1.dtype)
    D2 = ((f1 - f2) ** 2).sum(dim=1)  # (N,) squared Euclidean distance; no sqrt, no NaN grad at 0
    L_plus = D2  # Eq. 4
    L_minus = torch.clamp(margin - D2, min=0.0)  # Eq. 5
    pos = (0.5 * (1.0 - y) * L_plus).mean()
    neg = (0.5 * y * L_minus).mean()
    total = pos + neg  # Eq. 3, averaged over the batch
    return total, {"L_pos": pos.item(), "L_neg": neg.item(), "loss": total.item()}
