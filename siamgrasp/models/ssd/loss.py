"""The SSD feedback loss of Eq. 1-2 (Section III-A):

    L = (1 / N_pos) sum_images ( S L_pos + sum_k alpha_k L_neg,k ) + L_s

- Positives: anchors matched to the trial's grasp box (`box_coder.match_anchors`).
  L_pos = L_pos_loc (smooth L1 of the SSD offsets) + L_pos_conf (cross-entropy of the grasp
  class) + L_pos_theta (smooth L1 of (sin 2theta, cos 2theta)); S, the trial's grasp score from
  the SNs, multiplies all three.
- The s head regresses S itself at the positives: L_s = BCE(sigmoid(s), S), not weighted by S.
- Negatives: SSD hard-negative mining keeps the `neg_pos_ratio * n_pos` negatives of highest
  background cross-entropy; L_neg,k is the background cross-entropy of negative k.
- alpha_k (Eq. 2): conf_k is read as the box's grasp-class probability p(grasp) (docs/method.md,
  "The detector": Fig. 5 numbers boxes by descending conf and calls
  bbox2..bbox5, the other objects, potential grasp positions). Ranked over all negatives by
  conf_k, the top K-1 get alpha_k = 0.5 (1 - conf_k)^2 in [0, 0.5] (detached), the rest 1.0. K
  = objects in the image; K-1 because the grasped object's own box is the positive (Fig. 5's
  bbox1): with five objects, bbox2..bbox5 are the four potential positions among the
  negatives.
  With two classes the background loss -log(1 - conf_k) is monotone in conf_k, so the top K-1
  by conf_k are also the hardest negatives: they are inside the mined set whenever
  neg_pos_ratio * n_pos >= K-1.
- Baseline (`potential_alpha=False, use_score_weight=False`): alpha_k = 1 and S = 1, the plain
  SSD loss (plus the theta and s terms).
Normalised by the number of positives in the batch, as SSD does.
"""

from typing import NamedTuple

import torch
import torch.nn.functional as F

from siamgrasp.models.ssd.box_coder import encode_loc, encode_theta, match_anchors
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.network import SSDOutput

LOSS_NAMES = ("L_pos_loc", "L_pos_conf", "L_pos_theta", "L_s", "L_neg", "loss")


class SSDTargets(NamedTuple):
    """One trial per image: its grasp box, grasp score and object count."""

    boxes: torch.Tensor  # (N, 5) (cx, cy, w, h, theta), centre/size in [0, 1] input units
    score: torch.Tensor  # (N,) S of Eq. 1, in [0, 1]
    n_objects: torch.Tensor  # (N,) int64 K: objects in the image (scene.n_objects)


def potential_alpha(
    p_grasp: torch.Tensor, negative: torch.Tensor, n_objects: torch.Tensor, enabled: bool = True
) -> torch.Tensor:
    """alpha_k of Eq. 2 for every anchor, `(N, A)`; 1.0 wherever it does not apply.

    p_grasp: (N, A) grasp-class probability conf_k (detached here); negative: (N, A) bool;
    n_objects: (N,) K. The K-1 negatives of highest conf_k in each image get
    0.5 (1 - conf_k)^2; ties are broken by anchor index (stable sort).
    """
    ones = torch.ones_like(p_grasp)
    if not enabled:
        return ones
    conf_k = p_grasp.detach()
    ranked = conf_k.masked_fill(~negative, float("-inf"))
    n_potential = (n_objects.to(ranked.device) - 1).clamp(min=0)[:, None]
    potential = negative & _top_n(ranked, n_potential)
    return torch.where(potential, 0.5 * (1.0 - conf_k) ** 2, ones)


def hard_negative_mask(
    background_loss: torch.Tensor, positive: torch.Tensor, neg_pos_ratio: int
) -> torch.Tensor:
    """SSD hard-negative mining: `(N, A)` bool of the neg_pos_ratio * n_pos negatives per
    image with the highest background loss (fewer if the image has fewer negatives)."""
    ranked = background_loss.detach().masked_fill(positive, float("-inf"))
    n_negative = neg_pos_ratio * positive.sum(dim=1, keepdim=True)
    return ~positive & _top_n(ranked, n_negative)


