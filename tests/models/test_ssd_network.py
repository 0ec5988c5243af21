"""Network outputs, post-processing, golden outputs, checkpoints and batch-1 prediction."""

import math
import time

import cv2
import numpy as np
import pytest
import torch

from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.models.checkpoint import save_checkpoint
from siamgrasp.models.ssd import (
    SSDConfig,
    SSDOutput,
    build_ssd,
    detect,
    load_ssd,
    predict,
    save_ssd,
)
from siamgrasp.models.ssd.anchors import default_boxes
from siamgrasp.models.ssd.box_coder import encode_theta
from siamgrasp.models.ssd.network import count_parameters, images_to_tensor

torch.set_num_threads(1)

GOLDEN_CFG = SSDConfig.of(width=4, input_size=64, conf_threshold=0.0, max_candidates=3)
GOLDEN_SEED = 1234
GOLDEN_ANCHORS = [0, 97, 300, 379]
# Recorded from build_ssd(GOLDEN_CFG, 1234) on _golden_image() (eval mode).
GOLDEN_RAW = {
    "loc": [
        [0.001652, 0.003051, -0.010765, 0.004398],
        [0.004511, -0.005821, 0.000315, -0.017285],
        [0.006947, -0.002622, -0.006221, 0.002244],
        [0.000467, 0.000236, 0.000107, 0.001069],
    ],
    "conf_logits": [[0.004639, -0.004973], [0.003822, 0.005303], [-0.00568, 0.024303],
                    [-9.3e-05, -0.000188]],
    "theta": [[-0.001016, -0.014417], [-0.00324, -0.002439], [0.001132, 0.013528],
              [-6.1e-05, 0.000394]],
    "s_logit": [-0.001791, 0.002869, -0.011233, -6.6e-05],
}  # fmt: skip
GOLDEN_CANDIDATES = [  # box (cx, cy, w, h, theta) in the 150x150 image, conf, s
    # the 3 most confident boxes after NMS, by p(grasp) (the default order)
    ([140.19846, 83.78594, 21.13695, 21.13566, -1.09767], 0.509777, 0.506228),
    ([140.20593, 102.59069, 21.19874, 21.12097, -1.53498], 0.509405, 0.496826),
    ([93.22042, 55.72923, 17.32446, 51.80720, 0.71746], 0.509041, 0.503254),
]


def _golden_image() -> np.ndarray:
    image = np.zeros((150, 150, 3), np.uint8)
    image[:] = (180, 170, 150)
    cv2.rectangle(image, (20, 30), (70, 50), (30, 90, 200), -1)
    cv2.circle(image, (110, 100), 22, (200, 40, 40), -1)
    cv2.line(image, (10, 140), (140, 70), (20, 20, 20), 5)
    return image


def test_small_backbone_output_shapes_and_size() -> None:
    cfg = SSDConfig()
    model = build_ssd(cfg, seed=0)
    assert 1_000_000 < count_parameters(model) < 2_000_000
    for mode in (model.train, model.eval):  # tensors in every mode
        mode()
        out = model(torch.rand(2, 3, 128, 128))
        assert isinstance(out, SSDOutput)
        a = model.anchors.shape[0]
        assert a == 16 * 16 * 4 + 8 * 8 * 6 + 4 * 4 * 6 + 2 * 2 * 4
        assert out.loc.shape == (2, a, 4) and out.conf_logits.shape == (2, a, 2)
        assert out.theta.shape == (2, a, 2) and out.s_logit.shape == (2, a)
    with pytest.raises(ValueError, match="expected images"):
        model(torch.rand(1, 3, 96, 96))


def test_vgg16_ssd300_forward_shapes() -> None:
    cfg = SSDConfig.ssd300()
    model = build_ssd(cfg, seed=0).eval()
    assert 20_000_000 < count_parameters(model) < 30_000_000
    start = time.perf_counter()
    with torch.no_grad():
        out = model(torch.rand(1, 3, 300, 300))
    assert time.perf_counter() - start < 30.0  # one forward; the benchmark times it properly
    assert out.loc.shape == (1, 8732, 4) and out.conf_logits.shape == (1, 8732, 2)
    assert out.theta.shape == (1, 8732, 2) and out.s_logit.shape == (1, 8732)
    assert torch.isfinite(out.loc).all()


def test_same_seed_same_weights_other_seed_other_weights() -> None:
    a = build_ssd(GOLDEN_CFG, 3).state_dict()
    b = build_ssd(GOLDEN_CFG, 3).state_dict()
    c = build_ssd(GOLDEN_CFG, 4).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_golden_outputs_of_a_seeded_tiny_model() -> None:
    model = build_ssd(GOLDEN_CFG, GOLDEN_SEED).eval()
    with torch.no_grad():
        out = model(images_to_tensor([_golden_image()], GOLDEN_CFG.arch.input_size))
    for name, expected in GOLDEN_RAW.items():
        got = getattr(out, name)[0, GOLDEN_ANCHORS].tolist()
        assert np.allclose(got, expected, rtol=1e-3, atol=2e-6), name
    candidates = predict(model, _golden_image(), GOLDEN_CFG)
    assert len(candidates) == 3
    for cand, (box, conf, s) in zip(candidates, GOLDEN_CANDIDATES, strict=True):
        assert list(cand.box) == pytest.approx(box, abs=1e-4)
        assert cand.conf == pytest.approx(conf, abs=1e-4)
        assert cand.s == pytest.approx(s, abs=1e-4)


