"""Training: determinism, divergence, continued (online) training, and learning on bars."""

import math

import cv2
import numpy as np
import pytest
import torch

from siamgrasp.errors import DatasetError, TrainingDiverged
from siamgrasp.models.ssd import (
    GraspSample,
    SSDConfig,
    SSDTrainer,
    build_ssd,
    load_ssd,
    predict,
    save_ssd,
    train_ssd,
)
from siamgrasp.models.ssd.geometry import angle_difference
from siamgrasp.models.ssd.training import prepare_samples

torch.set_num_threads(1)

TINY = SSDConfig.of(width=4, input_size=64, batch_size=4)


def bar_sample(rng: np.random.Generator, size: int = 128) -> GraspSample:
    """A dark bar (44 x 9 px) at a random place and angle; the grasp box sits across it."""
    image = np.full((size, size, 3), (200, 190, 170), np.uint8)
    cx, cy = rng.uniform(30, size - 30, 2)
    phi = rng.uniform(-math.pi / 2, math.pi / 2)  # the bar's long axis
    corners = cv2.boxPoints(((cx, cy), (44, 9), math.degrees(phi)))
    cv2.fillPoly(image, [np.round(corners * 16).astype(np.int32)], (40, 60, 160), cv2.LINE_AA, 4)
    # The gripper closes across the bar: its w axis is perpendicular to the bar.
    theta = (phi + math.pi) % math.pi - math.pi / 2
    return GraspSample(image, np.array([cx, cy, 22.0, 10.0, theta]), 1.0, 1)


def bar_set(seed: int, n: int, size: int = 128) -> list[GraspSample]:
    rng = np.random.default_rng(seed)
    return [bar_sample(rng, size) for _ in range(n)]


def test_same_seed_gives_identical_weights_and_losses() -> None:
    samples = bar_set(0, 6, size=80)
    runs = []
    for _ in range(2):
        model = build_ssd(TINY, seed=1)
        history = train_ssd(model, samples, TINY, iterations=3, seed=9)
        runs.append((model.state_dict(), history))
    (a, ha), (b, hb) = runs
    assert ha == hb and [h["iteration"] for h in ha] == [1.0, 2.0, 3.0]
    assert all(torch.equal(a[k], b[k]) for k in a)
    other = build_ssd(TINY, seed=1)
    train_ssd(other, samples, TINY, iterations=3, seed=10)
    assert not all(torch.equal(a[k], other.state_dict()[k]) for k in a)


def test_batches_drawn_beside_the_steps_are_the_batches_drawn_before_each() -> None:
    """`train` draws batch k+1 in a second thread during step k: the same weights and losses
    as drawing each batch just before its step, and the stream continues across calls."""
    samples = bar_set(2, 5, size=80)
    threaded, sequential = (SSDTrainer(build_ssd(TINY, seed=1), TINY, seed=4) for _ in "ab")
    history = threaded.train(samples, 3) + threaded.train(samples, 0) + threaded.train(samples, 2)
    prepared = prepare_samples(samples, TINY.arch.input_size)
    expected = [sequential.step(sequential.draw_batch(prepared)) for _ in range(5)]
    assert history == expected
    a, b = threaded.model.state_dict(), sequential.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_training_continues_a_run_and_a_loaded_checkpoint(tmp_path) -> None:
    samples = bar_set(1, 5, size=80)
    one_go = SSDTrainer(build_ssd(TINY, 2), TINY, seed=3)
    one_go.train(samples, 4)
    in_parts = SSDTrainer(build_ssd(TINY, 2), TINY, seed=3)
    in_parts.train(samples, 2)
    in_parts.train(samples, 2)  # Algorithm 1: train, collect, train again on the same run
    assert in_parts.iteration == 4
    a, b = one_go.model.state_dict(), in_parts.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    save_ssd(tmp_path / "c", in_parts.model, TINY)
    loaded, cfg = load_ssd(tmp_path / "c")
    before = {k: v.clone() for k, v in loaded.state_dict().items()}
    history = train_ssd(loaded, samples + bar_set(2, 2, size=80), cfg, iterations=2, seed=4)
    assert len(history) == 2 and all(math.isfinite(h["loss"]) for h in history)
    assert not torch.equal(
        before["loc_head.convs.0.weight"], loaded.state_dict()["loc_head.convs.0.weight"]
    )


