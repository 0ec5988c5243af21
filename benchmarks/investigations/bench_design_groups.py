"""How S ranks grasps in a cell of several designed optima (kinds, sizes).

For each run root given (a `siamgrasp run` of a mixed or sized world): the final evaluation
(condition (1) overall and per kind or size, with its Wilson interval), and, over the
collected successful trials with the run's last SN, per design group (`group_of_slot` of the
grasped object: simulator truth, used here only to measure): mean S by band of position
error, Spearman(S, error), and how often the nearest optimum centre (what Eq. 6 measures S
against) is the trial's own group's. Also the centres and each group's spread in feature
space.

    .venv/bin/python -m benchmarks.investigations.bench_design_groups NAME=ROOT [NAME=ROOT ...]
        --out OUT.json [--settings "how the runs were made"]
"""

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks.common import machine_record
from siamgrasp.artifacts import PRESAMPLES, SN
from siamgrasp.datasets import RunStore, read_side_images, read_trial_table
from siamgrasp.datasets.features import OBJECT_INDEX, POSITION_ERROR, SCORE, SUCCESS
from siamgrasp.datasets.metrics import EVAL_EVENT, PER_KIND, PER_SIZE
from siamgrasp.models.grasp_score import optimum_centres, spearman
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.sn_training import embed_images
from siamgrasp.pipeline.collect import TRIALS
from siamgrasp.pipeline.score import load_presample_set
from siamgrasp.sim import WorldConfig
from siamgrasp.sim.config import group_label, group_of_slot
from siamgrasp.statistics import wilson_interval
from siamgrasp.viz.run_data import load_metrics

BANDS_CM = ((0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 100.0))
FINAL_KEYS = ("cond1", "cond2", "position_ok", "angle_ok", "held_cond1")


def run_figures(root: Path) -> dict:
    store = RunStore(root)
    presamples = store.latest(PRESAMPLES)
    recorded = presamples.config["world"]  # the cell the run's pre-samples were made in
    world = WorldConfig(object=recorded["object"], sizes=recorded.get("sizes", "1"))
    events = load_metrics(root)
    final = [e for e in events if e.get("event") == EVAL_EVENT][-1]
    trials = store.latest(TRIALS)
    table = read_trial_table(trials.path)
    rows = np.flatnonzero(table[SUCCESS].astype(bool))
    own = np.array([group_of_slot(world, int(i)) for i in table[OBJECT_INDEX][rows]])
    S, error = table[SCORE][rows].astype(float), table[POSITION_ERROR][rows].astype(float)
    record = {
        "world": {"object": world.object, "sizes": world.scales},
        "method": final.get("method"),
        "seed": final.get("seed"),
        "final_eval": final_figures(final),
        "collected_successes": len(rows),
    }
    sn = store.latest(SN, kind="checkpoint")
    if sn is None:  # the baseline: no SN, S = alpha = 1
        return record
    net, sn_config, _ = load_siamese(sn.path, "cpu")
    pre = load_presample_set(presamples)
    optimum = embed_images(net, pre.optimum_images, sn_config)
    centres = optimum_centres(optimum, pre.optimum_groups)
    points = embed_images(net, read_side_images(trials.path, rows), sn_config)
    nearest = np.linalg.norm(points[:, None, :] - centres[None], axis=2).argmin(axis=1)
    # Pre-samples made before design groups existed are all group 0: one centre for the cell.
    one_centre = len(centres) == 1
    groups = {}
    for g in range(world.n_design_groups):
        mine = own == g
        centre = centres[0 if one_centre else g]
        spread = np.linalg.norm(
            optimum[pre.optimum_groups == (0 if one_centre else g)] - centre, axis=1
        )
        agree = float((nearest[mine] == g).mean()) if mine.any() and not one_centre else None
        groups[group_label(world, g)] = {
            "successes": int(mine.sum()),
            "spearman_S_error": spearman(S[mine], error[mine]) if mine.sum() > 1 else None,
            "nearest_centre_is_own": agree,
            "centre": centre.round(4).tolist(),
            "optimum_spread_max": float(spread.max()),
            "by_position_error_cm": band_figures(S[mine], error[mine]),
        }
    centres_kind = "one for the cell (pre-samples without groups)" if one_centre else "per group"
    return record | {"centres": centres_kind, "groups": groups}


def final_figures(final: dict) -> dict:
    cond1, n = final["cond1"], final["trials"]
    return {k: final.get(k) for k in FINAL_KEYS} | {
        "trials": n,
        "cond1_wilson_95": wilson_interval(round(cond1 * n), n),
        "median_position_error_cm": final["median_position_error_cm"],
        "median_angle_error_deg": final["median_angle_error_deg"],
        PER_KIND: final.get(PER_KIND),
        PER_SIZE: final.get(PER_SIZE),
        "ssd_iterations": final["ssd_iterations"],
    }


def band_figures(S: np.ndarray, error: np.ndarray) -> dict:
    out = {}
    for low, high in BANDS_CM:
        band = (error >= low) & (error < high)
        name = f"{low:g}-{high:g}"
        out[name] = {"n": int(band.sum()), "mean_S": float(S[band].mean()) if band.any() else None}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", nargs="+", help="NAME=ROOT of a finished `siamgrasp run`")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--settings", default="", help="how the runs were made, for the record")
    args = parser.parse_args()
    runs = dict(item.split("=", 1) for item in args.runs)
    figures = {name: run_figures(Path(root)) for name, root in runs.items()}
    record = {
        "runs": figures,
        "roots": runs,
        "settings": args.settings,
        "machine": machine_record(),
    }
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    for name, fig in figures.items():
        final = fig["final_eval"]
        print(name, "cond1", final["cond1"], final["cond1_wilson_95"], final[PER_KIND] or "")
        for label, g in fig.get("groups", {}).items():
            bands = {
                k: (v["n"], v["mean_S"] and round(v["mean_S"], 2))
                for k, v in g["by_position_error_cm"].items()
            }
            print("  ", label, g["successes"], "nearest own", g["nearest_centre_is_own"], bands)


if __name__ == "__main__":
    main()
