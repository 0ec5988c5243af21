"""Synthetic camera-2 images for checking the SN without a simulator (tests, benchmarks).

A bar (the object) hangs from a gripper. A grasp `offset_cm` along the bar from its centre
makes it droop: the bar turns about the grasp point by `deg_per_cm * offset_cm` degrees,
its heavier side down, as measured in MuJoCo (3 cm -> ~24 deg). One end carries a coloured
cap, so left and right offsets look different. Mild noise and jitter come from `rng`.
Numpy and OpenCV only; no learning code may read `offset_cm` (it is the ground truth).
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from siamgrasp.config_checks import non_negative, positive


@dataclass(frozen=True)
class SyntheticSideCamera:
    """How the synthetic camera-2 image is drawn."""

    size: int = 96  # image side (pixels)
    object_length_cm: float = 12.0  # bar length; 0.6 of the image width
    deg_per_cm: float = 8.0  # droop per cm of grasp offset (MuJoCo: 3 cm -> ~24 deg)
    noise_std: float = 3.0  # Gaussian pixel noise (0-255 levels)
    jitter_px: float = 1.0  # random shift of the grasp point (pixels, each axis)
    jitter_deg: float = 1.0  # random extra tilt (degrees)

    def __post_init__(self) -> None:
        owner = "SyntheticSideCamera"
        positive(owner, "size", self.size)
        positive(owner, "object_length_cm", self.object_length_cm)
        for name in ("deg_per_cm", "noise_std", "jitter_px", "jitter_deg"):
            non_negative(owner, name, getattr(self, name))


def side_image(
    offset_cm: float, camera: SyntheticSideCamera, rng: np.random.Generator
) -> np.ndarray:
    """One (size, size, 3) uint8 image of the bar held `offset_cm` from its centre."""
    s = camera.size
    image = np.full((s, s, 3), (110, 105, 100), dtype=np.uint8)  # background
    grasp = np.array([s / 2, 0.3 * s]) + rng.uniform(-1, 1, 2) * camera.jitter_px
    cv2.rectangle(
        image,
        _pt(grasp - np.array([0.06 * s, 0.3 * s])),
        _pt(grasp + np.array([0.06 * s, 0.0])),
        (40,) * 3,
        -1,
    )
    tilt = -camera.deg_per_cm * offset_cm + rng.uniform(-1, 1) * camera.jitter_deg
    axis = np.array([math.cos(math.radians(tilt)), math.sin(math.radians(tilt))])
    px_per_cm = 0.6 * s / camera.object_length_cm
    centre = grasp - offset_cm * px_per_cm * axis
    half = 0.5 * camera.object_length_cm * px_per_cm
    _draw_bar(image, centre - half * axis, centre + half * axis, 0.1 * s, (40, 140, 230))
    _draw_bar(image, centre + 0.7 * half * axis, centre + half * axis, 0.1 * s, (200, 60, 60))
    noise = rng.normal(0.0, camera.noise_std, image.shape)
    return np.clip(image + noise, 0, 255).astype(np.uint8)


def side_images(offsets_cm: np.ndarray, camera: SyntheticSideCamera, seed: int) -> np.ndarray:
    """(N,) offsets -> (N, size, size, 3) uint8 images, drawn from default_rng(seed)."""
    rng = np.random.default_rng(seed)
    return np.stack([side_image(float(o), camera, rng) for o in offsets_cm])


def _draw_bar(
    image: np.ndarray, a: np.ndarray, b: np.ndarray, width: float, colour: tuple[int, int, int]
) -> None:
    """Filled rectangle of `width` from point a to point b, anti-aliased."""
    direction = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
    normal = np.array([-direction[1], direction[0]]) * width / 2
    corners = np.stack([a + normal, b + normal, b - normal, a - normal])
    shift = 4  # sub-pixel precision bits
    cv2.fillPoly(
        image, [np.round(corners * (1 << shift)).astype(np.int32)], colour, cv2.LINE_AA, shift
    )


def _pt(p: np.ndarray) -> tuple[int, int]:
    return int(np.rint(p[0])), int(np.rint(p[1]))