def test_nan_loss_raises_training_diverged_without_applying_the_step() -> None:
    model = build_ssd(TINY, 0)
    with torch.no_grad():
        model.conf_head.convs[0].bias[0] = float("nan")
    before = model.loc_head.convs[0].weight.clone()
    with pytest.raises(TrainingDiverged, match="iteration 1"):
        train_ssd(model, bar_set(0, 2, size=64), TINY, iterations=1, seed=0)
    assert torch.equal(before, model.loc_head.convs[0].weight)


def test_malformed_samples_are_refused() -> None:
    good = bar_set(0, 1, size=64)[0]
    model = build_ssd(TINY, 0)
    with pytest.raises(DatasetError, match="at least one"):
        train_ssd(model, [], TINY, 1, 0)
    with pytest.raises(DatasetError, match="S must be"):
        train_ssd(model, [good._replace(score=1.5)], TINY, 1, 0)
    with pytest.raises(DatasetError, match="K must be"):
        train_ssd(model, [good._replace(n_objects=0)], TINY, 1, 0)
    with pytest.raises(DatasetError, match="uint8"):
        train_ssd(model, [good._replace(image=good.image.astype(np.float32))], TINY, 1, 0)


def test_loss_halves_within_a_short_run() -> None:
    cfg = SSDConfig.of(width=8, batch_size=8)
    model = build_ssd(cfg, seed=0)
    history = train_ssd(model, bar_set(3, 20), cfg, iterations=80, seed=0)
    first = np.mean([h["loss"] for h in history[:3]])
    last = np.mean([h["loss"] for h in history[-10:]])
    assert last < 0.5 * first, (first, last)


def test_small_ssd_learns_to_grasp_bars_on_held_out_images() -> None:
    cfg = SSDConfig.of(width=16)
    model = build_ssd(cfg, seed=0)
    train_ssd(model, bar_set(0, 20), cfg, iterations=180, seed=0)
    held_out = bar_set(100, 20)  # other seeds than the training images
    hits = 0
    for sample in held_out:
        candidates = predict(model, sample.image, cfg)
        if not candidates:
            continue
        top = np.array(candidates[0].box)
        offset = float(np.hypot(*(top[:2] - sample.box[:2])))
        angle = math.degrees(float(angle_difference(top[4], sample.box[4])))
        hits += offset < 3.0 and angle < 10.0
    assert hits >= 17, hits  # measured: 20 of 20 for model seeds 0 and 1 (25-40 s)


def test_config_validates_training_settings() -> None:
    with pytest.raises(Exception, match="batch_size"):
        TINY.replace(batch_size=0)
    with pytest.raises(Exception, match="neg_pos_ratio"):
        TINY.replace(neg_pos_ratio=0)


def test_saved_optimizer_state_continues_adam_exactly(tmp_path) -> None:
    """A checkpoint with its Adam state continues training as if it had never stopped."""
    from siamgrasp.models.ssd.checkpoint import load_optimizer_state
    from siamgrasp.models.ssd.training import prepare_samples

    prepared = prepare_samples(bar_set(3, 6, size=80), TINY.arch.input_size)
    model = build_ssd(TINY, seed=2)
    trainer = SSDTrainer(model, TINY, seed=4)
    trainer.train(bar_set(3, 6, size=80), 2)
    save_ssd(tmp_path / "ckpt", model, TINY, optimizer=trainer.optimizer)
    batch = trainer.draw_batch(prepared)
    trainer.step(batch)  # the uninterrupted run's third step

    loaded, _ = load_ssd(tmp_path / "ckpt")
    state = load_optimizer_state(tmp_path / "ckpt")
    assert state is not None and int(state[0]["step"]) == 2
    SSDTrainer(loaded, TINY, seed=0, optimizer_state=state).step(batch)
    fresh, _ = load_ssd(tmp_path / "ckpt")
    SSDTrainer(fresh, TINY, seed=0).step(batch)  # a fresh Adam: another first step
    expected = model.state_dict()
    assert all(torch.equal(expected[k], loaded.state_dict()[k]) for k in expected)
    assert not all(torch.equal(expected[k], fresh.state_dict()[k]) for k in expected)


