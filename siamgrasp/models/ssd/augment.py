"""Seeded training augmentation that keeps the grasp box consistent with the image.

Geometry (flips, a multiple of 90 deg, a small rotation) is composed into one pixel affine
that warps the image and maps the box through `geometry.transform_boxes`, so the box follows
exactly the pixels it covered: a horizontal flip sends theta to pi - theta, a vertical flip to
-theta, a rotation by a to theta + a (modulo pi). Colour jitter changes no geometry.
Every draw comes from the caller's `numpy.random.Generator`, in a fixed order, whatever
options are enabled, so the stream of draws does not depend on the settings.
"""

import math

import cv2
import numpy as np

from siamgrasp.models.ssd.config import AugmentConfig
from siamgrasp.models.ssd.geometry import transform_boxes


def augment(
    image: np.ndarray, box: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Augment one uint8 (H, W, 3) image and its grasp box (5,) in pixels -> (image, box)."""
    height, width = image.shape[:2]
    draws = _Draws.sample(rng)
    if not cfg.enabled:
        return image, np.asarray(box, dtype=np.float64)
    matrix = geometric_matrix(draws, (height, width), cfg, include_small_rotation=True)
    new_box = transform_boxes(box, matrix[:2])
    if not _centre_inside(new_box, (height, width)):
        # A small rotation can push a box near the border out of view: drop that part only.
        matrix = geometric_matrix(draws, (height, width), cfg, include_small_rotation=False)
        new_box = transform_boxes(box, matrix[:2])
    if not np.allclose(matrix, np.eye(3)):
        image = cv2.warpAffine(
            image,
            matrix[:2],
            (width, height),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,  # table-coloured edges, no black wedges
        )
    return colour_jitter(image, draws, cfg), new_box


class _Draws:
    """All random numbers one augmentation uses, drawn together in a fixed order."""

    def __init__(self, values: np.ndarray, quarter_turns: int) -> None:
        self.hflip_u, self.vflip_u, self.angle_u, self.bright_u, self.contrast_u = values[:5]
        self.gain_u = values[5:8]
        self.quarter_turns = quarter_turns

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "_Draws":
        values = rng.random(8)
        return cls(values, int(rng.integers(0, 4)))


def geometric_matrix(
    draws: _Draws, size_hw: tuple[int, int], cfg: AugmentConfig, include_small_rotation: bool
) -> np.ndarray:
    """3x3 pixel affine: flips, then quarter turns, then the small rotation (about the centre)."""
    height, width = size_hw
    centre = ((width - 1) / 2.0, (height - 1) / 2.0)
    matrix = np.eye(3)
    if draws.hflip_u < cfg.hflip_prob:
        matrix = np.array([[-1.0, 0.0, width - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) @ matrix
    if draws.vflip_u < cfg.vflip_prob:
        matrix = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, height - 1.0], [0.0, 0.0, 1.0]]) @ matrix
    if cfg.rot90 and height == width and draws.quarter_turns:
        # Exact integer cos/sin so that the warp moves whole pixels.
        cos, sin = ((1, 0), (0, 1), (-1, 0), (0, -1))[draws.quarter_turns]
        matrix = _rotation_about(centre, float(cos), float(sin)) @ matrix
    if include_small_rotation and cfg.max_rotation_deg > 0:
        angle = math.radians((2.0 * draws.angle_u - 1.0) * cfg.max_rotation_deg)
        matrix = _rotation_about(centre, math.cos(angle), math.sin(angle)) @ matrix
    return matrix


def colour_jitter(image: np.ndarray, draws: _Draws, cfg: AugmentConfig) -> np.ndarray:
    """Contrast about the mean, brightness shift and per-channel gain; uint8 out."""
    shift = (2.0 * draws.bright_u - 1.0) * cfg.brightness * 255.0
    contrast = 1.0 + (2.0 * draws.contrast_u - 1.0) * cfg.contrast
    gains = 1.0 + (2.0 * draws.gain_u - 1.0) * cfg.channel_gain
    if shift == 0.0 and contrast == 1.0 and np.all(gains == 1.0):
        return image
    mean = image.astype(np.float32).mean()
    # Each output is a function of its input level and channel only: the same float32
    # arithmetic on the 256 levels, then a table lookup (bit-identical to the per-pixel form).
    levels = np.arange(256, dtype=np.float32)[:, None]  # (256, 1) x 3 channels
    table = ((levels - mean) * contrast + mean + shift) * gains.astype(np.float32)
    table = np.clip(np.rint(table), 0, 255).astype(np.uint8)
    return cv2.LUT(image, table.reshape(256, 1, 3))


def _rotation_about(centre: tuple[float, float], cos: float, sin: float) -> np.ndarray:
    """Rotation by the angle (cos, sin) about `centre`, in pixel coordinates (y down)."""
    cx, cy = centre
    return np.array(
        [
            [cos, -sin, cx - cos * cx + sin * cy],
            [sin, cos, cy - sin * cx - cos * cy],
            [0.0, 0.0, 1.0],
        ]
    )


def _centre_inside(box: np.ndarray, size_hw: tuple[int, int]) -> bool:
    return bool(0.0 <= box[0] <= size_hw[1] - 1 and 0.0 <= box[1] <= size_hw[0] - 1)
