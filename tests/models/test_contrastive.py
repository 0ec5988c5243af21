"""Eq. 3-5 against hand-computed values, both sides of the hinge included."""

import pytest
import torch

from siamgrasp.models.contrastive import contrastive_loss

torch.set_num_threads(1)


def _pairs() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    f1 = torch.zeros(4, 2)
    # D^2 = 0.25, 1.0 (exactly the margin), 2.0 (beyond it), 0.25
    f2 = torch.tensor([[0.3, 0.4], [0.6, 0.8], [1.0, 1.0], [0.3, 0.4]])
    y = torch.tensor([0, 1, 1, 1])
    return f1, f2, y


def test_loss_matches_hand_values_with_batch_mean() -> None:
    f1, f2, y = _pairs()
    total, terms = contrastive_loss(f1, f2, y, margin=1.0)
    # same pair: 1/2 * 0.25; different pairs: 1/2 * max(0, 1 - D^2) = 0, 0, 0.375; mean of 4
    assert terms["L_pos"] == pytest.approx(0.125 / 4)
    assert terms["L_neg"] == pytest.approx(0.375 / 4)
    assert terms["loss"] == pytest.approx(0.5 / 4)
    assert float(total) == pytest.approx(terms["L_pos"] + terms["L_neg"])


def test_margin_enters_as_margin_minus_squared_distance() -> None:
    f1, f2, y = _pairs()
    _, terms = contrastive_loss(f1, f2, y, margin=2.0)
    # different pairs with D^2 = 1, 2, 0.25: 1/2 * (1, 0, 1.75); the (m - D)^2 form would differ
    assert terms["L_neg"] == pytest.approx(0.5 * (1.0 + 0.0 + 1.75) / 4)


@pytest.mark.parametrize(("d2", "expected"), [(0.99, 0.5 * 0.01), (1.0, 0.0), (1.01, 0.0)])
def test_hinge_at_the_margin(d2: float, expected: float) -> None:
    f1 = torch.zeros(1, 2)
    f2 = torch.tensor([[d2**0.5, 0.0]])
    _, terms = contrastive_loss(f1, f2, torch.tensor([1]), margin=1.0)
    assert terms["L_neg"] == pytest.approx(expected, abs=1e-7)
    assert terms["L_pos"] == 0.0


def test_gradients_pull_same_pairs_and_push_different_pairs_inside_the_margin() -> None:
    f1 = torch.zeros(3, 2)
    f2 = torch.tensor([[0.3, 0.4], [0.3, 0.4], [1.0, 1.0]], requires_grad=True)
    total, _ = contrastive_loss(f1, f2, torch.tensor([0, 1, 1]), margin=1.0)
    total.backward()
    grad = f2.grad
    # d/df2 of 1/2 |f2|^2 / 3 = f2 / 3 (same); of 1/2 (1 - |f2|^2) / 3 = -f2 / 3 (different)
    assert torch.allclose(grad[0], torch.tensor([0.1, 0.4 / 3]))
    assert torch.allclose(grad[1], -torch.tensor([0.1, 0.4 / 3]))
    assert torch.equal(grad[2], torch.zeros(2))  # beyond the margin: no push


def test_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="y must be"):
        contrastive_loss(torch.zeros(2, 2), torch.zeros(2, 2), torch.zeros(3), margin=1.0)