def test_detect_decodes_suppresses_and_ranks_by_s() -> None:
    cfg = SSDConfig.of(
        input_size=32,
        anchor_scales=(0.2, 0.5, 0.9),
        aspect_ratios=((2.0,), ()),
        conf_threshold=0.2,
        nms_iou=0.3,
        rank_by="s",
    )
    anchors = default_boxes(cfg)  # anchor 0: (0.125, 0.125, 0.2, 0.2); 1: same centre, 0.316
    a = anchors.shape[0]
    conf = torch.zeros(1, a, 2)
    conf[..., 0] = 5.0  # background everywhere ...
    for index, logit in {0: 3.0, 1: 2.0, 66: 1.0, 20: -3.0}.items():
        conf[0, index] = torch.tensor([0.0, logit])  # ... p(grasp) = sigmoid(logit) here
    theta = encode_theta(torch.full((1, a), 0.3))
    s_logit = torch.zeros(1, a)
    s_logit[0, 66] = 2.0  # the best s, although a lower p(grasp) than anchor 0
    output = SSDOutput(torch.zeros(1, a, 4), conf, theta, s_logit)
    dets = detect(output, anchors, cfg, (300, 300))[0]
    # Anchor 1 shares anchor 0's centre (envelope IoU 0.4 > 0.3): suppressed by NMS; anchor 20
    # has p(grasp) 0.047 < 0.2. Left: anchor 66 (best s) then anchor 0.
    assert len(dets.boxes) == 2
    # Anchor 66: cell (x=0.75, y=0.25) of the 2x2 map, size 0.5 -> 0.75*300-0.5 = 224.5 px.
    assert dets.boxes[0] == pytest.approx([224.5, 74.5, 150.0, 150.0, 0.3], abs=1e-4)
    assert dets.boxes[1] == pytest.approx([37.0, 37.0, 60.0, 60.0, 0.3], abs=1e-4)
    assert dets.s.tolist() == pytest.approx([1 / (1 + math.exp(-2.0)), 0.5])
    assert dets.conf.tolist() == pytest.approx([1 / (1 + math.exp(-1.0)), 1 / (1 + math.exp(-3.0))])
    # A candidate pool of the most confident box: s orders only the pool.
    pooled = cfg.replace(candidate_pool=1)
    assert detect(output, anchors, pooled, (300, 300))[0].conf.tolist() == pytest.approx(
        [1 / (1 + math.exp(-3.0))]
    )
    by_conf = detect(output, anchors, cfg.replace(rank_by="conf"), (300, 300))[0]
    assert by_conf.boxes[0] == pytest.approx(dets.boxes[1])
    # A 150 px original halves the pixel boxes (edges aligned: (37 + 0.5) / 2 - 0.5 = 18.25).
    small = detect(output, anchors, cfg, (150, 150))[0]
    assert small.boxes[1] == pytest.approx([18.25, 18.25, 30.0, 30.0, 0.3], abs=1e-4)
    # Nothing above the threshold: no candidates (Algorithm 1 then tries random poses).
    strict = cfg.replace(conf_threshold=0.99)
    assert detect(output, anchors, strict, (300, 300))[0].candidates() == []


def test_checkpoint_round_trip_gives_identical_predictions(tmp_path) -> None:
    cfg = GOLDEN_CFG.replace(lr=2e-4, potential_alpha=False)
    model = build_ssd(cfg, 5)
    save_ssd(tmp_path / "ckpt", model, cfg, extra={"iterations": 0})
    assert not list((tmp_path / "ckpt").glob("*.pt")) and not list(
        (tmp_path / "ckpt").glob("*.pkl")
    )
    loaded, loaded_cfg = load_ssd(tmp_path / "ckpt")
    assert loaded_cfg == cfg
    image = _golden_image()
    assert predict(loaded, image, cfg) == predict(model, image, cfg)
    # Another model kind, or weights of another architecture, are refused in one line.
    save_checkpoint(tmp_path / "other", model.state_dict(), {"model": "siamese"})
    with pytest.raises(DatasetError, match="not a grasp-ssd"):
        load_ssd(tmp_path / "other")
    bigger = cfg.replace(width=8)
    save_checkpoint(
        tmp_path / "bad", model.state_dict(), {"model": "grasp-ssd", "ssd": bigger.to_dict()}
    )
    with pytest.raises(DatasetError, match="the config needs"):
        load_ssd(tmp_path / "bad")


def test_predict_restores_the_training_mode_and_checks_the_architecture() -> None:
    model = build_ssd(GOLDEN_CFG, 0).train()
    predict(model, _golden_image(), GOLDEN_CFG.replace(nms_iou=0.3))
    assert model.training
    with pytest.raises(ConfigError, match="another architecture"):
        predict(model, _golden_image(), GOLDEN_CFG.replace(width=8))


def test_rotated_nms_keeps_another_angle_at_the_same_place() -> None:
    from siamgrasp.models.ssd.postprocess import _nms

    # Normalised (cx, cy, w, h, theta): two thin boxes at one centre at +-45 deg (the same
    # axis-aligned envelope), a third nearly the first (suppressed by both), a fourth elsewhere.
    boxes = torch.tensor(
        [
            [0.5, 0.5, 0.3, 0.06, math.radians(45.0)],
            [0.5, 0.5, 0.3, 0.06, math.radians(-45.0)],
            [0.51, 0.5, 0.3, 0.06, math.radians(47.0)],
            [0.2, 0.2, 0.3, 0.06, 0.0],
        ]
    )
    scores = torch.tensor([0.9, 0.8, 0.7, 0.6])
    envelope = SSDConfig.of(nms_iou=0.45)
    rotated = envelope.replace(nms="rotated")
    assert _nms(boxes, scores, envelope).tolist() == [0, 3]
    assert _nms(boxes, scores, rotated).tolist() == [0, 1, 3]
