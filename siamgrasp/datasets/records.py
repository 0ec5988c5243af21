"""The in-memory records that stages hand to (and get back from) the dataset layer.

These are the contract between `pipeline/` (which produces trials from a robot) and
`datasets/` (the only code that reads or writes LeRobot files). One `TrialRecord` is one
frame of a trials dataset; one scene is one episode.
"""

from dataclasses import dataclass, field

import numpy as np

# y, the SN teaching signal stored per trial (Section III-D): whether image2 differs from the
# optimum pre-samples. UNSCORED marks failures and trials no SN has seen yet.
LABEL_UNSCORED = -1
LABEL_SAME = 0
LABEL_DIFFERENT = 1

# Where a tried grasp came from (Algorithm 1, lines 7-11).
SOURCE_RANDOM = 0
SOURCE_SSD = 1


@dataclass(frozen=True)
class SimTruth:
    """What only a simulator knows; stored under `sim.` features, for evaluation and checks only.

    No learning code may read these.
    """

    position_error_cm: float  # distance of the grasp point from the nearest optimum (cm)
    angle_error_deg: float  # grasp-axis error from that optimum, modulo 180 deg, in [0, 90]
    strict: bool  # condition (1): success within 5 deg and 1.0 cm of the optimum
    # slot of the object grasped (or nearest when missed; its kind: kind_of_slot, its size:
    # size_of_slot); -1 if none
    object_index: int
    optimum_pose: tuple[float, float, float]  # (x, y, theta) of that object's optimum, table frame
    # Condition (1) as held after the lift: where the pads hold the object (their closing line
    # in the object's frame) against the designed point (cm), and the closing axis against the
    # designed one in that frame (in-hand misalignment, deg). NOT_HELD when nothing was held.
    held_position_error_cm: float = -1.0
    held_angle_error_deg: float = -1.0


@dataclass(frozen=True)
class TrialRecord:
    """One grasp trial: image1, grasp box, S, image2 and y (plus what else a robot knows)."""

    scene_index: int  # episode index of the scene within its dataset
    trial_index: int  # order of the trial within its scene
    image_top: np.ndarray  # image1: camera 1 before the grasp, (H, W, 3) uint8
    image_side: np.ndarray  # image2: camera 2 after the lift, (H, W, 3) uint8; zeros on failure
    box: tuple[float, float, float, float, float]  # (cx, cy, w, h, theta) pixels, rad (image)
    pose: tuple[float, float, float]  # (x, y, theta) on the table, metres and radians
    success: bool  # fingers stayed apart after closing and lifting
    width: float  # finger opening after the lift (m)
    n_objects: int  # K: objects on the table when image1 was taken
    source: int = SOURCE_RANDOM  # SOURCE_RANDOM or SOURCE_SSD
    score: float = 0.0  # S of Eq. 6; 0.0 until an SN scores it (and always for failures)
    label: int = LABEL_UNSCORED  # y against the optimum pre-samples
    sim: SimTruth | None = None  # ground truth; None on a real robot


@dataclass(frozen=True)
class PresampleRecord:
    """One pre-sample (Algorithm 1, line 1): a camera-2 image of a grasp at or near the optimum."""

    index: int
    image_side: np.ndarray  # (H, W, 3) uint8
    pose: tuple[float, float, float]  # (x, y, theta) of the grasp on the table
    optimal: bool  # True: at the optimum; False: slightly sub-optimal
    offset_cm: float  # signed offset along the object from the optimum (ground truth)
    extra: dict[str, float] = field(default_factory=dict)
    # Which designed optimum it shows (the cell's design group: one per kind and size, see
    # `sim.config.group_of_slot`); a person knows which object they hold. 0 in a one-group cell.
    group: int = 0
    # Camera 1 before the grasp and the grasp's box in it (as a trial's image1 and box), for
    # Algorithm 1's line 1, which adds d' to D1, the SSD's dataset; None when not recorded.
    image_top: np.ndarray | None = None
    box: tuple[float, float, float, float, float] | None = None
