"""What S ranks: per run under a compare root, how the grasp score S of its successful trials
orders their angle and their position error from the designed optimum.

For each run's latest trials version: Spearman's rank correlation of S with the angle error
and with the position error over the successful trials, and with the angle error among
those within condition (1)'s position tolerance, where the angle decides condition (1).
Negative is what Eq. 6 should give (S high where the error is small); near 0 among the
trials within 1 cm says S cannot teach the angle there. Ground truth (`sim.` columns) is
read here for evaluation only. Runs of a method without S (the baseline) store S = 1 for
every success and are left out.

    .venv/bin/python -m benchmarks.bench_score_ranking ROOT [--out FILE.json]

With --out, the runs FILE.json already holds that are not under ROOT are kept beside the new
ones (run directories are not committed; `benchmarks.common.write_run_record`).
"""

from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from benchmarks.bench_drift import latest_trials
from benchmarks.common import run_record_from_command_line
from siamgrasp.datasets import read_trial_table
from siamgrasp.datasets.features import ANGLE_ERROR, POSITION_ERROR, SCORE, SUCCESS
from siamgrasp.robot.conditions import STRICT_POSITION_CM


def ranking(table: dict) -> dict | None:
    """The three correlations of one trials table (None when S does not vary: no S)."""
    success = table[SUCCESS].astype(bool)
    score, angle, position = (table[k][success] for k in (SCORE, ANGLE_ERROR, POSITION_ERROR))
    if len(score) < 3 or np.ptp(score) == 0:
        return None
    near = position <= STRICT_POSITION_CM
    return {
        "successes": int(success.sum()),
        "within_position": int(near.sum()),
        "spearman_S_angle": _rho(score, angle),
        "spearman_S_position": _rho(score, position),
        "spearman_S_angle_within_position": _rho(score[near], angle[near]),
    }


def _rho(a: np.ndarray, b: np.ndarray) -> float | None:
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return round(float(spearmanr(a, b).statistic), 3)


def score_ranking(root: Path) -> dict:
    record = {}
    for run, latest in latest_trials(root):
        figures = ranking(read_trial_table(latest.path))
        if figures is not None:
            record[run] = {"trials": latest.ref, **figures}
    return record


def markdown(record: dict) -> str:
    lines = [
        "| run | successes | rho(S, angle error) | rho(S, position error) "
        "| within 1 cm: n | within 1 cm: rho(S, angle error) |",
        "|---|---|---|---|---|---|",
    ]
    for run, r in record.items():
        cells = [_cell(r[k]) for k in ("spearman_S_angle", "spearman_S_position")]
        near = _cell(r["spearman_S_angle_within_position"])
        lines.append(
            f"| {run} | {r['successes']} | {' | '.join(cells)} | {r['within_position']} | {near} |"
        )
    return "\n".join(lines) + "\n"


def _cell(value: float | None) -> str:
    return "-" if value is None else f"{value:+.2f}"


def main() -> None:
    record = run_record_from_command_line(__doc__.splitlines()[0], score_ranking)
    print(markdown(record), end="")


if __name__ == "__main__":
    main()
