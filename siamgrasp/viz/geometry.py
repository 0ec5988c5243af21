"""Pixel geometry for drawing grasp boxes, and the signed grasp offset along an object.

A grasp box is `(cx, cy, w, h, theta)` in image pixels (the convention of
`siamgrasp.models.ssd.geometry` and `siamgrasp.sim.camera`): x right, y down, theta the angle
of the box's w axis (the gripper's closing axis) from +x towards +y, w the opening, h the
finger width.
"""

import math

import numpy as np


def box_outline(box: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """The closed outline (5, 2) of a grasp box: its 4 corners, then the first again.

    Corner order: centre -u -v, +u -v, +u +v, -u +v, with u the half w edge along theta
    and v the half h edge across it.
    """
    cx, cy, w, h, theta = (float(v) for v in box)
    u = np.array([math.cos(theta), math.sin(theta)]) * w / 2.0
    v = np.array([-math.sin(theta), math.cos(theta)]) * h / 2.0
    centre = np.array([cx, cy])
    corners = [centre - u - v, centre + u - v, centre + u + v, centre - u + v]
    return np.stack([*corners, corners[0]])


def signed_offset_cm(pose: np.ndarray, optimum_pose: np.ndarray) -> np.ndarray:
    """Signed distance (cm) of grasps from their optimum along the object's long axis.

    pose, optimum_pose: (N, 3) table-frame (x, y, theta) in metres and radians. The long
    axis is perpendicular to the optimum's closing axis, i.e. at optimum theta + pi/2. The
    optimum's theta is stored modulo pi, so the sign is relative to that axis direction on
    the table (towards +y for theta in [-pi/2, pi/2)), not to a marked end of the object.
    """
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    optimum = np.asarray(optimum_pose, dtype=np.float64).reshape(-1, 3)
    along = optimum[:, 2] + math.pi / 2
    direction = np.stack([np.cos(along), np.sin(along)], axis=1)  # (N, 2)
    return 100.0 * np.sum((pose[:, :2] - optimum[:, :2]) * direction, axis=1)
