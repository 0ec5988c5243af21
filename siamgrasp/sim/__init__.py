"""The simulated picking cell (MuJoCo): objects, gripper, camera 1 (top) and camera 2 (side).

`PickingWorld(WorldConfig(object=..., optimum=...))` implements `siamgrasp.robot`'s
`GraspingRobot`, the interface a real arm with two cameras would implement too (its names are
imported from `siamgrasp.robot`, their one place). Never imports torch.
"""

import os

# Offscreen rendering on the CPU; must be chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from siamgrasp.sim.config import (
    OBJECT_KINDS,
    GripperConfig,
    PhysicsConfig,
    SceneConfig,
    WorldConfig,
)
from siamgrasp.sim.demo import save_demo_images
from siamgrasp.sim.world import PickingWorld

__all__ = [
    "OBJECT_KINDS",
    "GripperConfig",
    "PhysicsConfig",
    "PickingWorld",
    "SceneConfig",
    "WorldConfig",
    "save_demo_images",
]
