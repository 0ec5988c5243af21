"""Augmentation keeps the grasp box on the pixels it covered; flips and turns map theta."""

import dataclasses
import math

import cv2
import numpy as np
import pytest

from siamgrasp.models.ssd.augment import _Draws, augment, colour_jitter
from siamgrasp.models.ssd.config import AugmentConfig
from siamgrasp.models.ssd.geometry import (
    angle_difference,
    box_corners,
    points_in_box,
    resize_matrix,
    transform_boxes,
)

SIZE = 96
BOX = np.array([30.0, 60.0, 36.0, 10.0, 0.4])  # off centre, elongated, turned by 0.4 rad
OFF = AugmentConfig(
    hflip_prob=0.0, vflip_prob=0.0, rot90=False, max_rotation_deg=0.0,
    brightness=0.0, contrast=0.0, channel_gain=0.0,
)  # fmt: skip


def _bar_image(box: np.ndarray) -> np.ndarray:
    """A light image with a dark bar filling the box shrunk by one pixel on each side."""
    image = np.full((SIZE, SIZE, 3), 210, np.uint8)
    inner = np.array([*box[:2], box[2] - 2.0, box[3] - 2.0, box[4]])
    cv2.fillPoly(image, [np.round(box_corners(inner)).astype(np.int32)], (20, 30, 40))
    return image


def _bar_pixels(image: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(image.mean(axis=2) < 110)
    return np.column_stack([xs, ys]).astype(np.float64)


@pytest.mark.parametrize("seed", range(12))
def test_augmented_bar_stays_inside_the_augmented_box(seed: int) -> None:
    image = _bar_image(BOX)
    before = _bar_pixels(image)
    cfg = AugmentConfig(max_rotation_deg=15.0)
    out, box = augment(image, BOX, np.random.default_rng(seed), cfg)
    after = _bar_pixels(out)
    assert out.shape == image.shape and out.dtype == np.uint8
    assert box[2:4] == pytest.approx(BOX[2:4])  # rigid motions keep the size
    # Every bar pixel lies in the new box (1 px for interpolation), and the bar still fills it.
    assert points_in_box(after, box, margin=1.0).all()
    assert abs(len(after) - len(before)) < 0.1 * len(before)


def test_horizontal_and_vertical_flips_map_theta() -> None:
    image = _bar_image(BOX)
    rng = np.random.default_rng(0)
    hflip = dataclasses.replace(OFF, hflip_prob=1.0)
    out, box = augment(image, BOX, rng, hflip)
    assert np.array_equal(out, image[:, ::-1])
    assert box == pytest.approx([SIZE - 1 - 30.0, 60.0, 36.0, 10.0, math.pi - 0.4 - math.pi])
    vflip = dataclasses.replace(OFF, vflip_prob=1.0)
    out, box = augment(image, BOX, rng, vflip)
    assert np.array_equal(out, image[::-1])
    assert box == pytest.approx([30.0, SIZE - 1 - 60.0, 36.0, 10.0, -0.4])


def test_quarter_turns_move_whole_pixels_and_add_multiples_of_90_degrees() -> None:
    image = _bar_image(BOX)
    rot90 = dataclasses.replace(OFF, rot90=True)
    seen = set()
    for seed in range(32):
        out, box = augment(image, BOX, np.random.default_rng(seed), rot90)
        turns = _quarter_turns(box)
        assert angle_difference(box[4], BOX[4] + turns * math.pi / 2) < 1e-9
        assert np.array_equal(out, np.rot90(image, k=-turns))  # np.rot90 turns anticlockwise
        seen.add(turns)
    assert seen == {0, 1, 2, 3}


def _quarter_turns(box: np.ndarray) -> int:
    """Which of the four exact turns (clockwise on screen) maps BOX's centre to box's."""
    c = (SIZE - 1) / 2
    x, y = BOX[0] - c, BOX[1] - c
    for k, (nx, ny) in enumerate([(x, y), (-y, x), (-x, -y), (y, -x)]):
        if abs(nx + c - box[0]) < 1e-9 and abs(ny + c - box[1]) < 1e-9:
            return k
    raise AssertionError(f"centre {box[:2]} is not a quarter turn of {BOX[:2]}")


def test_augmentation_is_seeded_and_colour_jitter_keeps_geometry() -> None:
    image = _bar_image(BOX)
    cfg = AugmentConfig()
    a = augment(image, BOX, np.random.default_rng(5), cfg)
    b = augment(image, BOX, np.random.default_rng(5), cfg)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    colour_only = dataclasses.replace(AugmentConfig(), hflip_prob=0.0, vflip_prob=0.0, rot90=False,
                                      max_rotation_deg=0.0)  # fmt: skip
    out, box = augment(image, BOX, np.random.default_rng(5), colour_only)
    assert box == pytest.approx(BOX) and not np.array_equal(out, image)
    disabled = AugmentConfig(enabled=False)
    out, box = augment(image, BOX, np.random.default_rng(5), disabled)
    assert out is image and box == pytest.approx(BOX)


def _jitter_per_pixel(image: np.ndarray, draws: _Draws, cfg: AugmentConfig) -> np.ndarray:
    """The jitter written pixel by pixel (the arithmetic `colour_jitter` tabulates)."""
    shift = (2.0 * draws.bright_u - 1.0) * cfg.brightness * 255.0
    contrast = 1.0 + (2.0 * draws.contrast_u - 1.0) * cfg.contrast
    gains = (1.0 + (2.0 * draws.gain_u - 1.0) * cfg.channel_gain).astype(np.float32)
    pixels = image.astype(np.float32)
    mean = pixels.mean()
    return np.clip(np.rint(((pixels - mean) * contrast + mean + shift) * gains), 0, 255).astype(
        np.uint8
    )


def test_colour_jitter_table_is_the_per_pixel_arithmetic_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    strong = AugmentConfig(brightness=0.5, contrast=0.6, channel_gain=0.4)  # clips often
    for k in range(200):
        noise = rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)
        image = noise if k % 2 else cv2.GaussianBlur(noise, (9, 9), 3)
        cfg = strong if k % 3 == 0 else AugmentConfig()
        draws = _Draws.sample(rng)
        assert np.array_equal(
            colour_jitter(image, draws, cfg), _jitter_per_pixel(image, draws, cfg)
        )


def test_resize_matrix_keeps_pixel_edges_aligned() -> None:
    # A 300 px image shrunk to 150: pixel centres 0 and 1 merge into 0.5 -> 0.0 is -0.25.
    m = resize_matrix((300, 300), (150, 150))
    box = transform_boxes(np.array([149.5, 0.0, 40.0, 10.0, 0.3]), m)
    assert box == pytest.approx([74.5, -0.25, 20.0, 5.0, 0.3])
    back = transform_boxes(box, resize_matrix((150, 150), (300, 300)))
    assert back == pytest.approx([149.5, 0.0, 40.0, 10.0, 0.3])
