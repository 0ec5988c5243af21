"""bench_drift: per scene, where the SSD's successful trials are; where a run settled."""

import numpy as np
import pytest

from benchmarks.bench_drift import drift, scene_rows, settled
from siamgrasp.datasets.features import (
    ANGLE_ERROR,
    EPISODE_INDEX,
    POSITION_ERROR,
    SOURCE,
    STRICT,
    SUCCESS,
)
from siamgrasp.datasets.records import SOURCE_RANDOM, SOURCE_SSD
from siamgrasp.errors import SiamgraspError


def _table() -> dict:
    # Scene 0: random trials only; scene 1: three SSD trials, two succeed 5 cm off.
    return {
        EPISODE_INDEX: np.array([0, 0, 1, 1, 1]),
        SUCCESS: np.array([1, 0, 1, 1, 0]),
        SOURCE: np.array([SOURCE_RANDOM, SOURCE_RANDOM, SOURCE_SSD, SOURCE_SSD, SOURCE_SSD]),
        POSITION_ERROR: np.array([0.2, 9.0, 5.0, 6.0, 0.1], dtype=np.float32),
        ANGLE_ERROR: np.array([1.0, 9.0, 2.0, 4.0, 0.0], dtype=np.float32),
        STRICT: np.array([1, 0, 0, 0, 1]),
    }


def test_a_scene_reports_where_the_ssds_successes_are() -> None:
    first, second = scene_rows(_table())
    assert (first["trials"], first["ssd_successes"], first["success_rate"]) == (2, 0, 0.5)
    assert "ssd_median_position_error_cm" not in first  # no SSD success to place
    assert second["ssd_share"] == 1.0 and second["ssd_successes"] == 2
    assert second["ssd_median_position_error_cm"] == pytest.approx(5.5)
    assert second["ssd_cond1_share"] == 0.0  # the failed trial at the optimum does not count
    late = settled([first, second])
    assert late["scenes"] == [1] and late["ssd_median_position_error_cm"] == pytest.approx(5.5)


def test_a_root_without_runs_is_an_error(tmp_path) -> None:
    with pytest.raises(SiamgraspError, match="no run under"):
        drift(tmp_path)
