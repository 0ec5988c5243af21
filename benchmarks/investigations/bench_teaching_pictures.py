"""Where y calls a grasp "the same" as the optimum, by place and angle, for each teaching rule.

The rules: one count over camera 2's whole image (Section III-D as written) against one
count per camera picture, each with its own calibrated threshold ("different" when any
picture is).

y is one count of changed pixels, so with two pictures stacked in camera 2's image the
picture that changes most for a cue sets y: at an end design the closing-axis picture's
place cue outweighs the above picture's angle cue. Each camera's pair compared on its own
(the paper's test applied per camera) keeps each cue at its own scale. This measures both
rules on the same images, in world `soft_two_views` (soft-finger pads, converged noslip)
unless told otherwise: the pre-samples of the presample stage (made in memory, its
default config), each rule calibrated on them as the score stage calibrates, then fresh
grasps at the design, moved along the cylinder and turned, each labelled against the
optimum pre-samples as `TeachingSignal.label_against` labels a trial. Reported per
(|offset| band, |skew| band): the share called "the same", and the balanced accuracy of
"the same" against condition (1) (within 1 cm and 5 deg).

`clutter` (`--clutter`, merged into the record): the loop's trials are in scenes of 5
objects, the pre-samples of one. Camera 2 looking down used to draw the objects lying on the
table below the held one; this grasps each design straight and turned in 5-object scenes and
labels them by both rules, with the other objects drawn (the world before; the same world
with `PickingWorld._only_held_object_drawn` turned off here) and left out (the world now), and
records the per-picture counts of the same grasp alone against among 4 more objects.

    .venv/bin/python -m benchmarks.investigations.bench_teaching_pictures
        [--designs left,right,center] [--world soft_two_views] [--side-view VIEW]
        [--noslip-iterations N] [--scenes 3] [--out ...json] [--clutter]

(bench_teaching_pictures_oblique_above_point.json: --world point_two_views
--side-view oblique_and_above --noslip-iterations 30.)
"""

import argparse
import contextlib
import dataclasses
import itertools
import json
import os
from pathlib import Path

import numpy as np

from benchmarks.common import (
    add_world_options,
    grasp_at_design,
    machine_record,
    world_from_options,
    world_settings,
)
from siamgrasp.models.teaching import (
    DEFAULT_PIXEL_THRESHOLD,
    TEACHING_RULES,
    calibrate,
    picture_difference_counts,
)
from siamgrasp.pipeline.presample import PresampleConfig, make_presamples
from siamgrasp.robot import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import side_view_pictures

OFFSETS_CM = (0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0, -2.0)  # along the cylinder
SKEWS_DEG = (0, 3, -3, 5, -5, 8, -8, 10, -10, 15, -15, 20, -20)
OFFSET_BANDS_CM = (0.0, 0.75, 1.25, 2.5)  # |offset| bands: 0-0.5, 1, 1.5-2 cm
SKEW_BANDS_DEG = (0.0, 4.0, 9.0, 12.0, 25.0)  # |skew| bands: 0-3, 5-8, 10, 15-20 deg
CLUTTER_OBJECTS = 5  # the loop's scenes (CollectConfig's n_obj)
CLUTTER_SKEWS_DEG = (0, 5, -5, 10, -10)


def probe(world: PickingWorld, scenes: int, seed: int) -> list[dict]:
    """Every (offset, skew) grasp at the design of `scenes` fresh scenes that held."""
    rows = []
    for scene, offset, skew in itertools.product(range(scenes), OFFSETS_CM, SKEWS_DEG):
        outcome = grasp_at_design(world, seed + scene, skew, offset)
        if outcome.success and outcome.side is not None:
            rows.append({"offset_cm": offset, "skew_deg": skew, "image": outcome.side})
    return rows


def band(value: float, edges: tuple[float, ...]) -> int:
    return int(np.searchsorted(edges, abs(value), side="right")) - 1


def shares(rows: list[dict], same: np.ndarray) -> dict:
    """Share called "the same" per (|offset| band, |skew| band), with n."""
    out = {}
    for i, j in itertools.product(range(len(OFFSET_BANDS_CM) - 1), range(len(SKEW_BANDS_DEG) - 1)):
        picked = [
            k
            for k, r in enumerate(rows)
            if band(r["offset_cm"], OFFSET_BANDS_CM) == i
            and band(r["skew_deg"], SKEW_BANDS_DEG) == j
        ]
        key = (
            f"{OFFSET_BANDS_CM[i]}-{OFFSET_BANDS_CM[i + 1]}cm/"
            f"{SKEW_BANDS_DEG[j]}-{SKEW_BANDS_DEG[j + 1]}deg"
        )
        out[key] = {"same": round(float(same[picked].mean()), 3), "n": len(picked)}
    return out


def against_condition1(rows: list[dict], same: np.ndarray) -> dict:
    """How well "the same" agrees with condition (1): each side's hit rate, and their mean."""
    ok = np.array(
        [
            abs(r["offset_cm"]) <= STRICT_POSITION_CM and abs(r["skew_deg"]) <= STRICT_ANGLE_DEG
            for r in rows
        ]
    )
    inside, outside = float(same[ok].mean()), float(1.0 - same[~ok].mean())
    return {
        "same_within": round(inside, 3),
        "different_beyond": round(outside, 3),
        "balanced_accuracy": round(0.5 * (inside + outside), 3),
        "n_within": int(ok.sum()),
        "n_beyond": int((~ok).sum()),
    }


