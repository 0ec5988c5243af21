"""Pixel geometry for drawing grasp boxes, and the signed grasp offset along an object.

A grasp box is `(cx, cy, w, h, theta)` in image pixels (the convention of
`siamgrasp.models.ssd.geometry` and `siamgrasp.robot.camera`): x right, y down, theta the angle
of the box's w axis (the gripper's closing axis) from +x towards +y, w the opening, h the
finger width.
"""

import numpy as np

from siamgrasp.robot.geometry import along_object, box_corners


def box_outline(box: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """The closed outline (5, 2) of a grasp box: its 4 corners (`geometry.box_corners`), then
    the first again."""
    corners = box_corners(box)
    return np.concatenate([corners, corners[:1]])


def signed_offset_cm(pose: np.ndarray, optimum_pose: np.ndarray) -> np.ndarray:
    """Signed distance (cm) of grasps from their optimum along the object's long axis.

    pose, optimum_pose: (N, 3) table-frame (x, y, theta) in metres and radians. The long
    axis is perpendicular to the optimum's closing axis, i.e. at optimum theta + pi/2. The
    optimum's theta is stored modulo pi, so the sign is relative to that axis direction on
    the table (towards +y for theta in [-pi/2, pi/2)), not to a marked end of the object.
    """
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    optimum = np.asarray(optimum_pose, dtype=np.float64).reshape(-1, 3)
    direction = along_object(optimum[:, 2])  # (N, 2)
    return 100.0 * np.sum((pose[:, :2] - optimum[:, :2]) * direction, axis=1)
