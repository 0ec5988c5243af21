"""Which side of the optimum the online loop grasps: signed offsets in the object's frame.

The trial records hold the position error as a distance and the optimum's yaw modulo pi, so
they cannot tell a grasp inward of an end design from one outward of it. This benchmark
rebuilds each collection scene from its seed (the objects' poses before its first trial),
matches every successful trial to its object by the optimum the record holds, and reports
the offset along the object from the design point, signed + toward the object's middle
("inward"; for the centre design + is toward the marked end), with S by band. Then it runs
the run's last SSD checkpoint on fresh single-object scenes and reports where its first
candidate lies, the same way. Beside the offset it reports each grasp's skew, the signed
angle from the design's grasp yaw: whether the loop's angle error is one bias or a spread.
Last, `sn_by_skew`: the run's last SN on fresh grasps at the design (and 1 cm either side),
straight and skewed, in the run's own world (its pre-samples' recorded cell): S, how often
the teaching signal calls the picture "the same" as the optimum, and the in-hand yaw and the
place on the object as held (the pads' point against the designed one);
whether S can tell the loop a commanded skew at all.

    .venv/bin/python -m benchmarks.investigations.bench_end_bias \
        --base benchmarks/results/compare_medium/spread10 --designs left,right \
        [--method proposed --seed 0] [--out ...json]
"""

import argparse
import itertools
import json
import os
from pathlib import Path

import numpy as np
import torch

from benchmarks.common import grasp_at_design, machine_record, world_of_record
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.datasets.features import (
    EPISODE_INDEX,
    N_OBJECTS,
    OPTIMUM_POSE,
    POSE,
    SCORE,
    SOURCE,
    SUCCESS,
)
from siamgrasp.datasets.records import LABEL_SAME, SOURCE_SSD
from siamgrasp.models.grasp_score import ScoreConfig
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.sn_training import score_images
from siamgrasp.pipeline.proposer import ssd_proposer
from siamgrasp.pipeline.score import load_presample_set
from siamgrasp.pipeline.seeding import derive_seed
from siamgrasp.pipeline.threads import pin_process_threads
from siamgrasp.robot import STRICT_POSITION_CM, wrap_angle
from siamgrasp.sim import PickingWorld, WorldConfig

BANDS_CM = (-10.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 12.0)  # signed offset bands of the S table
MATCH_CM = 0.5  # a trial's object: the one whose optimum at the scene's reset is this near
PROBE_SCENES = 40  # fresh single-object scenes the last checkpoint is probed on
SN_PROBE_SCENES = 4  # fresh single-object scenes the last SN is probed on
SN_PROBE_SKEWS_DEG = (0, 5, 10, 20, 30, 45)  # each but 0 tried with both signs
SN_PROBE_OFFSETS_CM = (0.0, 1.0, -1.0)  # along the object, signed + inward


def inward(world: PickingWorld, along_cm: float) -> float:
    """An offset along the object (+ toward the marked end), signed + toward its middle."""
    return -along_cm if world.design.x > 0 else along_cm


def skew_deg(theta: float, design_theta: float) -> float:
    """A grasp's angle from the design's, signed, in degrees within (-90, 90]."""
    return float(np.degrees(wrap_angle(theta - design_theta)))


def loop_offsets(world: PickingWorld, root: Path, seed: int) -> list[dict]:
    """Every successful collection trial of the run that matches an object at its scene's
    reset (objects pushed by an earlier trial are left out): scene, source, S, offset."""
    table = read_trial_table(RunStore(root).latest("trials").path)
    rows = []
    for scene in np.unique(table[EPISODE_INDEX]):
        frames = np.flatnonzero(table[EPISODE_INDEX] == scene)
        n_objects = int(table[N_OBJECTS][frames].max())
        world.reset(seed=derive_seed(seed, "scene", int(scene)), n_objects=n_objects)
        optima = np.array([(p.x, p.y) for p in world.optimum_grasps()])
        for k in frames[table[SUCCESS][frames]]:
            distance = np.hypot(*(optima - table[OPTIMUM_POSE][k][:2]).T) * 100.0
            if distance.min() > MATCH_CM:
                continue
            x, y = (float(v) for v in table[POSE][k][:2])
            along, _ = world.offset_from_design(x, y)[int(distance.argmin())]
            rows.append(
                {
                    "scene": int(scene),
                    "ssd": bool(table[SOURCE][k] == SOURCE_SSD),
                    "S": round(float(table[SCORE][k]), 4),
                    "inward_cm": round(inward(world, along), 3),
                    "skew_deg": round(skew_deg(table[POSE][k][2], table[OPTIMUM_POSE][k][2]), 2),
                }
            )
    return rows


