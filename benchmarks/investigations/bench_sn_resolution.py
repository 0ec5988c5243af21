"""How well S resolves the optimum at each design, by the SN's input size or precision.

For the cylinder's centre, left and right designs: pre-samples, then random-policy trials at
the loop's own angle spread (RandomPolicyConfig's default), then the `score` stage from the
pre-trained SN at several `SiameseConfig.input_size` values (and training precisions), all on
the same trials (one content hash per design). Per row: Spearman of S against the position
error and ROC AUC of "within 1 cm" over the successful trials, Spearman of S against the
angle error among those within ANGLE_RANKED_WITHIN_CM, the mean S and the share the pixel
teaching signal calls "same" as the optimum (y) per band of position error, and the score
stage's wall time. The input size (or the precision) is the one setting that changes
between rows; `--world` (its SN's teaching rule included), `--side-view` and
`--noslip-iterations` choose the cell, recorded in the settings.

    .venv/bin/python -m benchmarks.investigations.bench_sn_resolution [--sizes 32,64]
        [--scenes 30] [--world point_one_view]
        [--spread-deg 5 --out benchmarks/results/bench_sn_resolution_spread5.json]
        [--sizes 32 --precisions fp32,bf16 --out benchmarks/results/bench_sn_precision.json]
        [--sizes 32 --side-view oblique --noslip-iterations 30 --out ...json]
        [--suboptimal-min-cm 1.0]  (sub-optimal pre-samples nearer the optimum: the teaching
        signal's count threshold is the mid-gap between them and the optimum's)
        [--score-seed 1]  (another SN training on the same trials: the spread of S's figures)
        [--suboptimal-skew-share 0.5]  (half the sub-optimal pre-samples turned 10-30 deg at
        the design instead of moved along the object)

The records made before the named worlds taught y by one count over camera 2's image in
every cell: with pictures stacked (closing_axis_and_above, oblique_and_above) they are
`--world soft_one_view` or `point_one_view` with `--side-view VIEW --noslip-iterations 30`.
"""

import argparse
import dataclasses
import itertools
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import (
    ANGLE_BANDS_DEG,
    add_world_options,
    machine_record,
    world_from_options,
    world_settings,
)
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.datasets.features import ANGLE_ERROR, LABEL, POSITION_ERROR, SCORE, SUCCESS
from siamgrasp.datasets.records import LABEL_SAME
from siamgrasp.models.grasp_score import DEFAULT_SCORING, ranking_figures, spearman
from siamgrasp.models.siamese import SiameseConfig
from siamgrasp.pipeline.collect import CollectConfig, collect
from siamgrasp.pipeline.presample import PresampleConfig, presample
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.score import score
from siamgrasp.pipeline.threads import pin_process_threads
from siamgrasp.sim import WorldConfig
from siamgrasp.worlds import in_world

BANDS_CM = ((0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 100.0))
# S must rank the angle among grasps near the optimum (far ones it rejects on position).
ANGLE_RANKED_WITHIN_CM = 2.0
SEEDS = {"presample": 0, "collect": 1, "score": 0}
PRESAMPLES = PresampleConfig()  # the pre-sample defaults the options start from


def design_figures(
    root: Path,
    design: str,
    rows: dict[str, SiameseConfig],
    scenes: int,
    policy: RandomPolicyConfig,
    world: WorldConfig,
    presamples: PresampleConfig,
    seeds: dict[str, int],
) -> dict:
    store = RunStore(root)
    quiet = lambda _line: None  # noqa: E731
    world = dataclasses.replace(world, optimum=design)
    presample(store, seed=seeds["presample"], config=presamples, world=world, log=quiet)
    trials = collect(
        store,
        episodes=scenes,
        seed=seeds["collect"],
        config=CollectConfig(),
        world=world,
        policy=policy,
        log=quiet,
    ).version
    out = {"trials": trials.ref, "trials_content_hash": trials.content_hash}
    for row, config in rows.items():
        started = time.perf_counter()
        _, scored = score(
            store,
            seed=seeds["score"],
            config=config,
            trials=trials,
            continue_latest=False,
            log=quiet,
        )
        out[row] = {
            **s_figures(scored.version.path),
            "score_stage_s": round(time.perf_counter() - started, 1),
        }
    return out


def sn_row(size: int, precision: str) -> str:
    """A row's key; fp32 rows keep the key of the records made before the SN had a precision."""
    return f"input_size_{size}" + ("" if precision == "fp32" else f"_{precision}")


