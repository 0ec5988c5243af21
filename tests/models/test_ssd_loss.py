"""The feedback loss of Eq. 1-2: alpha_k by hand, the S weighting, and the baseline."""

import math

import pytest
import torch

from siamgrasp.models.ssd.box_coder import encode_loc, match_anchors
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.loss import (
    SSDTargets,
    _top_n,
    hard_negative_mask,
    potential_alpha,
    ssd_loss,
)
from siamgrasp.models.ssd.network import SSDOutput

CFG = SSDConfig()
BASELINE = CFG.replace(potential_alpha=False, use_score_weight=False)

# Six well separated anchors; the ground truth coincides with anchor 0 (IoU 1, others 0).
ANCHORS = torch.tensor(
    [
        [0.1, 0.1, 0.2, 0.2],
        [0.5, 0.5, 0.2, 0.2],
        [0.9, 0.9, 0.2, 0.2],
        [0.1, 0.9, 0.2, 0.2],
        [0.9, 0.1, 0.2, 0.2],
        [0.5, 0.1, 0.2, 0.2],
    ]
)
GT = torch.tensor([[0.1, 0.1, 0.2, 0.2, 0.0]])


def _sigmoid(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z))


def _hand_output() -> SSDOutput:
    """Logits (0, z) give p(grasp) = sigmoid(z): 0.5 at the positive, z = 2, 1, 0, -1, -2."""
    grasp_logit = torch.tensor([[0.5, 2.0, 1.0, 0.0, -1.0, -2.0]])
    conf = torch.stack([torch.zeros_like(grasp_logit), grasp_logit], dim=-1)
    loc = torch.zeros(1, 6, 4)
    loc[0, 0] = torch.tensor([0.1, -0.2, 0.3, 2.0])  # smooth L1 vs 0: .005 + .02 + .045 + 1.5
    theta = torch.zeros(1, 6, 2)
    theta[0, 0] = torch.tensor([0.5, 0.5])  # vs (sin 0, cos 0) = (0, 1): 0.125 + 0.125
    return SSDOutput(loc=loc, conf_logits=conf, theta=theta, s_logit=torch.zeros(1, 6))


def test_alpha_k_by_hand() -> None:
    p = torch.tensor([[0.9, 0.2, 0.7, 0.1, 0.7, 0.05]])
    negative = torch.tensor([[False, True, True, True, True, True]])
    # K = 3: the K-1 = 2 negatives of highest conf_k are anchors 2 and 4 (0.7 each; the
    # positive anchor 0 is not a negative).
    alpha = potential_alpha(p, negative, torch.tensor([3]))
    expected = [1.0, 1.0, 0.5 * 0.3**2, 1.0, 0.5 * 0.3**2, 1.0]
    assert alpha[0].tolist() == pytest.approx(expected)
    # K = 1: the one object is the grasped one; no potential positions among the negatives.
    assert potential_alpha(p, negative, torch.tensor([1])).tolist() == [[1.0] * 6]
    # K = 2 with a tie (anchors 2 and 4): the lower index wins.
    assert potential_alpha(p, negative, torch.tensor([2]))[0, 2] == pytest.approx(0.045)
    assert potential_alpha(p, negative, torch.tensor([2]))[0, 4] == 1.0
    # Disabled (baseline): 1 everywhere. Enabled values always lie in [0, 0.5].
    assert potential_alpha(p, negative, torch.tensor([5]), enabled=False).tolist() == [[1.0] * 6]
    many = potential_alpha(
        torch.rand(4, 50), torch.ones(4, 50, dtype=torch.bool), torch.tensor([9] * 4)
    )
    assert float(many[many < 1].max()) <= 0.5 and int((many < 1).sum()) == 4 * 8


def test_hard_negative_mining_keeps_three_negatives_per_positive() -> None:
    loss = torch.tensor([[5.0, 0.1, 0.9, 0.3, 0.8, 0.2, 0.7]])
    positive = torch.tensor([[True, False, False, False, False, False, False]])
    mined = hard_negative_mask(loss, positive, neg_pos_ratio=3)
    assert mined.tolist() == [[False, False, True, False, True, False, True]]


