"""The intervals: t quantiles across seeds, Wilson per run."""

import pytest

from siamgrasp.statistics import t_interval, wilson_interval


def test_t_interval_uses_the_t_quantile_of_n_minus_one_degrees() -> None:
    ci = t_interval([0.8, 0.9, 1.0])
    assert ci["t"] == pytest.approx(4.303, abs=1e-3)  # not 1.96 at n = 3
    assert ci["mean"] == pytest.approx(0.9)
    assert ci["high"] - ci["mean"] == pytest.approx(4.303 * 0.1 / 3**0.5, abs=1e-4)
    single = t_interval([0.5])
    assert single["low"] == single["high"] == 0.5 and single["n"] == 1


def test_wilson_interval_stays_inside_zero_one_and_matches_known_values() -> None:
    low, high = wilson_interval(94, 100)
    assert (low, high) == pytest.approx((0.8752, 0.9722), abs=1e-3)
    assert wilson_interval(0, 100)[0] == 0.0 and wilson_interval(0, 100)[1] > 0.0
    assert wilson_interval(100, 100)[1] == pytest.approx(1.0)