def ssd_loss(
    output: SSDOutput, targets: SSDTargets, anchors: torch.Tensor, cfg: SSDConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """Eq. 1-2 for a batch: returns `(total, {name: float for name in LOSS_NAMES})`.

    output: SSDOutput with A = anchors.shape[0]; anchors: (A, 4) default boxes.
    """
    n_images, n_anchors = output.conf_logits.shape[:2]
    positive = match_anchors(targets.boxes, anchors, cfg.loss.match_iou)  # (N, A)
    # A tensor, not a host int: a GPU step then never waits for the matching mid-way.
    n_pos_total = positive.sum().clamp(min=1).float()
    pos = positive.float()
    score = (
        targets.score.to(pos)
        if cfg.loss.use_score_weight
        else torch.ones_like(targets.score).to(pos)
    )
    weight = score[:, None] * pos  # S on every positive anchor, 0 elsewhere

    gt = targets.boxes[:, None, :].expand(n_images, n_anchors, 5)
    loc_target = encode_loc(gt, anchors, cfg.arch.variances)  # (N, A, 4)
    theta_target = encode_theta(gt[..., 4])  # (N, A, 2)
    loc_loss = F.smooth_l1_loss(output.loc, loc_target, reduction="none").sum(-1)  # (N, A)
    theta_loss = F.smooth_l1_loss(output.theta, theta_target, reduction="none").sum(-1)
    class_loss = F.cross_entropy(
        output.conf_logits.reshape(-1, 2), positive.reshape(-1).long(), reduction="none"
    ).view(n_images, n_anchors)  # -log p(grasp) at positives, -log p(background) elsewhere

    mined = hard_negative_mask(class_loss, positive, cfg.loss.neg_pos_ratio)
    p_grasp = torch.softmax(output.conf_logits, dim=-1)[..., 1]
    alpha = potential_alpha(p_grasp, ~positive, targets.n_objects, cfg.loss.potential_alpha)
    s_loss = F.binary_cross_entropy_with_logits(
        output.s_logit, score[:, None].expand(n_images, n_anchors), reduction="none"
    )

    terms = {
        "L_pos_loc": (weight * loc_loss).sum() / n_pos_total,
        "L_pos_conf": (weight * class_loss).sum() / n_pos_total,
        "L_pos_theta": (weight * theta_loss).sum() / n_pos_total,
        "L_s": (pos * s_loss).sum() / n_pos_total,
        "L_neg": (mined.float() * alpha * class_loss).sum() / n_pos_total,
    }
    total = (
        terms["L_pos_loc"]
        + terms["L_pos_conf"]
        + cfg.loss.theta_loss_weight * terms["L_pos_theta"]
        + cfg.loss.s_loss_weight * terms["L_s"]
        + terms["L_neg"]
    )
    # One copy to the host for all six figures (on a GPU each float() would wait for it).
    values = torch.stack([*terms.values(), total]).detach().tolist()
    figures = dict(zip([*terms, "loss"], values, strict=True))
    return total, figures


def _top_n(values: torch.Tensor, n: torch.Tensor) -> torch.Tensor:
    """`(N, A)` bool: the n[i] largest entries of each row i, ties broken by index, i.e. rank
    < n under a stable descending sort (a test compares), found without sorting the rows.

    The n-th largest value v of a row (from topk) splits it: every entry above v is in, and
    of the entries equal to v the first ones by index, as many as are still wanted. (A NaN
    entry, which a sort would rank first, is left out; its loss term is NaN either way, so
    the step is refused as diverged all the same.)
    """
    n_anchors = values.shape[1]
    n = n.clamp(max=n_anchors)
    k = int(n.max())  # topk's size: one wait for a GPU, where a sort would take none
    if k == 0:
        return torch.zeros_like(values, dtype=torch.bool)
    top = torch.topk(values, k, dim=1).values  # (N, k), descending
    cut = top.gather(1, (n - 1).clamp(min=0))  # (N, 1): the n-th largest value
    above = values > cut
    tied = values == cut
    wanted = n - above.sum(dim=1, keepdim=True)
    chosen = above | (tied & (tied.cumsum(dim=1) <= wanted))
    return chosen & (n > 0)
