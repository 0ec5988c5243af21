"""SN training: determinism, divergence, and a learning check on synthetic camera-2 images."""

import dataclasses

import numpy as np
import pytest
import torch
from synthetic_side import SyntheticSideCamera, side_images

from siamgrasp.errors import DatasetError, TrainingDiverged
from siamgrasp.models.grasp_score import ScoreConfig, ranking_figures
from siamgrasp.models.siamese import SiameseConfig, SiameseNet
from siamgrasp.models.sn_training import (
    collapsed,
    pretrain,
    pretrain_from_inits,
    score_images,
    train_on_trials,
    unless_collapsed,
)
from siamgrasp.models.teaching import calibrate

torch.set_num_threads(1)
CAMERA = SyntheticSideCamera(size=96)


def _presamples(seed: int, n: int = 15) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n optimum pre-samples (|offset| < 0.3 cm) and n slightly sub-optimal (1.5-3 cm)."""
    rng = np.random.default_rng(seed)
    offsets = np.r_[rng.uniform(-0.3, 0.3, n), rng.choice([-1, 1], n) * rng.uniform(1.5, 3, n)]
    flags = np.r_[np.ones(n, bool), np.zeros(n, bool)]
    return side_images(offsets, CAMERA, seed + 1), flags, offsets


def _state_bytes(net: SiameseNet) -> bytes:
    return b"".join(t.numpy().tobytes() for t in net.state_dict().values())


def _small_run(seed: int, precision: str = "auto") -> SiameseNet:
    cfg = SiameseConfig(
        input_size=32, batch_pairs=8, pretrain_steps=4, train_steps=4, train_precision=precision
    )
    images, flags, _ = _presamples(0, n=4)
    trials = side_images(np.array([-4.0, -1.0, 0.5, 2.0, 4.5]), CAMERA, 9)
    teaching = calibrate(images[flags], images[~flags])
    net = SiameseNet(cfg, seed=0)
    pretrain(net, images, flags, cfg, seed)
    train_on_trials(net, images, flags, trials, teaching, cfg, seed)
    return net


def test_training_is_deterministic_for_a_seed() -> None:
    first, again, other = _small_run(1), _small_run(1), _small_run(2)
    assert _state_bytes(first) == _state_bytes(again)
    assert _state_bytes(first) != _state_bytes(other)
    assert _state_bytes(first) != _state_bytes(SiameseNet(first.cfg, seed=0))  # it trained


def test_each_precision_is_deterministic_and_bf16_is_its_own_arithmetic() -> None:
    fp32, bf16 = _small_run(1, "fp32"), _small_run(1, "bf16")
    assert _state_bytes(bf16) == _state_bytes(_small_run(1, "bf16"))
    assert _state_bytes(fp32) == _state_bytes(_small_run(1, "fp32"))
    assert _state_bytes(fp32) != _state_bytes(bf16)  # autocast ran the forward pass in bf16
    assert all(p.dtype == torch.float32 for p in bf16.parameters())  # weights stay fp32


# Uncentred (`centre_inputs=False`), this pre-training from init 3 puts every
# pre-sample at one point and from init 0 does not.
UNCENTRED = SiameseConfig(batch_pairs=16, pretrain_steps=30, train_steps=30, centre_inputs=False)
COLLAPSING_INIT, SEPARATING_INIT = 3, 0


def test_pretraining_tries_the_next_initialisation_when_it_collapses() -> None:
    images, flags, _ = _presamples(0, n=8)
    alone, tried = pretrain_from_inits(images, flags, UNCENTRED, [COLLAPSING_INIT], 0)
    assert tried == 1 and collapsed(alone, images, UNCENTRED)  # all tried: the last, collapsed
    net, tried = pretrain_from_inits(
        images, flags, UNCENTRED, [COLLAPSING_INIT, SEPARATING_INIT], 0
    )
    assert tried == 2 and not collapsed(net, images, UNCENTRED)
    direct = SiameseNet(UNCENTRED, seed=SEPARATING_INIT)
    pretrain(direct, images, flags, UNCENTRED, 0)
    assert _state_bytes(net) == _state_bytes(direct)
    assert pretrain_from_inits(images, flags, UNCENTRED, [SEPARATING_INIT, 9], 0)[1] == 1


def test_an_update_that_collapses_the_feature_space_is_refused() -> None:
    images, flags, _ = _presamples(0, n=8)
    trials = side_images(np.array([-4.0, -1.0, 0.5, 2.0, 4.5]), CAMERA, 9)
    teaching = calibrate(images[flags], images[~flags])
    net = pretrain_from_inits(images, flags, UNCENTRED, [SEPARATING_INIT], 0)[0]
    before = _state_bytes(net)
    hot = dataclasses.replace(UNCENTRED, lr=1e-2)  # steps this large kill every ReLU

    def update(cfg: SiameseConfig) -> list[dict[str, float]]:
        return train_on_trials(net, images, flags, trials, teaching, cfg, 1)

    _, kept = unless_collapsed(net, images, UNCENTRED, lambda: update(hot))
    assert not kept and _state_bytes(net) == before
    _, kept = unless_collapsed(net, images, UNCENTRED, lambda: update(UNCENTRED))
    assert kept and _state_bytes(net) != before and not collapsed(net, images, UNCENTRED)


def test_huge_learning_rate_raises_training_diverged() -> None:
    cfg = SiameseConfig(input_size=32, batch_pairs=8, pretrain_steps=20, lr=1e30)
    images, flags, _ = _presamples(0, n=4)
    with pytest.raises(TrainingDiverged, match=r"SN (loss became nan at step \d+|weight)"):
        pretrain(SiameseNet(cfg), images, flags, cfg, seed=0)


def test_training_needs_both_pre_sample_groups() -> None:
    cfg = SiameseConfig(input_size=32, pretrain_steps=1)
    images, flags, _ = _presamples(0, n=3)
    with pytest.raises(DatasetError, match="at least 2 optimum and 1 sub-optimum"):
        pretrain(SiameseNet(cfg), images, np.ones(len(flags), bool), cfg, seed=0)


def test_score_images_shapes_and_norm() -> None:
    cfg = SiameseConfig(input_size=32)
    images, flags, _ = _presamples(0, n=3)
    S, D = score_images(SiameseNet(cfg), images, images[flags], cfg, ScoreConfig(norm="minmax"))
    assert S.shape == D.shape == (6,)
    assert S.max() == 1.0 and S.min() == 0.0 and (D >= 0).all()
    S_empty, _ = score_images(SiameseNet(cfg), images[:0], images[flags], cfg)
    assert S_empty.shape == (0,)


def test_scores_rank_synthetic_grasps_by_their_offset() -> None:
    """Pre-train on pre-samples, train on trials labelled by pixel differences, then S of
    unseen images must fall with |offset| (Spearman <= -0.6) and find offsets < 1 cm."""
    cfg = SiameseConfig(input_size=32, batch_pairs=16, pretrain_steps=100, train_steps=200)
    images, flags, _ = _presamples(0)
    teaching = calibrate(images[flags], images[~flags])
    assert teaching.balanced_accuracy == 1.0
    rng = np.random.default_rng(5)
    trials = side_images(rng.uniform(-5, 5, 60), CAMERA, 6)
    test_offsets = rng.uniform(-5, 5, 80)
    test_images = side_images(test_offsets, CAMERA, 7)
    net = SiameseNet(cfg, seed=0)
    pretrain(net, images, flags, cfg, seed=0)
    history = train_on_trials(net, images, flags, trials, teaching, cfg, seed=0)
    assert len(history) == 200 and 0.0 < np.mean([h["frac_different"] for h in history]) < 1.0
    S, _ = score_images(net, test_images, images[flags], cfg)
    figures = ranking_figures(S, np.abs(test_offsets), np.abs(test_offsets) < 1.0)
    assert figures["spearman"] <= -0.6, figures
    assert figures["roc_auc"] >= 0.85, figures
