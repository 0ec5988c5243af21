"""What a picking robot offers the method: the simulated world and a real arm alike.

Conventions (table frame, seen from above): x, y in metres, z up; theta is the yaw of the
gripper's closing axis (the line from finger to finger), counter-clockwise from +x, in
radians. A parallel-jaw grasp is symmetric modulo pi, so theta and theta + pi are the same
grasp; poses returned here have theta in [-pi/2, pi/2).
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from siamgrasp.robot.camera import TopCamera
from siamgrasp.robot.geometry import GraspPose


@dataclass(frozen=True)
class Observation:
    """Camera 1 now: `top` is (H, W, 3) uint8 RGB; `n_objects` objects are on the table."""

    top: np.ndarray
    n_objects: int


@dataclass(frozen=True)
class GraspOutcome:
    """The result of one grasp trial.

    `success` and `width` are what a robot measures (condition (2) = success). `side` is
    camera 2's (H, W, 3) uint8 RGB picture of the held object, None when the grasp failed.
    The rest is ground truth, known only to a simulator (a real robot reports NaN, False and
    -1): `strict` is condition (1), success within 5 deg and 1.0 cm of that object's optimum;
    `object_index` the object picked (or the nearest one when missed; -1 if none), by its
    slot in the scene (the simulator's slots name their kind and size: `sim.config.kind_of_slot`,
    `sim.config.size_of_slot`);
    `optimum` that object's optimum grasp; `tilt_deg`
    how far the held object droops, the cue camera 2 shows.
    """

    success: bool
    width: float  # pad gap after the lift (m)
    side: np.ndarray | None
    strict: bool
    position_error_cm: float  # grasp point to the optimum point (cm)
    angle_error_deg: float  # closing-axis error modulo 180 deg, in [0, 90]
    object_index: int
    optimum: GraspPose
    # The picked object's tilt from level when camera 2 took its picture (deg; NaN if none).
    tilt_deg: float = float("nan")
    # As held after the lift: the pads' closing line against the designed point, in the
    # object's frame (cm), and the closing axis against the designed one there (deg); NaN if
    # nothing was held. What condition (1) means physically, beside the commanded grasp.
    held_position_error_cm: float = float("nan")
    held_angle_error_deg: float = float("nan")


@runtime_checkable
class GraspingRobot(Protocol):
    """A robot cell: a table of objects, camera 1 above it, camera 2 beside the lift pose.

    `reset` lays out a new scene of `n_objects` objects (a real robot asks a person, or
    tips a bin, and may ignore `seed`); `observe` takes camera 1; `grasp` approaches top-down
    at (x, y, theta), closes, lifts, shows a held object to camera 2 and drops it aside;
    `camera` maps camera-1 pixels to table coordinates; `workspace` bounds where objects lie
    (random poses are drawn there when camera 1 sees none); `n_objects_left` counts the
    objects still on the table (a real cell counts them, or trusts `reset` minus its picks).
    This is everything `collect` and `evaluate` use, so a real arm can be handed to them.
    """

    def reset(self, seed: int, n_objects: int) -> Observation: ...

    def observe(self) -> Observation: ...

    def grasp(self, x: float, y: float, theta: float) -> GraspOutcome: ...

    @property
    def camera(self) -> TopCamera: ...

    @property
    def workspace(self) -> tuple[float, float, float, float]: ...

    @property
    def n_objects_left(self) -> int: ...


@runtime_checkable
class OptimumOracle(Protocol):
    """What `presample` needs besides a robot: where each object's designed optimum is. The
    simulator knows it; with a real arm, a person places the gripper (the paper's ~30 human
    pre-samples) and this reports the pose they chose.

    A cell of several kinds or sizes has a designed optimum per kind and size, its design
    groups (0 .. `n_design_groups` - 1); `reset_group` lays out one object of one group, so
    that each group's optimum is shown (a person places that object)."""

    def optimum_grasps(self) -> list[GraspPose]: ...

    @property
    def n_design_groups(self) -> int: ...

    def reset_group(self, seed: int, group: int) -> Observation: ...


# What the stages are handed to build their cell from its config: the simulator's class by
# default (from a sim.WorldConfig), or a factory of a real arm from whatever config describes
# it (picklable, so that worker processes can build one); `RobotFactory[C]` builds from a C.
type RobotFactory[C] = Callable[[C], GraspingRobot]
