"""The simulated picking cell (MuJoCo): objects, gripper, camera 1 (top) and camera 2 (side).

`PickingWorld(WorldConfig(object=..., optimum=...))` implements `siamgrasp.robot`'s
`GraspingRobot`, the interface a real arm with two cameras would implement too (re-exported
here). Never imports torch.
"""

import os

# Offscreen rendering on the CPU; must be chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from siamgrasp.robot import (
    STRICT_ANGLE_DEG,
    STRICT_POSITION_CM,
    GraspingRobot,
    GraspOutcome,
    GraspPose,
    Observation,
    OptimumOracle,
    RobotFactory,
    TopCamera,
    wrap_half_turn,
)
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
    "STRICT_ANGLE_DEG",
    "STRICT_POSITION_CM",
    "GraspOutcome",
    "GraspPose",
    "GraspingRobot",
    "GripperConfig",
    "Observation",
    "OptimumOracle",
    "PhysicsConfig",
    "PickingWorld",
    "RobotFactory",
    "SceneConfig",
    "TopCamera",
    "WorldConfig",
    "save_demo_images",
    "wrap_half_turn",
]
