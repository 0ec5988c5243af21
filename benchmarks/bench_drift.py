"""Where a method's own trials drift, and whether they still succeed there: the paper's
"local solution", measured per scene on the runs under a compare root.

For each run ROOT/<object>-<optimum>/<method>/seed<k>, its latest trials version is read and,
scene by scene: the trials, their success rate, the share the SSD proposed, and of the
successful SSD-proposed trials the median position and angle error from the designed optimum
and the share meeting condition (1). A local solution is a place off the optimum where the
SSD's trials keep succeeding: the success rate stays high while the median error stays above
condition (1)'s tolerance. Ground truth (`sim.` columns) is read here for evaluation only.

    .venv/bin/python -m benchmarks.bench_drift ROOT [--out FILE.json]

With --out, the runs FILE.json already holds that are not under ROOT are kept beside the new
ones (run directories are not committed; `benchmarks.common.write_run_record`).
"""

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from benchmarks.common import run_record_from_command_line
from siamgrasp.datasets import RunStore, VersionInfo, read_trial_table
from siamgrasp.datasets.features import (
    ANGLE_ERROR,
    EPISODE_INDEX,
    POSITION_ERROR,
    SOURCE,
    STRICT,
    SUCCESS,
)
from siamgrasp.datasets.records import SOURCE_SSD
from siamgrasp.errors import SiamgraspError

TRIALS = "trials"
LATE_SCENES = 5  # the run's last scenes, whose figures say where its trials settled


def scene_rows(table: dict) -> list[dict]:
    """One row per scene: trials, success rate, SSD share, and where the SSD's successes are."""
    rows = []
    for scene in np.unique(table[EPISODE_INDEX]):
        here = table[EPISODE_INDEX] == scene
        success = table[SUCCESS][here].astype(bool)
        from_ssd = table[SOURCE][here] == SOURCE_SSD
        hit = success & from_ssd
        row = {
            "scene": int(scene),
            "trials": int(here.sum()),
            "success_rate": float(success.mean()),
            "ssd_share": float(from_ssd.mean()),
            "ssd_successes": int(hit.sum()),
        }
        if hit.any():
            row["ssd_median_position_error_cm"] = float(np.median(table[POSITION_ERROR][here][hit]))
            row["ssd_median_angle_error_deg"] = float(np.median(table[ANGLE_ERROR][here][hit]))
            row["ssd_cond1_share"] = float(table[STRICT][here][hit].astype(bool).mean())
        rows.append(row)
    return rows


def settled(rows: list[dict]) -> dict:
    """The last LATE_SCENES scenes pooled: where the run's own trials ended up."""
    late = [r for r in rows[-LATE_SCENES:] if r["ssd_successes"]]
    if not late:
        return {}
    weights = np.array([r["ssd_successes"] for r in late], dtype=float)

    def mean(key: str) -> float:
        return float(np.average([r[key] for r in late], weights=weights))

    return {
        "scenes": [r["scene"] for r in late],
        "success_rate": float(np.mean([r["success_rate"] for r in late])),
        "ssd_median_position_error_cm": mean("ssd_median_position_error_cm"),
        "ssd_median_angle_error_deg": mean("ssd_median_angle_error_deg"),
        "ssd_cond1_share": mean("ssd_cond1_share"),
    }


def latest_trials(root: Path) -> Iterator[tuple[str, VersionInfo]]:
    """(run name, latest trials version) of every run under a compare root that has one."""
    runs = sorted(p.parent for p in root.glob("*/*/seed*/metrics.jsonl"))
    if not runs:
        raise SiamgraspError(f"no run under {root}: no */*/seed*/metrics.jsonl")
    for run in runs:
        latest = RunStore(run).latest(TRIALS)
        if latest is not None:
            yield str(run.relative_to(root)), latest


def drift(root: Path) -> dict:
    """Per run under `root`, its scenes and where its trials settled."""
    record = {}
    for run, latest in latest_trials(root):
        rows = scene_rows(read_trial_table(latest.path))
        record[run] = {"trials": latest.ref, "scenes": rows, "settled": settled(rows)}
    return record


def markdown(record: dict) -> str:
    lines = [
        f"| run | success rate, last {LATE_SCENES} scenes | SSD's successes: median position "
        "error (cm) | median angle error (deg) | within cond. (1) |",
        "|---|---|---|---|---|",
    ]
    for run, entry in record.items():
        s = entry["settled"]
        if s:
            lines.append(
                f"| {run} | {100 * s['success_rate']:.0f} % | "
                f"{s['ssd_median_position_error_cm']:.2f} | "
                f"{s['ssd_median_angle_error_deg']:.1f} | {100 * s['ssd_cond1_share']:.0f} % |"
            )
    return "\n".join(lines)


def main() -> None:
    record = run_record_from_command_line(__doc__.splitlines()[0], drift)
    print(markdown(record))


if __name__ == "__main__":
    main()
