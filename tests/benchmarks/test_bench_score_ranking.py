"""bench_score_ranking: how S orders the angle and the position error of successful trials."""

import numpy as np
import pytest

from benchmarks.bench_score_ranking import markdown, ranking, score_ranking
from siamgrasp.datasets.features import ANGLE_ERROR, POSITION_ERROR, SCORE, SUCCESS
from siamgrasp.errors import SiamgraspError


def _table(score: list[float]) -> dict:
    # Five successes and a failure; the first four within 1 cm, their angle error rising.
    return {
        SUCCESS: np.array([1, 1, 1, 1, 1, 0]),
        SCORE: np.array(score),
        ANGLE_ERROR: np.array([1.0, 2.0, 6.0, 9.0, 3.0, 0.0], dtype=np.float32),
        POSITION_ERROR: np.array([0.1, 0.5, 0.2, 0.8, 4.0, 0.0], dtype=np.float32),
    }


def test_s_falling_with_the_angle_ranks_it_and_a_flat_s_is_no_score() -> None:
    figures = ranking(_table([0.9, 0.8, 0.4, 0.1, 0.95, 0.0]))
    assert (figures["successes"], figures["within_position"]) == (5, 4)
    assert figures["spearman_S_angle_within_position"] == pytest.approx(-1.0)
    assert figures["spearman_S_angle"] == pytest.approx(-0.7)  # the failure is left out
    # Within 1 cm, an S blind to the angle gives no order (here: rising, then falling).
    blind = ranking(_table([0.5, 0.9, 0.9, 0.5, 0.1, 0.0]))
    assert blind["spearman_S_angle_within_position"] == pytest.approx(0.0)
    assert ranking(_table([1.0] * 5 + [0.0])) is None  # the baseline's S = 1 for each success
    assert "| run-a | 5 | -0.70 |" in markdown({"run-a": {"trials": "trials@v1", **figures}})


def test_a_root_without_runs_is_an_error(tmp_path) -> None:
    with pytest.raises(SiamgraspError, match="no run under"):
        score_ranking(tmp_path)
