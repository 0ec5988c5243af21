"""Default boxes, box coder, theta coding and matcher of the SSD grasp detector."""

import math

import pytest
import torch

from siamgrasp.errors import ConfigError
from siamgrasp.models.ssd.anchors import anchors_per_location, cxcywh_to_xyxy, default_boxes
from siamgrasp.models.ssd.box_coder import (
    decode_loc,
    decode_theta,
    encode_loc,
    encode_theta,
    match_anchors,
    rotated_envelope_xyxy,
)
from siamgrasp.models.ssd.config import SSDConfig

# 32 px input -> stride-8 map of 4x4, then 2x2; scales 0.2, 0.5 (+0.9 for s'_k).
TINY = SSDConfig.of(input_size=32, anchor_scales=(0.2, 0.5, 0.9), aspect_ratios=((2.0,), ()))


def test_tiny_default_boxes_match_hand_computed_values() -> None:
    anchors = default_boxes(TINY)
    assert TINY.arch.feature_map_sizes == (4, 2)
    assert anchors_per_location(TINY) == [4, 2]
    assert anchors.shape == (4 * 4 * 4 + 2 * 2 * 2, 4)
    r2 = math.sqrt(2.0)
    expected_first_cell = [
        (0.125, 0.125, 0.2, 0.2),  # s_k
        (0.125, 0.125, math.sqrt(0.1), math.sqrt(0.1)),  # sqrt(s_k s_k+1)
        (0.125, 0.125, 0.2 * r2, 0.2 / r2),  # ratio 2
        (0.125, 0.125, 0.2 / r2, 0.2 * r2),  # ratio 1/2
    ]
    assert torch.allclose(anchors[:4], torch.tensor(expected_first_cell), atol=1e-6)
    # Cells run x fastest: anchor 4 is cell (x=1, y=0), anchor 16 is cell (x=0, y=1).
    assert torch.allclose(anchors[4, :2], torch.tensor([0.375, 0.125]))
    assert torch.allclose(anchors[16, :2], torch.tensor([0.125, 0.375]))
    # Second map starts at 64: cells of 0.5, shapes 0.5 and sqrt(0.45).
    assert torch.allclose(anchors[64], torch.tensor([0.25, 0.25, 0.5, 0.5]))
    assert torch.allclose(anchors[67], torch.tensor([0.75, 0.25, math.sqrt(0.45), math.sqrt(0.45)]))
    assert torch.allclose(anchors[70], torch.tensor([0.75, 0.75, 0.5, 0.5]))


def test_ssd300_has_8732_default_boxes_with_sizes_clipped_to_the_image() -> None:
    cfg = SSDConfig.ssd300()
    anchors = default_boxes(cfg)
    assert anchors.shape == (
        8732,
        4,
    )  # SSD300's count: 38^2*4 + 19^2*6 + 10^2*6 + 5^2*6 + 3^2*4 + 4
    last = anchors[-4:]  # the 1x1 map: 0.87, sqrt(0.87*1.05), 0.87*sqrt2 -> clipped to 1
    assert torch.allclose(last[:, :2], torch.full((4, 2), 0.5))
    assert torch.allclose(last[1, 2], torch.tensor(math.sqrt(0.87 * 1.05)))
    assert float(last[2, 2]) == 1.0 and math.isclose(
        float(last[2, 3]), 0.87 / math.sqrt(2), rel_tol=1e-6
    )


def test_config_rejects_mismatched_anchor_settings() -> None:
    with pytest.raises(ConfigError, match="anchor_scales"):
        SSDConfig.of(anchor_scales=(0.1, 0.2))
    with pytest.raises(ConfigError, match="input_size must be 300"):
        SSDConfig.of(backbone="vgg16", input_size=128)
    with pytest.raises(ConfigError, match="backbone"):
        SSDConfig.of(backbone="resnet")


def test_backbone_defaults_resolve_in_post_init() -> None:
    assert SSDConfig.of(backbone="vgg16") == SSDConfig.ssd300()
    assert (
        SSDConfig.ssd300().arch.input_size == 300
        and len(SSDConfig.ssd300().arch.anchor_scales) == 7
    )
    small = SSDConfig()
    assert small.arch.input_size == 128 and small.arch.feature_map_sizes == (16, 8, 4, 2)
    assert SSDConfig.of(input_size=96).arch.feature_map_sizes == (12, 6, 3, 2)