def s_by_band(rows: list[dict]) -> list[dict]:
    offsets = np.array([r["inward_cm"] for r in rows])
    scores = np.array([r["S"] for r in rows])
    bands = []
    for low, high in itertools.pairwise(BANDS_CM):
        inside = (offsets > low) & (offsets <= high)
        mean = float(scores[inside].mean()) if inside.any() else None
        bands.append({"inward_cm": [low, high], "n": int(inside.sum()), "mean_S": mean})
    return bands


def probe_checkpoint(world: PickingWorld, root: Path) -> dict:
    """Where the last checkpoint's first candidate lies on fresh single-object scenes."""
    checkpoint = RunStore(root).latest("ssd", kind="checkpoint")
    propose = ssd_proposer(checkpoint, world.camera, fallback_to_best=True)
    offsets = []
    for i in range(PROBE_SCENES):
        world.reset(seed=derive_seed(0, "end-bias-probe", i), n_objects=1)
        first = propose(world.observe().top)[0]
        along, across = world.offset_from_design(first.x, first.y)[0]
        skew = skew_deg(first.theta, world.optimum_grasps()[0].theta)
        offsets.append((inward(world, along), across, skew))
    along = np.array([o[0] for o in offsets])
    skews = np.array([o[2] for o in offsets])
    return {
        "checkpoint": checkpoint.ref,
        "scenes": PROBE_SCENES,
        "inward_cm_quartiles": np.round(np.percentile(along, [5, 25, 50, 75, 95]), 2).tolist(),
        "share_inward": float(np.mean(along > 0)),
        "share_within_condition_1_cm": float(
            np.mean(np.hypot(along, [o[1] for o in offsets]) <= STRICT_POSITION_CM)
        ),
        "skew_deg": spread(skews),
    }


def recorded_world(root: Path) -> WorldConfig:
    """The cell the run's pre-samples were made in (its provenance), options included."""
    return world_of_record(RunStore(root).latest("presamples").config["world"])


@torch.no_grad()
def probe_sn(world: PickingWorld, root: Path, norm: str) -> list[dict]:
    """`sn_by_skew` above: per skew and offset, S (norm `norm`), the share y calls the same
    and the as-held yaw and place, over both signs of the skew and SN_PROBE_SCENES scenes."""
    store = RunStore(root)
    net, config, teaching = load_siamese(store.latest("sn", kind="checkpoint").path)
    pre = load_presample_set(store.latest("presamples"))
    scoring = ScoreConfig(norm=norm)
    rows = []
    for offset, skew in itertools.product(SN_PROBE_OFFSETS_CM, SN_PROBE_SKEWS_DEG):
        S, same, held, held_cm, success = [], [], [], [], []
        for scene, sign in itertools.product(range(SN_PROBE_SCENES), (1, -1) if skew else (1,)):
            scene_seed = derive_seed(0, "end-bias-sn-probe", scene)
            outcome = grasp_at_design(world, scene_seed, sign * skew, inward(world, offset))
            success.append(outcome.success)
            if not outcome.success:
                continue
            scores, _ = score_images(
                net, outcome.side[None], pre.optimum_images, config, scoring, pre.optimum_groups
            )
            S.append(float(scores[0]))
            label = teaching.label_against(outcome.side, pre.optimum_images, pre.optimum_groups)
            same.append(label == LABEL_SAME)
            held.append(outcome.held_angle_error_deg)
            held_cm.append(outcome.held_position_error_cm)
        rows.append(
            {
                "inward_cm": offset,
                "skew_deg": skew,
                "success": float(np.mean(success)),
                "mean_S": round(float(np.mean(S)), 3) if S else None,
                "share_same": round(float(np.mean(same)), 3) if same else None,
                "held_yaw_deg_median": round(float(np.median(held)), 2) if held else None,
                "held_position_cm_median": (
                    round(float(np.median(held_cm)), 2) if held_cm else None
                ),
            }
        )
    return rows


