"""`siamgrasp.robot` is what a real arm needs: importable with neither MuJoCo nor torch."""

import subprocess
import sys

import numpy as np

from siamgrasp.robot import GraspPose, TopCamera, box_corners, wrap_half_turn


def test_importing_robot_loads_neither_mujoco_nor_torch() -> None:
    probe = (
        "import sys, siamgrasp.robot, siamgrasp.pipeline.random_policy; "
        "print(sorted(m for m in ('mujoco', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_camera_mapping_round_trips_a_grasp_through_its_box() -> None:
    camera = TopCamera(image_size=300, extent=0.6, opening=0.08, finger_width=0.02)
    pose = GraspPose(0.05, -0.1, wrap_half_turn(2.0))
    box = camera.grasp_box(pose)
    back = camera.pose_from_box(box)
    assert np.allclose(back, pose, atol=1e-9)
    assert box_corners(box).shape == (4, 2)
