"""The oracle teacher (`--teacher oracle`): S from the simulator's true error, no SN."""

import numpy as np
import pytest

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.datasets.features import (
    ANGLE_ERROR,
    POSITION_ERROR,
    SCORE,
    SIM_KNOWN,
    STRICT,
    SUCCESS,
)
from siamgrasp.errors import DatasetError
from siamgrasp.pipeline.oracle_score import true_scores
from siamgrasp.viz.run_data import load_metrics

RUN = ["run", "--preset", "tiny", "--seed", "2", "--teacher", "oracle"]


def test_an_oracle_run_trains_on_the_true_error_and_no_sn(tmp_path) -> None:
    assert main([*RUN, "--root", str(tmp_path)]) == 0
    store = RunStore(tmp_path)
    assert store.versions("sn", "checkpoint") == []
    table = read_trial_table(store.latest("trials").path)
    ok = table[SUCCESS].astype(bool)
    assert ok.any()
    # Condition (1)'s tolerances (1.0 cm, 5 deg) are the units of d; Table I's margin is 1.
    d2 = (table[POSITION_ERROR] / 1.0) ** 2 + (table[ANGLE_ERROR] / 5.0) ** 2
    np.testing.assert_allclose(table[SCORE][ok], np.exp(-d2[ok]), rtol=1e-6)
    assert (table[SCORE][~ok] == 0).all()
    events = load_metrics(tmp_path)
    assert {e.get("teacher") for e in events if e["event"] in ("collect", "eval")} == {"oracle"}


def test_the_baseline_takes_no_teacher(tmp_path, capsys) -> None:
    argv = [*RUN, "--method", "baseline", "--root", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "teacher" in err and "\n" not in err


def test_trials_without_simulator_truth_are_bad_input() -> None:
    table = {
        SUCCESS: np.array([True, True]),
        SIM_KNOWN: np.array([True, False]),
        POSITION_ERROR: np.zeros(2),
        ANGLE_ERROR: np.zeros(2),
        STRICT: np.array([True, False]),
    }
    with pytest.raises(DatasetError, match="simulator truth"):
        true_scores(table, margin=1.0)


def test_compare_runs_the_method_not_the_oracle(tmp_path, capsys) -> None:
    argv = ["compare", "--preset", "tiny", "--teacher", "oracle", "--root", str(tmp_path)]
    assert main(argv) == 2
    assert "teacher" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_the_position_oracle_leaves_the_skew_out() -> None:
    table = {
        SUCCESS: np.array([True, True, False]),
        SIM_KNOWN: np.ones(3, dtype=bool),
        POSITION_ERROR: np.array([0.5, 0.5, 0.5]),
        ANGLE_ERROR: np.array([0.0, 20.0, 0.0]),
        STRICT: np.array([True, False, False]),
    }
    full, _ = true_scores(table, margin=1.0)
    position, label = true_scores(table, margin=1.0, with_angle=False)
    np.testing.assert_allclose(position, [np.exp(-0.25), np.exp(-0.25), 0.0])
    assert full[1] < 1e-6 < full[0] == position[0]  # a 20 deg skew: 4 tolerances off
    assert list(label) == [0, 1, -1]  # y stays condition (1), angle included