def spread(skews: np.ndarray) -> dict:
    """Signed skews' mean (a bias) against their spread (sd, median of the absolute value)."""
    return {
        "n": int(skews.size),
        "mean": round(float(skews.mean()), 2),
        "sd": round(float(skews.std(ddof=1)), 2) if skews.size > 1 else None,
        "median_abs": round(float(np.median(np.abs(skews))), 2),
    }


def measure(base: Path, design: str, method: str, seed: int, norm: str) -> dict:
    root = base / f"cylinder-{design}" / method / f"seed{seed}"
    world = PickingWorld(recorded_world(root))
    rows = loop_offsets(world, root, seed)
    ssd_rows = [r for r in rows if r["ssd"]]
    scenes = sorted({r["scene"] for r in ssd_rows})
    return {
        "root": str(root),
        "design_x_cm": 100.0 * world.design.x,
        "successes_matched": len(rows),
        "ssd_trials": len(ssd_rows),
        "ssd_share_inward": float(np.mean([r["inward_cm"] > 0 for r in ssd_rows])),
        "ssd_median_inward_cm_by_scene": [
            round(float(np.median([r["inward_cm"] for r in ssd_rows if r["scene"] == s])), 2)
            for s in scenes
        ],
        "random_skew_deg": spread(np.array([r["skew_deg"] for r in rows if not r["ssd"]])),
        "ssd_skew_deg_by_scene": [
            spread(np.array([r["skew_deg"] for r in ssd_rows if r["scene"] == s])) for s in scenes
        ],
        "S_by_band": s_by_band(rows),
        "last_checkpoint": probe_checkpoint(world, root),
        "sn_by_skew": probe_sn(world, root, norm) if method == "proposed" else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--base", type=Path, required=True)
    parser.add_argument("--designs", default="left,right")
    parser.add_argument("--method", default="proposed")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--norm", default=ScoreConfig().norm, help="Eq. 6's norm of the run")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_end_bias.json"))
    args = parser.parse_args()
    pin_process_threads()
    record = {"benchmark": "bench_end_bias", "machine": machine_record()}
    record["runs"] = {
        d: measure(args.base, d, args.method, args.seed, args.norm) for d in args.designs.split(",")
    }
    record["machine"]["load_average_at_end"] = os.getloadavg()
    existing = json.loads(args.out.read_text()) if args.out.exists() else {}
    existing[f"{args.base} {args.method} seed{args.seed}"] = record
    args.out.write_text(json.dumps(existing, indent=2) + "\n")
    for design, run in record["runs"].items():
        bands = "; ".join(
            f"{b['inward_cm'][0]:g}..{b['inward_cm'][1]:g} cm: n={b['n']} S={b['mean_S'] or 0:.2f}"
            for b in run["S_by_band"]
            if b["n"]
        )
        probe = run["last_checkpoint"]
        print(
            f"{design}: SSD trials inward {run['ssd_share_inward']:.0%} of {run['ssd_trials']};"
            f" last checkpoint's first candidate inward (cm, 5/25/50/75/95 %)"
            f" {probe['inward_cm_quartiles']},"
            f" within 1 cm {probe['share_within_condition_1_cm']:.0%}"
            f"\n  S by inward offset: {bands}"
            f"\n  skew (deg): random trials {run['random_skew_deg']},"
            f" last checkpoint {probe['skew_deg']}"
        )


if __name__ == "__main__":
    main()
