"""Random grasps on the object pixels of camera 1 — plain image processing, as a real robot could.

No simulator ground truth is used: objects are the pixels whose colour differs from the
table's (the image's dominant colour), and a grasp is a uniformly drawn object pixel with a
uniformly drawn gripper angle.
"""

import math

import cv2
import numpy as np

from siamgrasp.sim import GraspPose, TopCamera

# An object pixel differs from the table colour by more than this (max over RGB channels).
OBJECT_COLOUR_THRESHOLD = 40


def object_mask(top: np.ndarray, threshold: int = OBJECT_COLOUR_THRESHOLD) -> np.ndarray:
    """(H, W) bool mask of pixels that are not table, with specks removed by a 3x3 opening."""
    table_colour = np.median(top.reshape(-1, 3), axis=0)
    difference = np.abs(top.astype(np.int16) - table_colour.astype(np.int16)).max(axis=2)
    mask = (difference > threshold).astype(np.uint8)
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)


def random_grasp(
    top: np.ndarray,
    camera: TopCamera,
    workspace: tuple[float, float, float, float],
    rng: np.random.Generator,
) -> GraspPose:
    """A grasp at a random object pixel (or anywhere in the workspace when none is seen)."""
    theta = float(rng.uniform(0.0, math.pi))
    rows, cols = np.nonzero(object_mask(top))
    if len(rows) == 0:
        x_min, x_max, y_min, y_max = workspace
        return GraspPose(float(rng.uniform(x_min, x_max)), float(rng.uniform(y_min, y_max)), theta)
    pick = int(rng.integers(len(rows)))
    # Pixel centres sit at +0.5 of their integer index.
    x, y = camera.pixel_to_table(cols[pick] + 0.5, rows[pick] + 0.5)
    return GraspPose(float(x), float(y), theta)
