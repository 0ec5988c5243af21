"""Plain grasp geometry every room shares (sim, models, pipeline, viz), with no simulator or
torch import. A grasp's theta is the yaw of the gripper's closing axis; a parallel-jaw grasp
is the same grasp at theta + pi. A grasp box is `(cx, cy, w, h, theta)` in image pixels: x
right, y down, theta the angle of the w axis (the closing axis) from +x towards +y."""

import math
from typing import NamedTuple

import numpy as np


class GraspPose(NamedTuple):
    """A top-down grasp: position on the table (m) and closing-axis yaw (rad)."""

    x: float
    y: float
    theta: float


def wrap_angle(theta: np.ndarray | float) -> np.ndarray:
    """Angles (rad) modulo pi, in [-pi/2, pi/2)."""
    return (np.asarray(theta, dtype=np.float64) + math.pi / 2) % math.pi - math.pi / 2


def wrap_half_turn(theta: float) -> float:
    """One angle (rad) modulo pi, in [-pi/2, pi/2)."""
    return float(wrap_angle(theta))


def along_object(theta: np.ndarray | float) -> np.ndarray:
    """Unit vector(s) `(..., 2)` along a long object grasped across it: perpendicular to the
    closing axis theta (where a grasp moves when it slides along the object)."""
    theta = np.asarray(theta, dtype=np.float64)
    return np.stack([-np.sin(theta), np.cos(theta)], axis=-1)


def box_corners(box: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """The four corners `(4, 2)` of one grasp box in pixels: centre -u -v, +u -v, +u +v,
    -u +v, with u the half w edge along theta and v the half h edge across it."""
    cx, cy, w, h, theta = (float(v) for v in box)
    u = np.array([math.cos(theta), math.sin(theta)]) * w / 2
    v = np.array([-math.sin(theta), math.cos(theta)]) * h / 2
    centre = np.array([cx, cy])
    return np.stack([centre - u - v, centre + u - v, centre + u + v, centre - u + v])