def s_figures(trials: Path) -> dict:
    table = read_trial_table(trials)
    ok = table[SUCCESS].astype(bool)
    S = table[SCORE][ok].astype(np.float64)
    error = table[POSITION_ERROR][ok].astype(np.float64)
    angle = table[ANGLE_ERROR][ok].astype(np.float64)
    same = table[LABEL][ok] == LABEL_SAME
    bands = {}
    for low, high in BANDS_CM:
        inside = (error >= low) & (error < high)
        bands[f"{low:g}-{high:g} cm"] = {
            "n": int(inside.sum()),
            "mean_S": float(S[inside].mean()) if inside.any() else None,
            "y_same_share": float(same[inside].mean()) if inside.any() else None,
        }
    near = error < ANGLE_RANKED_WITHIN_CM
    by_angle = {}
    for low, high in ANGLE_BANDS_DEG:
        inside = near & (angle >= low) & (angle < high)
        by_angle[f"{low:g}-{high:g} deg"] = {
            "n": int(inside.sum()),
            "mean_S": float(S[inside].mean()) if inside.any() else None,
            "y_same_share": float(same[inside].mean()) if inside.any() else None,
        }
    return {
        "n_successes": int(ok.sum()),
        **ranking_figures(S, error, error < 1.0),
        "angle_within_cm": {
            "cm": ANGLE_RANKED_WITHIN_CM,
            "n": int(near.sum()),
            "spearman": spearman(S[near], angle[near]) if near.sum() > 2 else None,
            "mean_S_by_angle_error": by_angle,
        },
        "mean_S_by_position_error": bands,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="32,64")
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--designs", default="center,left,right")
    parser.add_argument(
        "--precisions", default="fp32", help="SN training precisions, e.g. fp32,bf16 (rows)"
    )
    parser.add_argument(
        "--spread-deg",
        type=float,
        default=RandomPolicyConfig().angle_spread_deg,
        help="the random policy's angle spread (default: the loop's own)",
    )
    add_world_options(parser, default="point_one_view")
    parser.add_argument(
        "--suboptimal-min-cm",
        type=float,
        default=PresampleConfig().suboptimal_min_cm,
        help="nearest offset of a sub-optimal pre-sample (PresampleConfig's)",
    )
    parser.add_argument(
        "--suboptimal-skew-share",
        type=float,
        default=PresampleConfig().suboptimal_skew_share,
        help="share of the sub-optimal pre-samples turned at the design (PresampleConfig's)",
    )
    parser.add_argument(
        "--suboptimal-skew-deg",
        default=f"{PRESAMPLES.suboptimal_skew_min_deg:g},{PRESAMPLES.suboptimal_skew_max_deg:g}",
        help="min,max |skew| of a turned sub-optimal pre-sample (PresampleConfig's)",
    )
    parser.add_argument(
        "--score-seed",
        type=int,
        default=SEEDS["score"],
        help="the score stage's seed (the SN's training draws): its spread on the same trials",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/bench_sn_resolution.json")
    )
    args = parser.parse_args()
    world = world_from_options(parser, args)
    sn = in_world(SiameseConfig(), args.world)  # the world's teaching rule
    pin_process_threads()
    sizes = [int(s) for s in args.sizes.split(",")]
    precisions = args.precisions.split(",")
    rows = {
        sn_row(size, precision): dataclasses.replace(sn, input_size=size, train_precision=precision)
        for size, precision in itertools.product(sizes, precisions)
    }
    policy = RandomPolicyConfig(angle_spread_deg=args.spread_deg)
    presamples = PresampleConfig(
        suboptimal_min_cm=args.suboptimal_min_cm,
        suboptimal_skew_share=args.suboptimal_skew_share,
        suboptimal_skew_min_deg=float(args.suboptimal_skew_deg.split(",")[0]),
        suboptimal_skew_max_deg=float(args.suboptimal_skew_deg.split(",")[1]),
    )
    seeds = {**SEEDS, "score": args.score_seed}
    record = {
        "machine": machine_record(),
        "settings": {
            "scenes": args.scenes,
            "objects_per_scene": CollectConfig().n_obj,
            "policy_angle_spread_deg": args.spread_deg,
            **world_settings(args.world, world),
            "presample": dataclasses.asdict(presamples),
            "sn": sn.to_dict(),  # input_size and train_precision: the rows
            "score_norm": DEFAULT_SCORING.norm,
            "sizes": sizes,
            "precisions": precisions,
            "seeds": seeds,
        },
        "designs": {},
    }
    with tempfile.TemporaryDirectory(prefix="bench-sn-resolution-") as work:
        for design in args.designs.split(","):
            record["designs"][design] = design_figures(
                Path(work) / design,
                design,
                rows,
                args.scenes,
                policy,
                world,
                presamples,
                seeds,
            )
            print(design, json.dumps(record["designs"][design], indent=1), flush=True)
    record["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
