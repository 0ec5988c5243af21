"""The S a finished (or running) loop gave its own successful trials, read from its datasets.

For each run root: the last trials version's S (`grasp.score`, as the run last rescored it) of
the successes, by where the simulator says they were (within 1 cm by angle band, beyond 1 cm),
the share of them the teaching signal's y (`grasp.label`) called "the same" as the optimum
pre-samples, by the same bands, and the sum of S over the successes of the first scenes, the
pull the proposed loss had while the detector was still far from the design. And what a
stricter count threshold would make of y on the same successes (the run's own camera-2
images against its optimum pre-samples, at the calibrated threshold, the largest and the 90th
percentile optimum-pair count): whether any threshold parts the bands condition (1) cuts.
Reads the run's datasets only: no world, no network.

    .venv/bin/python -m benchmarks.investigations.bench_run_scores --label NAME ROOT [ROOT ...]

Merges {label: {root: ...}} into benchmarks/results/bench_run_scores.json.
"""

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS, band_means, machine_record
from siamgrasp.datasets import RunStore, read_side_images, read_trial_table
from siamgrasp.datasets.features import ANGLE_ERROR, LABEL, POSITION_ERROR, SCORE, SUCCESS
from siamgrasp.datasets.metrics import COLLECT_EVENT
from siamgrasp.datasets.records import LABEL_SAME
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.teaching import pair_counts_within
from siamgrasp.pipeline.score import load_presample_set
from siamgrasp.robot import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.viz.run_data import load_metrics

OUT = RESULTS / "bench_run_scores.json"
EARLY_SCENES = (10, 17, 25)  # 17: where the turned-pre-sample runs were paused


def trials_per_scene(root: Path) -> list[int]:
    return [e["trials"] for e in load_metrics(root) if e["event"] == COLLECT_EVENT]


def y_same_by_threshold(store: RunStore, trials: Path, rows: np.ndarray) -> dict:
    """Per count threshold, 1.0 where y would call trial `rows` the same as the optimum."""
    _, _, teaching = load_siamese(store.latest("sn", kind="checkpoint").path)
    pre = load_presample_set(store.latest("presamples"))
    if teaching.rule != "one_count":  # the stricter thresholds below are one count's
        return {}
    same_pairs = pair_counts_within(pre.optimum_images, teaching.pixel_threshold)
    thresholds = {
        "calibrated": teaching.count_threshold,
        "largest optimum pair": float(same_pairs.max()),
        "90th percentile optimum pair": float(np.percentile(same_pairs, 90)),
    }
    sides = read_side_images(trials, rows)
    out = {}
    for name, threshold in thresholds.items():
        signal = dataclasses.replace(teaching, count_threshold=threshold, balanced_accuracy=None)
        labels = [signal.label_against(i, pre.optimum_images, pre.optimum_groups) for i in sides]
        out[name] = (round(threshold), np.asarray(labels) == LABEL_SAME)
    return out


def stricter_y(store: RunStore, trials: Path, angle, near, one_to_two_cm) -> dict:
    """`y_same_by_threshold` on the successes within 2 cm, by band as `run_scores` reports y."""
    rows = np.flatnonzero(near | one_to_two_cm)
    out = {}
    for name, (threshold, same_rows) in y_same_by_threshold(store, trials, rows).items():
        same = np.zeros(len(angle))
        same[rows] = same_rows
        out[name] = {
            "count_threshold": threshold,
            "within_1cm_y_same_by_angle": band_means(same, angle, near, "share_y_same"),
            "1_to_2cm_share_y_same": round(float(same[one_to_two_cm].mean()), 3),
        }
    return out


def run_scores(root: Path) -> dict:
    store = RunStore(root)
    trials = store.versions("trials")[-1].path
    table = read_trial_table(trials)
    success = table[SUCCESS].astype(bool)
    score, angle, position = table[SCORE], table[ANGLE_ERROR], table[POSITION_ERROR]
    near = success & (position < STRICT_POSITION_CM)
    same = (table[LABEL] == LABEL_SAME).astype(np.float64)
    one_to_two_cm = success & ~near & (position < 2 * STRICT_POSITION_CM)
    ends = np.cumsum(trials_per_scene(root))
    early = {}
    for scenes in EARLY_SCENES:
        if scenes <= len(ends):
            first = np.arange(len(score)) < ends[scenes - 1]
            early[str(scenes)] = {
                "sum_S_successes": round(float(score[success & first].sum()), 2),
                "successes": int((success & first).sum()),
                "straight_within_1cm": int((near & first & (angle < STRICT_ANGLE_DEG)).sum()),
            }
    return {
        "scenes": len(ends),
        "trials": len(score),
        "successes": int(success.sum()),
        "within_1cm_S_by_angle": band_means(score, angle, near),
        "beyond_1cm_mean_S": round(float(score[success & ~near].mean()), 3),
        # y is what the SN is taught: the share of each band the pixel count calls "the same"
        "within_1cm_y_same_by_angle": band_means(same, angle, near, "share_y_same"),
        "1_to_2cm_share_y_same": round(float(same[one_to_two_cm].mean()), 3),
        "y_at_stricter_thresholds": stricter_y(store, trials, angle, near, one_to_two_cm),
        "first_scenes": early,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--label", required=True, help="what the runs are (the JSON key)")
    parser.add_argument("roots", nargs="+", type=Path)
    args = parser.parse_args()
    results = json.loads(OUT.read_text()) if OUT.is_file() else {"runs": {}, "machines": []}
    results["runs"][args.label] = {str(root): run_scores(root) for root in args.roots}
    results["machines"].append(machine_record())
    OUT.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results["runs"][args.label], indent=1))


if __name__ == "__main__":
    main()
