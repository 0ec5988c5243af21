"""Camera 2 shows every held object in one canonical presentation: marked (+x) end on the right.

Without it, one grasp point gives two mirrored images depending on the object's yaw on the
table (the gripper is symmetric under a half turn), and the pixel teaching signal of the SN
cannot tell the cylinder's left design from its right one.
"""

import math

import numpy as np
import pytest

from siamgrasp.robot.camera import wrap_half_turn
from siamgrasp.sim import PickingWorld, WorldConfig


def _red_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the cylinder's red cap: (H, W) bool."""
    rgb = image.astype(int)
    return (rgb[..., 0] > 150) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)


@pytest.mark.parametrize("optimum", ["center", "right"])
def test_marked_end_is_on_the_right_whatever_the_yaw(optimum: str) -> None:
    world = PickingWorld(WorldConfig(object="cylinder", optimum=optimum))
    branches = set()
    for seed in range(8):
        world.reset(seed=seed, n_objects=1)
        pose = world.optimum_grasps()[0]
        yaw = math.atan2(
            world.data.xmat[world._obj_body[0]][3], world.data.xmat[world._obj_body[0]][0]
        )
        # Which way the raw camera would see the cap: sin(theta - yaw) is +-1 for this grasp.
        branches.add(math.sin(wrap_half_turn(pose.theta) - yaw) > 0)
        outcome = world.grasp(pose.x, pose.y, pose.theta)
        assert outcome.success and outcome.side is not None
        columns = np.nonzero(_red_mask(outcome.side))[1]
        assert len(columns) > 50, seed
        assert columns.mean() > outcome.side.shape[1] / 2 + 10, (seed, columns.mean())
    assert branches == {True, False}  # both half-turn cases occurred, so the flip was tested