def calibrated_rules(world: PickingWorld, seed: int) -> tuple[list, dict]:
    """The presample stage's pre-samples (made in memory, one object each) and each rule's
    signal calibrated on them as the score stage calibrates: (optimum images, {rule: signal})."""
    pre = make_presamples(world, PresampleConfig(), seed)
    optimal = [p.image_side for p in pre if p.optimal]
    suboptimal = [p.image_side for p in pre if not p.optimal]
    pictures = side_view_pictures(world.config.scene.side_view)
    rules = {r: calibrate(optimal, suboptimal, rule=r, pictures=pictures) for r in TEACHING_RULES}
    return optimal, rules


def measure(world_config: WorldConfig, scenes: int, seed: int) -> dict:
    world = PickingWorld(world_config)
    optimal, rules = calibrated_rules(world, seed)
    rows = probe(world, scenes, seed + 1000)
    out = {}
    for rule, teaching in rules.items():
        same = np.array([teaching.label_against(r["image"], optimal) == 0 for r in rows])
        out[rule] = {
            "teaching": teaching.to_dict(),
            "against_condition1": against_condition1(rows, same),
            "same_by_band": shares(rows, same),
        }
    return out


def clutter_scene(world: PickingWorld, scene: int, skew_deg: float, n_objects: int):
    """The first object of a fresh scene of `n_objects` grasped at its design, turned."""
    world.reset(seed=scene, n_objects=n_objects)
    pose = world.optimum_grasps()[0]
    return world.grasp(pose.x, pose.y, pose.theta + np.radians(skew_deg))


def clutter_labels(world: PickingWorld, optimal: list, rules: dict, scenes: range) -> dict:
    """Share of straight / turned grasps at the design in 5-object scenes each rule calls
    "the same", and the counts of the straight grasp alone against in the clutter."""
    pictures = side_view_pictures(world.config.scene.side_view)
    same = {r: {abs(k): [] for k in CLUTTER_SKEWS_DEG} for r in rules}
    alone_vs_clutter = []
    for scene, skew in itertools.product(scenes, CLUTTER_SKEWS_DEG):
        outcome = clutter_scene(world, scene, skew, CLUTTER_OBJECTS)
        if not outcome.success:
            continue
        for rule, teaching in rules.items():
            same[rule][abs(skew)].append(teaching.label_against(outcome.side, optimal) == 0)
        if skew == 0:
            alone = clutter_scene(world, scene, 0.0, 1).side
            counts = picture_difference_counts(
                alone, outcome.side, DEFAULT_PIXEL_THRESHOLD, pictures
            )
            alone_vs_clutter.append(counts.tolist())
    return {
        "same_by_skew_deg": {
            rule: {str(k): round(float(np.mean(v)), 3) for k, v in by_skew.items()}
            for rule, by_skew in same.items()
        },
        "n_by_skew_deg": {str(k): len(v) for k, v in same[TEACHING_RULES[0]].items()},
        "alone_vs_clutter_counts_per_picture": alone_vs_clutter,
    }


def clutter(world_config: WorldConfig, scenes: int, seed: int) -> dict:
    """`clutter` above for one design: the other objects drawn (before) and not (now)."""
    world = PickingWorld(world_config)
    optimal, rules = calibrated_rules(world, seed)  # single objects: no clutter
    span = range(seed + 2000, seed + 2000 + scenes)
    out = {"objects_left_out": clutter_labels(world, optimal, rules, span)}
    world._only_held_object_drawn = lambda held: contextlib.nullcontext()  # the world before
    out["objects_drawn"] = clutter_labels(world, optimal, rules, span)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--designs", default="left,right,center")
    add_world_options(parser, default="soft_two_views")
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/bench_teaching_pictures.json")
    )
    parser.add_argument("--clutter", action="store_true", help="only `clutter`, into --out")
    args = parser.parse_args()
    world = world_from_options(parser, args)
    designs = args.designs.split(",")
    if args.clutter:
        record = json.loads(args.out.read_text())
        record["clutter"] = {
            "machine": machine_record(),
            "settings": {
                "scenes": args.scenes,
                "objects": CLUTTER_OBJECTS,
                "skews_deg": CLUTTER_SKEWS_DEG,
            },
            "designs": {
                d: clutter(dataclasses.replace(world, optimum=d), args.scenes, args.seed)
                for d in designs
            },
        }
        record["clutter"]["machine"]["load_average_at_end"] = os.getloadavg()
        args.out.write_text(json.dumps(record, indent=2) + "\n")
        print(json.dumps(record["clutter"]["designs"], indent=2))
        return
    record = {
        "machine": machine_record(),
        "settings": {
            **world_settings(args.world, world),
            "scenes": args.scenes,
            "seed": args.seed,
            "offsets_cm": OFFSETS_CM,
            "skews_deg": SKEWS_DEG,
            "presamples": dataclasses.asdict(PresampleConfig()),
        },
        "designs": {
            design: measure(dataclasses.replace(world, optimum=design), args.scenes, args.seed)
            for design in designs
        },
    }
    record["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record["designs"], indent=2))


if __name__ == "__main__":
    main()