def test_optimizer_state_of_another_shape_is_refused(tmp_path) -> None:
    model = build_ssd(TINY, seed=2)
    trainer = SSDTrainer(model, TINY, seed=4)
    trainer.train(bar_set(3, 4, size=80), 1)
    state = trainer.optimizer.state_dict()["state"]
    state[0] = {**state[0], "exp_avg": torch.zeros(3)}
    with pytest.raises(DatasetError, match="optimizer state"):
        SSDTrainer(build_ssd(TINY, seed=2), TINY, seed=0, optimizer_state=state)


def test_bf16_training_is_deterministic_and_learns() -> None:
    cfg = TINY.replace(train_precision="bf16")
    samples = bar_set(0, 6, size=80)
    weights = []
    for _ in range(2):
        model = build_ssd(cfg, seed=1)
        history = train_ssd(model, samples, cfg, iterations=30, seed=9)
        weights.append(model.state_dict())
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert all(w.dtype == torch.float32 for w in weights[0].values() if w.is_floating_point())
    assert history[-1]["loss"] < history[0]["loss"]


def test_cosine_learning_rate_continues_across_checkpoints(tmp_path) -> None:
    """The schedule runs on the detector's iterations: trained 2 + 2 through a checkpoint, it
    ends with the weights of 4 uninterrupted steps; restarted at 0 it does not."""
    from siamgrasp.models.ssd.checkpoint import load_optimizer_state
    from siamgrasp.models.ssd.training import prepare_samples

    cfg = TINY.replace(lr_schedule="cosine", lr_horizon=4)
    prepared = prepare_samples(bar_set(3, 6, size=80), cfg.arch.input_size)
    whole = SSDTrainer(build_ssd(cfg, seed=2), cfg, seed=4)
    batches = [whole.draw_batch(prepared) for _ in range(4)]
    lr = cfg.train.lr
    expected_rates = [
        lr,
        lr * (1 + math.cos(math.pi / 4)) / 2,
        lr / 2,
        lr * (1 - math.cos(math.pi / 4)) / 2,
        0.0,
        0.0,
    ]
    assert [whole.learning_rate(i) for i in range(6)] == pytest.approx(expected_rates)
    for batch in batches:
        whole.step(batch)

    first = SSDTrainer(build_ssd(cfg, seed=2), cfg, seed=0)
    for batch in batches[:2]:
        first.step(batch)
    save_ssd(tmp_path / "ckpt", first.model, cfg, optimizer=first.optimizer)
    resumed = {}
    for done in (2, 0):  # continued where it stopped / restarted
        loaded, _ = load_ssd(tmp_path / "ckpt")
        state = load_optimizer_state(tmp_path / "ckpt")
        second = SSDTrainer(loaded, cfg, seed=0, optimizer_state=state, iterations_done=done)
        for batch in batches[2:]:
            second.step(batch)
        resumed[done] = loaded.state_dict()
    expected = whole.model.state_dict()
    assert all(torch.equal(expected[k], resumed[2][k]) for k in expected)
    assert not all(torch.equal(expected[k], resumed[0][k]) for k in expected)


def test_a_constant_rate_and_a_cosine_one_train_differently() -> None:
    samples = bar_set(0, 6, size=80)
    weights = {}
    for schedule in ("constant", "cosine"):
        cfg = TINY.replace(lr_schedule=schedule)
        model = build_ssd(cfg, seed=1)
        trainer = SSDTrainer(model, cfg, seed=9)
        trainer.train(samples, 4)
        # lr_horizon None: the schedule ends with the call
        assert trainer.learning_rate(4) == (cfg.train.lr if schedule == "constant" else 0.0)
        weights[schedule] = model.state_dict()
    assert not all(
        torch.equal(weights["constant"][k], weights["cosine"][k]) for k in weights["constant"]
    )
    with pytest.raises(Exception, match="lr_horizon"):
        TINY.replace(lr_schedule="cosine", lr_horizon=0)
    with pytest.raises(Exception, match="lr_schedule"):
        TINY.replace(lr_schedule="linear")