def test_total_loss_by_hand_with_score_and_potential_alpha() -> None:
    output = _hand_output()
    targets = SSDTargets(boxes=GT, score=torch.tensor([0.8]), n_objects=torch.tensor([3]))
    total, figures = ssd_loss(output, targets, ANCHORS, CFG)
    s = 0.8
    pos_loc = 0.005 + 0.02 + 0.045 + 1.5
    pos_conf = -math.log(_sigmoid(0.5))
    pos_theta = 0.25
    l_s = math.log(2.0)  # BCE(sigmoid(0) = 0.5, target 0.8)
    bg = [-math.log(1.0 - _sigmoid(z)) for z in (2.0, 1.0, 0.0)]  # the 3 mined negatives
    alphas = [0.5 * (1.0 - _sigmoid(2.0)) ** 2, 0.5 * (1.0 - _sigmoid(1.0)) ** 2, 1.0]
    l_neg = sum(a * b for a, b in zip(alphas, bg, strict=True))
    assert figures["L_pos_loc"] == pytest.approx(s * pos_loc, rel=1e-5)
    assert figures["L_pos_conf"] == pytest.approx(s * pos_conf, rel=1e-5)
    assert figures["L_pos_theta"] == pytest.approx(s * pos_theta, rel=1e-5)
    assert figures["L_s"] == pytest.approx(l_s, rel=1e-5)
    assert figures["L_neg"] == pytest.approx(l_neg, rel=1e-5)
    expected_total = s * (pos_loc + pos_conf + pos_theta) + l_s + l_neg
    assert float(total) == pytest.approx(expected_total, rel=1e-5)
    assert figures["loss"] == pytest.approx(expected_total, rel=1e-5)


def test_alpha_is_detached_gradient_is_alpha_times_the_cross_entropy_gradient() -> None:
    output = _hand_output()
    conf = output.conf_logits.clone().requires_grad_(True)
    output = output._replace(conf_logits=conf)
    targets = SSDTargets(boxes=GT, score=torch.tensor([1.0]), n_objects=torch.tensor([3]))
    total, _ = ssd_loss(output, targets, ANCHORS, CFG)
    total.backward()
    # d/dz of -log(1 - sigmoid(z)) is sigmoid(z); alpha multiplies it as a constant.
    p = _sigmoid(2.0)
    assert float(conf.grad[0, 1, 1]) == pytest.approx(0.5 * (1 - p) ** 2 * p, rel=1e-5)
    assert float(conf.grad[0, 3, 1]) == pytest.approx(0.5, rel=1e-5)  # alpha 1, sigmoid(0)
    assert float(conf.grad[0, 4, 1]) == 0.0  # not mined


def test_doubling_s_doubles_the_positive_terms_only() -> None:
    output, targets = _random_batch(seed=1)
    low = targets._replace(score=torch.full((4,), 0.3))
    high = targets._replace(score=torch.full((4,), 0.6))
    _, f_low = ssd_loss(output, low, _random_anchors(), CFG)
    _, f_high = ssd_loss(output, high, _random_anchors(), CFG)
    for name in ("L_pos_loc", "L_pos_conf", "L_pos_theta"):
        assert f_low[name] > 0
        assert f_high[name] == pytest.approx(2.0 * f_low[name], rel=1e-5)
    assert f_high["L_neg"] == pytest.approx(f_low["L_neg"], rel=1e-6)
    assert f_high["L_s"] != pytest.approx(f_low["L_s"])  # the s head's target moved
    # Without the S weight, S has no effect on the positive terms.
    no_weight = CFG.replace(use_score_weight=False)
    _, g_low = ssd_loss(output, low, _random_anchors(), no_weight)
    _, g_high = ssd_loss(output, high, _random_anchors(), no_weight)
    assert g_low == g_high


