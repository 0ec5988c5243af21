"""S from the simulator's true error instead of the SNs: a diagnostic teacher.

The SNs estimate, from camera 2, how far a successful trial lies from the designed optimum
(Eq. 6). In simulation that distance is known, so the loop can be run with a perfect score
to tell what the SNs lose from what Algorithm 1 itself loses (the ablation ladder's R1 offline
and R7 online). d is measured in condition (1)'s tolerances, angle included, and normed as
Eq. 6 norms the SN distance:

    S = exp(-d^2 / margin),  d^2 = (position error / 1.0 cm)^2 + (angle error / 5 deg)^2

y (image2's label against the pre-samples) is condition (1). "oracle-position" leaves the
angle term out: the best S a camera could give where the grasp's skew leaves no trace in what
it sees (the jaws turn a skewed cylinder into line). Needs simulator truth: a trial without it
(a real arm) is bad input.
"""

from collections.abc import Callable

import numpy as np

from siamgrasp.datasets import RunStore, VersionInfo, read_trial_table
from siamgrasp.datasets.features import ANGLE_ERROR, POSITION_ERROR, SIM_KNOWN, STRICT, SUCCESS
from siamgrasp.datasets.records import LABEL_DIFFERENT, LABEL_SAME, LABEL_UNSCORED
from siamgrasp.errors import DatasetError
from siamgrasp.pipeline.score import scored_trials
from siamgrasp.pipeline.stage import StageResult
from siamgrasp.robot import STRICT_ANGLE_DEG, STRICT_POSITION_CM

ORACLE_STAGE = "oracle-score"


def true_scores(
    table: dict, margin: float, with_angle: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(S, y) of every row from its recorded true error; S = 0 and y unscored on failures."""
    success = table[SUCCESS].astype(bool)
    if not table[SIM_KNOWN][success].all():
        raise DatasetError("the oracle teacher needs simulator truth; some trials have none")
    d2 = (table[POSITION_ERROR] / STRICT_POSITION_CM) ** 2
    if with_angle:
        d2 = d2 + (table[ANGLE_ERROR] / STRICT_ANGLE_DEG) ** 2
    score = np.where(success, np.exp(-d2 / margin), 0.0)
    strict = table[STRICT].astype(bool)
    label = np.where(success, np.where(strict, LABEL_SAME, LABEL_DIFFERENT), LABEL_UNSCORED)
    return score, label


def oracle_score(
    store: RunStore,
    *,
    trials: VersionInfo,
    margin: float,
    with_angle: bool = True,
    log: Callable[[str], None] = print,
) -> StageResult:
    """A new trials version whose S and y are the oracle's (a stage: reused when published)."""

    def scores() -> tuple[np.ndarray, np.ndarray]:
        return true_scores(read_trial_table(trials.path), margin, with_angle)

    d = "position/1.0cm, angle/5deg" if with_angle else "position/1.0cm"
    config = {"margin": margin, "d": d}
    return scored_trials(store, trials, [], scores, stage=ORACLE_STAGE, config=config, log=log)
