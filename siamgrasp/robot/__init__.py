"""What the method needs from a picking robot, in plain numpy: the `GraspingRobot` protocol
(and the oracle of pre-samples), grasp poses and outcomes, camera 1's table <-> pixel mapping,
the shared grasp geometry and condition (1)'s tolerances. Importing it loads neither MuJoCo
nor torch; `siamgrasp.sim` implements it, and a real arm implements the same protocol.
"""

from siamgrasp.robot.camera import TopCamera, picture_rows
from siamgrasp.robot.conditions import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.robot.geometry import along_object, box_corners, wrap_angle, wrap_half_turn
from siamgrasp.robot.interface import (
    GraspingRobot,
    GraspOutcome,
    GraspPose,
    Observation,
    OptimumOracle,
    RobotFactory,
)

__all__ = [
    "STRICT_ANGLE_DEG",
    "STRICT_POSITION_CM",
    "GraspOutcome",
    "GraspPose",
    "GraspingRobot",
    "Observation",
    "OptimumOracle",
    "RobotFactory",
    "TopCamera",
    "along_object",
    "box_corners",
    "picture_rows",
    "wrap_angle",
    "wrap_half_turn",
]