def test_baseline_equals_the_plain_ssd_loss() -> None:
    output, targets = _random_batch(seed=2)
    targets = targets._replace(score=torch.tensor([0.2, 0.5, 0.9, 0.0]))
    anchors = _random_anchors()
    _, figures = ssd_loss(output, targets, anchors, BASELINE)
    plain = _plain_ssd_loss(output, targets.boxes, anchors)
    assert figures["L_pos_loc"] == pytest.approx(plain["loc"], rel=1e-5)
    assert figures["L_pos_conf"] + figures["L_neg"] == pytest.approx(plain["conf"], rel=1e-5)
    # The proposed loss differs from it: potential negatives are down-weighted.
    _, proposed = ssd_loss(output, targets._replace(score=torch.ones(4)), anchors, CFG)
    assert proposed["L_neg"] < figures["L_neg"]


def _plain_ssd_loss(output: SSDOutput, gt: torch.Tensor, anchors: torch.Tensor) -> dict:
    """SSD (Liu et al.) written out per image with Python sorting: loc + conf over N_pos."""
    positive = match_anchors(gt, anchors, 0.5)
    loc_sum, conf_sum, n_pos = 0.0, 0.0, 0
    for i in range(gt.shape[0]):
        pos = positive[i].nonzero().flatten().tolist()
        target = encode_loc(gt[i, None, :4].expand(len(pos), 4), anchors[pos], (0.1, 0.2))
        loc_sum += float(
            torch.nn.functional.smooth_l1_loss(output.loc[i, pos], target, reduction="sum")
        )
        log_p = torch.log_softmax(output.conf_logits[i], dim=-1)
        conf_sum += -float(log_p[pos, 1].sum())
        negatives = sorted(
            (-float(log_p[a, 0]), a) for a in range(anchors.shape[0]) if a not in pos
        )[::-1]
        conf_sum += sum(loss for loss, _ in negatives[: 3 * len(pos)])
        n_pos += len(pos)
    return {"loc": loc_sum / n_pos, "conf": conf_sum / n_pos}


def _random_anchors() -> torch.Tensor:
    g = torch.Generator().manual_seed(7)
    centres = torch.rand(60, 2, generator=g)
    sizes = 0.05 + 0.3 * torch.rand(60, 2, generator=g)
    return torch.cat([centres, sizes], dim=1)


def _random_batch(seed: int) -> tuple[SSDOutput, SSDTargets]:
    g = torch.Generator().manual_seed(seed)
    n, a = 4, 60
    output = SSDOutput(
        loc=torch.randn(n, a, 4, generator=g),
        conf_logits=torch.randn(n, a, 2, generator=g),
        theta=torch.randn(n, a, 2, generator=g),
        s_logit=torch.randn(n, a, generator=g),
    )
    boxes = torch.cat(
        [
            0.3 + 0.4 * torch.rand(n, 2, generator=g),
            0.1 + 0.2 * torch.rand(n, 2, generator=g),
            torch.rand(n, 1, generator=g) * math.pi - math.pi / 2,
        ],
        dim=1,
    )
    targets = SSDTargets(boxes=boxes, score=torch.ones(n), n_objects=torch.tensor([1, 2, 3, 5]))
    return output, targets


def test_top_n_is_rank_below_n_under_a_stable_descending_sort() -> None:
    """The mask without a sort equals the ranks of a stable sort (ties by index) below n,
    with ties at the cut, -inf entries, n = 0 and n beyond the row."""
    generator = torch.Generator().manual_seed(0)
    values = torch.randint(0, 5, (8, 40), generator=generator).float()  # many ties
    values[0, :30] = float("-inf")
    values[1] = 2.0  # one value throughout
    n = torch.tensor([[3], [7], [0], [1], [12], [40], [55], [25]])
    order = torch.sort(values, dim=1, descending=True, stable=True).indices
    rank = torch.argsort(order, dim=1)
    assert torch.equal(_top_n(values, n), rank < n)
    assert _top_n(torch.tensor([[1.0, 3.0, 3.0, 2.0]]), torch.tensor([[2]])).tolist() == [
        [False, True, True, False]
    ]
    assert _top_n(torch.tensor([[1.0, 3.0, 3.0, 2.0]]), torch.tensor([[1]])).tolist() == [
        [False, True, False, False]
    ]
