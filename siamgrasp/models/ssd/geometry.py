"""Pixel geometry of grasp boxes (numpy): affine transforms, resizing, corners.

A grasp box is `(cx, cy, w, h, theta)` in image pixels: pixel (column i, row j) has its centre
at (x, y) = (i, j) (OpenCV's convention), x to the right, y down; theta is the angle of the
box's w axis from +x towards +y, in radians; w runs along the gripper's closing axis (the
opening), h is the finger width. A grasp is symmetric under theta -> theta + pi, so angles are
kept in [-pi/2, pi/2).
"""

import math

import numpy as np

from siamgrasp.robot.geometry import box_corners, wrap_angle  # noqa: F401 (also this module's API)


def angle_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Absolute difference of two grasp angles modulo pi, in [0, pi/2]."""
    return np.abs(wrap_angle(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)))


def transform_boxes(boxes: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Map grasp boxes `(M, 5)` (or `(5,)`) through a 2x3 pixel affine `matrix`.

    The centre is mapped as a point; the w and h edge vectors as directions, so the new w, h
    are their transformed lengths and theta the transformed w direction (exact for flips,
    rotations and isotropic scaling; for anisotropic scaling the box stays a rectangle whose
    edges follow the transformed axes, an approximation).
    """
    boxes = np.asarray(boxes, dtype=np.float64)
    single = boxes.ndim == 1
    boxes = np.atleast_2d(boxes)
    linear, offset = matrix[:, :2], matrix[:, 2]
    centres = boxes[:, :2] @ linear.T + offset
    cos, sin = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
    w_edge = (np.stack([cos, sin], axis=1) * boxes[:, 2:3]) @ linear.T  # (M, 2)
    h_edge = (np.stack([-sin, cos], axis=1) * boxes[:, 3:4]) @ linear.T
    out = np.column_stack(
        [
            centres,
            np.linalg.norm(w_edge, axis=1),
            np.linalg.norm(h_edge, axis=1),
            wrap_angle(np.arctan2(w_edge[:, 1], w_edge[:, 0])),
        ]
    )
    return out[0] if single else out


def resize_matrix(src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
    """2x3 affine from pixel coordinates of a `src_hw` image to those of `dst_hw` after resizing.

    cv2.resize keeps pixel edges aligned: x' = (x + 0.5) * W'/W - 0.5.
    """
    sy, sx = dst_hw[0] / src_hw[0], dst_hw[1] / src_hw[1]
    return np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5]])


def points_in_box(points: np.ndarray, box: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether each point `(P, 2)` (x, y) lies inside the grasp box, grown by `margin` px."""
    cx, cy, w, h, theta = (float(v) for v in box)
    rel = np.asarray(points, dtype=np.float64) - np.array([cx, cy])
    along_w = rel @ np.array([math.cos(theta), math.sin(theta)])
    along_h = rel @ np.array([-math.sin(theta), math.cos(theta)])
    return (np.abs(along_w) <= w / 2 + margin) & (np.abs(along_h) <= h / 2 + margin)


def normalised_to_pixels(boxes: np.ndarray, side: int) -> np.ndarray:
    """(M, 5) boxes in [0, 1] units of a square `side` image -> its pixels (centre at i)."""
    out = np.array(boxes, dtype=np.float64, copy=True)
    out[:, :2] = out[:, :2] * side - 0.5
    out[:, 2:4] = out[:, 2:4] * side
    return out


def pixels_to_normalised(boxes: np.ndarray, side: int) -> np.ndarray:
    """Inverse of `normalised_to_pixels`."""
    out = np.array(boxes, dtype=np.float64, copy=True)
    out[:, :2] = (out[:, :2] + 0.5) / side
    out[:, 2:4] = out[:, 2:4] / side
    return out
