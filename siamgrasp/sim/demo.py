"""Demo images: a few oracle and off-centre trials written as camera-1 and camera-2 PNGs."""

import math
from pathlib import Path

import cv2
import numpy as np

from siamgrasp.robot.geometry import along_object
from siamgrasp.robot.interface import GraspPose
from siamgrasp.sim.config import WorldConfig
from siamgrasp.sim.world import PickingWorld

# Trials alternate: at the optimum, then this far along the object from it (m).
DEMO_OFFSET = 0.03


def _along_object(pose: GraspPose, offset: float) -> GraspPose:
    """The grasp moved `offset` m perpendicular to its closing axis (along a long object)."""
    dx, dy = along_object(pose.theta)
    return GraspPose(float(pose.x + offset * dx), float(pose.y + offset * dy), pose.theta)


def _write_png(path: Path, rgb: np.ndarray) -> Path:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path


def save_demo_images(
    out_dir: Path | str, config: WorldConfig | None = None, seed: int = 0, n_trials: int = 4
) -> list[Path]:
    """Run `n_trials` trials (even: oracle grasp, odd: 3 cm off it) and write their PNGs.

    Trial k uses a fresh scene of 1 + k % 5 objects from seed `seed + k`. Writes
    `trial{k:02d}_top.png` (camera 1 before the grasp, the tried grasp box drawn in) and, when
    the grasp succeeded, `trial{k:02d}_side.png` (camera 2). Returns the paths written.
    """
    config = config or WorldConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world = PickingWorld(config)
    written: list[Path] = []
    for k in range(n_trials):
        n_objects = 1 + k % min(5, config.max_objects)
        obs = world.reset(seed=seed + k, n_objects=n_objects)
        pose = world.optimum_grasps()[0]
        if k % 2:
            pose = _along_object(pose, DEMO_OFFSET)
        top = _draw_box(obs.top, world.camera.grasp_box(pose))
        written.append(_write_png(out / f"trial{k:02d}_top.png", top))
        outcome = world.grasp(*pose)
        if outcome.side is not None:
            written.append(_write_png(out / f"trial{k:02d}_side.png", outcome.side))
    return written


def _draw_box(rgb: np.ndarray, box: tuple[float, float, float, float, float]) -> np.ndarray:
    """A copy of the image with the rotated grasp box outlined (w along the closing axis)."""
    cx, cy, w, h, theta_img = box
    rect = ((cx, cy), (w, h), math.degrees(theta_img))
    corners = np.round(cv2.boxPoints(rect)).astype(np.int32)
    canvas = np.ascontiguousarray(rgb.copy())
    cv2.polylines(canvas, [corners], isClosed=True, color=(255, 230, 0), thickness=1)
    return canvas