def test_config_round_trips_through_a_dict() -> None:
    cfg = SSDConfig.ssd300(lr=3e-4, potential_alpha=False)
    assert SSDConfig.from_dict(cfg.to_dict()) == cfg


def test_loc_coding_round_trip_and_hand_value() -> None:
    anchors = torch.tensor([[0.5, 0.5, 0.2, 0.1], [0.2, 0.7, 0.3, 0.3]])
    boxes = torch.tensor([[0.52, 0.47, 0.4, 0.05], [0.25, 0.6, 0.1, 0.45]])
    offsets = encode_loc(boxes, anchors, (0.1, 0.2))
    # Box 0: (0.02 / (0.1*0.2), -0.03 / (0.1*0.1), log 2 / 0.2, log 0.5 / 0.2)
    expected = torch.tensor([1.0, -3.0, math.log(2) / 0.2, math.log(0.5) / 0.2])
    assert torch.allclose(offsets[0], expected, atol=1e-5)
    assert torch.allclose(decode_loc(offsets, anchors, (0.1, 0.2)), boxes, atol=1e-6)


def test_theta_coding_round_trip_and_mod_pi_symmetry() -> None:
    theta = torch.linspace(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3, 37)
    assert torch.allclose(decode_theta(encode_theta(theta)), theta, atol=1e-5)
    # theta and theta + pi are the same grasp: same code.
    assert torch.allclose(encode_theta(theta), encode_theta(theta + math.pi), atol=1e-5)
    # Decoding ignores the scale of the code, and lands in (-pi/2, pi/2].
    assert torch.allclose(decode_theta(3.0 * encode_theta(theta)), theta, atol=1e-5)
    assert math.isclose(float(decode_theta(torch.tensor([0.0, -1.0]))), math.pi / 2, rel_tol=1e-6)
    # Hand value: theta = pi/8 -> (sin pi/4, cos pi/4).
    code = encode_theta(torch.tensor(math.pi / 8))
    assert torch.allclose(code, torch.tensor([math.sqrt(0.5), math.sqrt(0.5)]), atol=1e-6)


def test_envelope_of_a_rotated_box() -> None:
    boxes = torch.tensor([[0.5, 0.5, 0.4, 0.1, 0.0], [0.5, 0.5, 0.4, 0.1, math.pi / 2]])
    env = rotated_envelope_xyxy(boxes)
    assert torch.allclose(env[0], torch.tensor([0.3, 0.45, 0.7, 0.55]), atol=1e-6)
    assert torch.allclose(env[1], torch.tensor([0.45, 0.3, 0.55, 0.7]), atol=1e-6)
    diag = rotated_envelope_xyxy(torch.tensor([[0.0, 0.0, 2.0, 0.0, math.pi / 4]]))[0]
    half = math.sqrt(0.5)
    assert torch.allclose(diag, torch.tensor([-half, -half, half, half]), atol=1e-6)


def test_matcher_uses_the_envelope_and_always_keeps_the_best_anchor() -> None:
    anchors = torch.tensor(
        [
            [0.5, 0.5, 0.4, 0.1],  # wide: matches the unrotated box
            [0.5, 0.5, 0.1, 0.4],  # tall: matches the box turned by 90 deg
            [0.5, 0.5, 0.38, 0.1],  # nearly the wide one: IoU 0.95
            [0.1, 0.1, 0.1, 0.1],  # far away
        ]
    )
    gt = torch.tensor([[0.5, 0.5, 0.4, 0.1, 0.0], [0.5, 0.5, 0.4, 0.1, math.pi / 2]])
    positive = match_anchors(gt, anchors, iou_threshold=0.5)
    assert positive.tolist() == [[True, False, True, False], [False, True, False, False]]
    # A tiny box far from everything still gets its best anchor (here the far one).
    lonely = torch.tensor([[0.1, 0.1, 0.01, 0.01, 0.0]])
    assert match_anchors(lonely, anchors, 0.5).tolist() == [[False, False, False, True]]
    assert cxcywh_to_xyxy(anchors[3]).tolist() == pytest.approx([0.05, 0.05, 0.15, 0.15])
