"""paired_switch: two sides' runs paired by seed, the difference per seed and its t interval."""

import pytest

from benchmarks.paired_switch import comparison, markdown


def _run(cond1: float, cond2: float = 1.0) -> dict:
    return {
        "cond1": cond1,
        "cond2": cond2,
        "position_ok": 1.0,
        "angle_ok": cond1,
        "ssd_iterations": 2000,
        "trials": 100,
        "cond1_wilson95": [cond1 - 0.05, cond1 + 0.05],
    }


def test_the_difference_is_per_seed_over_the_seeds_both_sides_finished() -> None:
    on = {0: _run(0.9), 1: _run(0.8), 2: _run(0.7)}
    off = {0: _run(0.8), 1: _run(0.8), 3: _run(0.1)}  # seed 3 has no partner; seed 2 neither
    record = comparison("S on against S off", {"on": on, "off": off})
    diff = record["paired"]["cond1"]
    assert record["paired"]["seeds"] == [0, 1]
    assert diff["per_seed"] == pytest.approx([0.1, 0.0])
    assert diff["mean"] == pytest.approx(0.05) and diff["n"] == 2
    assert diff["low"] < 0 < diff["high"]  # two seeds this far apart decide nothing
    # Each side's mean is over the paired seeds only: seed 3's 10 % is not in it.
    assert record["sides"]["off"]["over_paired_seeds"]["cond1"]["mean"] == pytest.approx(0.8)
    table = markdown(record)
    assert "| 0 | 90 % [85, 95] | 80 % [75, 85] | +10 | 100 / 100 % |" in table
    assert "n = 2" in table and "+5.0" in table


def test_no_common_seed_leaves_no_difference() -> None:
    record = comparison("x", {"a": {0: _run(0.5)}, "b": {1: _run(0.5)}})
    assert record["paired"] == {"seeds": []}
    assert record["sides"]["a"]["over_paired_seeds"] == {}
