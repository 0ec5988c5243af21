"""How the cell holds a skewed grasp: the in-hand yaw left after the jaws close, by skew.

Condition (1) asks for the commanded angle within 5 deg, while S sees only camera 2's image
of the held object; so what reaches camera 2 of a skewed grasp is the held object's own
misalignment. For each skew (deg, both signs) this grasps single cylinders at their designed
point (the centre design: no droop) and records success and the in-hand misalignment
(`held_angle_error_deg`: the pads' closing line against the designed closing axis, in the
object's frame) and the as-held point's error (cm).

Checks beside it:
- `noslip_closing`: the same grasps with noslip on while the jaws close too
  (`PhysicsConfig.noslip_while_closing`; the cell runs it, at 3 iterations, for the lift and
  hold only). MuJoCo's soft friction lets a contact creep under a steady tangential load,
  which noslip removes when it converges: if the cylinder turned by creep, it keeps its skew
  here. `noslip_30_closing`, `noslip_100_closing`: the same at 30 and 100 iterations:
  converged where the two agree.
- `rigid_jam_deg`: the skew below which two rigid Coulomb contacts would hold the cylinder
  where it is, from the cell's geometry. A flat pad meets a skewed cylinder at its vertical
  edge, half a pad width off the grasp point, and the two pads at opposite edges; the two
  contact forces must then lie on the line joining the contacts, inside the friction cone
  about the cylinder's radial normal: axial offset <= mu * r, with the offset
  (r + w/2 sin t) tan t + w/2 cos t. Skews below it would stay in the hand; above it the
  cylinder would turn down to it.
- `camera2`: what camera 2 shows of a skew of 2, 5 and 10 deg, beside what it shows of a
  0.5 and 1 cm offset along the cylinder (the cue the SN learns), for the cell and the
  converged noslip, in each `SceneConfig.side_view`: pixels the teaching signal counts as
  different (300 px) and the mean |difference| at the SN's 32 px input.
- `end_design`: at the cylinder's left design (END_DESIGN: 5 cm from its middle, where a
  held cylinder hangs), whether a skew can make an off-design grasp look like the design to
  camera 2: pixels (300 px) between the straight grasp at the design and grasps 1.5 cm inward and
  outward along the cylinder, straight and at each skew, per view; where the closest skewed
  grasp is closer than the straight one, S (which sees only that image) would rank the
  skewed, off-design grasp above the straight one at the same place. Beside them, the
  design's own 5 deg skew (the larger of either sign): what an off-design grasp must stay
  clearly above for S to rank the design first.
- `phases` (`--phases`, written into the existing record): in which half of a trial a skew
  is lost, at each cylinder design in the converged world, with the pads' point contacts and
  with soft-finger ones (`GripperConfig.pad_contact`): the held place (cm from the designed
  point) and in-hand yaw once the jaws have closed on the table, and after the lift and hold,
  with the held axis's tilt from level; and `camera2` with soft-finger pads at every design,
  in each view.
- `sight_soft_finger` (`--views`, written into the existing record): `camera2` at every
  design and `end_design` at END_DESIGN with soft-finger pads and the converged noslip
  (world `soft_one_view`, its view swept), for the views named, measured side by side.

    .venv/bin/python -m benchmarks.investigations.bench_skew_hold [--scenes 6] [--sight-scenes 3]
    .venv/bin/python -m benchmarks.investigations.bench_skew_hold --phases [--scenes 4]
    .venv/bin/python -m benchmarks.investigations.bench_skew_hold --views VIEW... [--sight-scenes 3]
"""

import argparse
import dataclasses
import itertools
import json
import math
import os
from pathlib import Path
from typing import get_args

import numpy as np

from benchmarks.common import (
    design_pose,
    grasp_at_design,
    machine_record,
    noslip_world,
    with_view,
)
from siamgrasp.models.siamese import SiameseConfig, to_input
from siamgrasp.models.teaching import DEFAULT_PIXEL_THRESHOLD, pixel_difference_count
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import SideView
from siamgrasp.sim.objects import KINDS
from siamgrasp.worlds import CONVERGED_NOSLIP_ITERATIONS, in_world

SKEWS_DEG = (0, 3, 5, 8, 10, 13, 15, 17, 20, 25, 30, 45)
# noslip iterations for the converged variants: the second checks that the first converged.
CONVERGED_NOSLIP = (CONVERGED_NOSLIP_ITERATIONS, 100)
PHASE_SKEWS_DEG = (0, 5, 10, 20, 30, 45)  # each but 0 tried with both signs
SIGHT_SCENES = 3  # scenes of `camera2` (main's --sight-scenes default)
# The cell the variants depart from (point contacts), and the soft-finger pads' world (the
# converged noslip while closing); both with camera 2 along the closing axis, which
# `camera2` and `end_design` sweep.
POINT_WORLD = "point_one_view"
SOFT_WORLD = "soft_one_view"


def held_by_skew(world: PickingWorld, scenes: int, seed: int) -> dict:
    out = {}
    for skew in SKEWS_DEG:
        rows = []
        for scene in range(scenes):
            for sign in (1, -1):
                outcome = grasp_at_design(world, seed + scene, sign * skew, 0.0)
                rows.append(
                    (outcome.success, outcome.held_angle_error_deg, outcome.held_position_error_cm)
                )
        success, yaw, position = (
            np.array(column, dtype=float) for column in zip(*rows, strict=True)
        )
        out[str(skew)] = {
            "n": len(rows),
            "success": float(success.mean()),
            "held_yaw_deg_mean": round(float(np.nanmean(yaw)), 2),
            "held_yaw_deg_max": round(float(np.nanmax(yaw)), 2),
            "kept_share": round(float(np.nanmean(yaw)) / skew, 3) if skew else None,
            "held_position_cm_mean": round(float(np.nanmean(position)), 3),
        }
    return out


def rigid_jam_deg(radius: float, pad_half_width: float, mu: float) -> float:
    """The largest skew that two rigid Coulomb edge contacts hold (bisection; see above)."""

    def offset(t: float) -> float:
        return (radius + pad_half_width * math.sin(t)) * math.tan(t) + pad_half_width * math.cos(t)

    if offset(0.0) > mu * radius:
        return 0.0
    low, high = 0.0, math.radians(89.0)
    for _ in range(60):
        mid = (low + high) / 2
        low, high = (mid, high) if offset(mid) <= mu * radius else (low, mid)
    return math.degrees(low)


def contact_friction(world: PickingWorld) -> float:
    """The pad-object sliding friction MuJoCo uses: the larger of the two geoms' (slot 0)."""
    model = world.model
    pad = float(model.geom("pad_l").friction[0])
    body = model.body("obj0").id
    ours = [
        float(model.geom_friction[g][0]) for g in range(model.ngeom) if model.geom_bodyid[g] == body
    ]
    return max(pad, max(ours))


def held_by_phase(world: PickingWorld, scenes: int, seed: int) -> dict:
    """`phases` above: per skew, the cylinder's place and in-hand yaw in the pads once the
    jaws have closed on the table, and again after the lift and hold, with how steeply it
    then hangs (its axis against level; medians)."""
    out = {}
    for skew in PHASE_SKEWS_DEG:
        closed, lifted, tilt = [], [], []
        for scene, sign in itertools.product(range(scenes), (1, -1) if skew else (1,)):
            x, y, theta = design_pose(world, seed + scene, sign * skew, 0.0)
            held = world.object_indices_left[0]
            world._close_at(x, y, theta)  # the trial's own halves, measured between them
            closed.append(world._held_errors(held))
            world._lift_and_hold()
            lifted.append(world._held_errors(held))
            tilt.append(world._tilt_deg(held))
        out[str(skew)] = {
            f"{phase}_{name}": round(float(np.median([r[k] for r in rows])), 2)
            for phase, rows in (("closed", closed), ("lifted", lifted))
            for k, name in enumerate(("position_cm", "yaw_deg"))
        }
        out[str(skew)]["lifted_tilt_deg"] = round(float(np.median(tilt)), 2)
    return out


def held_image(world: PickingWorld, seed: int, skew_deg: float, offset_cm: float) -> np.ndarray:
    """Camera 2's image of `grasp_at_design`'s held cylinder."""
    outcome = grasp_at_design(world, seed, skew_deg, offset_cm)
    assert outcome.success, (seed, skew_deg, offset_cm)
    return outcome.side


def camera2_sight(world: PickingWorld, scenes: int, seed: int) -> dict:
    """What camera 2 shows of a skew, beside what it shows of an offset (the cue the SN
    learns): the pixels Section III-D's teaching signal counts as different (300 px, its
    default threshold) and the mean |difference| at the SN's input (to_input, [0, 1] x 255),
    each against the straight grasp at the design in the same scene."""
    size = SiameseConfig().input_size
    changes = {f"skew_{k}_deg": (k, 0.0) for k in (2, 5, 10)}
    changes |= {f"offset_{k}_cm": (0.0, k) for k in (0.5, 1.0)}
    counts: dict[str, list] = {name: [] for name in changes}
    for scene in range(scenes):
        straight = held_image(world, seed + scene, 0.0, 0.0)
        small = to_input(straight[None], size)
        for name, (skew, offset) in changes.items():
            image = held_image(world, seed + scene, skew, offset)
            count = pixel_difference_count(straight, image, DEFAULT_PIXEL_THRESHOLD)
            mean = 255 * float((to_input(image[None], size) - small).abs().mean())
            counts[name].append((count, mean))
    return {
        name: {
            "pixels_300": round(float(np.mean([c for c, _ in rows]))),
            "mean_abs_sn_input": round(float(np.mean([m for _, m in rows])), 2),
        }
        for name, rows in counts.items()
    }


END_DESIGN = "left"
END_OFFSET_CM = 1.5  # inward (toward the object's middle) and outward from the design
END_SKEWS_DEG = (5, 10, 20)


def pixels_from(reference: np.ndarray, world: PickingWorld, seed: int, skew: float, offset: float):
    """Pixels (300 px) between `reference` and `held_image`'s of the same scene."""
    image = held_image(world, seed, skew, offset)
    return pixel_difference_count(reference, image, DEFAULT_PIXEL_THRESHOLD)


def end_design_sight(world: PickingWorld, scenes: int, seed: int) -> dict:
    """`end_design` above, for a world at END_DESIGN: per offset, the straight grasp's
    pixels from the design's straight image, and the fewest any skew (either sign) gives."""
    inward = -math.copysign(END_OFFSET_CM, KINDS[world.config.object].design(END_DESIGN).x)
    scene_seeds = range(seed, seed + scenes)
    references = {scene: held_image(world, scene, 0.0, 0.0) for scene in scene_seeds}
    out = {}
    for side, offset in {"inward": inward, "outward": -inward}.items():
        straight, best, best_skew = [], [], []
        for scene, reference in references.items():
            straight.append(pixels_from(reference, world, scene, 0.0, offset))
            skewed = {
                sign * k: pixels_from(reference, world, scene, sign * k, offset)
                for k in END_SKEWS_DEG
                for sign in (1, -1)
            }
            closest = min(skewed, key=skewed.get)
            best.append(skewed[closest])
            best_skew.append(abs(closest))
        out[side] = {
            "straight_pixels_300": round(float(np.mean(straight))),
            "closest_skewed_pixels_300": round(float(np.mean(best))),
            "closest_skew_deg": float(np.mean(best_skew)),
        }
    design_skew = [
        max(pixels_from(reference, world, scene, k, 0.0) for k in (-5, 5))
        for scene, reference in references.items()
    ]
    out["design_skew_5_deg_pixels_300"] = round(float(np.mean(design_skew)))
    return out


def merge_into_record(out: Path, key: str, part: dict) -> None:
    """Write `part` as `key` of the existing record at `out`, and print it."""
    record = json.loads(out.read_text())
    record[key] = part
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(part, indent=2))


def write_phases(world: WorldConfig, scenes: int, seed: int, out: Path) -> None:
    """`phases` for each cylinder design in the converged world, into the record at `out`."""
    converged = noslip_world(world, CONVERGED_NOSLIP[0])
    soft = in_world(world, SOFT_WORLD)
    name = f"noslip_{CONVERGED_NOSLIP[0]}_closing"
    variants = {name: converged, f"{name}_soft_finger": soft}
    phases = {
        "machine": machine_record(),
        "settings": {"scenes": scenes, "seed": seed, "skews_deg": PHASE_SKEWS_DEG},
    }
    for variant_name, variant in variants.items():
        phases[variant_name] = {
            design: held_by_phase(
                PickingWorld(dataclasses.replace(variant, optimum=design)), scenes, seed
            )
            for design in KINDS[world.object].designs
        }
    phases["camera2_soft_finger"] = {
        f"{design}/{view}": camera2_sight(
            PickingWorld(with_view(dataclasses.replace(soft, optimum=design), view)),
            SIGHT_SCENES,
            seed,
        )
        for design in KINDS[world.object].designs
        for view in get_args(SideView)
    }
    phases["machine"]["load_average_at_end"] = os.getloadavg()
    merge_into_record(out, "phases", phases)


def write_sight(world: WorldConfig, views: list[str], scenes: int, seed: int, out: Path) -> None:
    """`sight_soft_finger` (`--views`): `camera2` at every cylinder design and `end_design` at
    END_DESIGN, in the converged world with soft-finger pads, for `views` only, side by side
    in one record, into the record at `out`."""
    soft = in_world(world, SOFT_WORLD)
    sight = {
        "machine": machine_record(),
        "settings": {"scenes": scenes, "seed": seed, "views": views, "pad_contact": "soft_finger"},
        "camera2": {
            f"{design}/{view}": camera2_sight(
                PickingWorld(with_view(dataclasses.replace(soft, optimum=design), view)),
                scenes,
                seed,
            )
            for design in KINDS[world.object].designs
            for view in views
        },
        "end_design": {
            view: end_design_sight(
                PickingWorld(with_view(dataclasses.replace(soft, optimum=END_DESIGN), view)),
                scenes,
                seed,
            )
            for view in views
        },
    }
    sight["machine"]["load_average_at_end"] = os.getloadavg()
    merge_into_record(out, "sight_soft_finger", sight)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--sight-scenes", type=int, default=SIGHT_SCENES)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_skew_hold.json"))
    parser.add_argument("--phases", action="store_true", help="only `phases`, into --out")
    parser.add_argument(
        "--views", nargs="+", choices=get_args(SideView), help="only `sight`, into --out"
    )
    args = parser.parse_args()
    world = in_world(WorldConfig(), POINT_WORLD)  # the cylinder, centre design
    if args.phases:
        write_phases(world, args.scenes, args.seed, args.out)
        return
    if args.views:
        write_sight(world, args.views, args.sight_scenes, args.seed, args.out)
        return
    record = {"benchmark": "bench_skew_hold", "machine": machine_record()}
    record["settings"] = {
        "scenes": args.scenes,
        "signs": 2,
        "seed": args.seed,
        "skews_deg": SKEWS_DEG,
    }
    variants = {
        "as_is": world,
        "noslip_closing": noslip_world(world, world.physics.noslip_iterations),
        **{f"noslip_{n}_closing": noslip_world(world, n) for n in CONVERGED_NOSLIP},
    }
    for name, variant in variants.items():
        record[name] = held_by_skew(PickingWorld(variant), args.scenes, args.seed)
    record["camera2"] = {
        f"{name}/{view}": camera2_sight(
            PickingWorld(with_view(variants[name], view)), args.sight_scenes, args.seed
        )
        for name in ("as_is", f"noslip_{CONVERGED_NOSLIP[0]}_closing")
        for view in get_args(SideView)
    }
    record["end_design"] = {
        f"{name}/{view}": end_design_sight(
            PickingWorld(with_view(dataclasses.replace(variants[name], optimum=END_DESIGN), view)),
            args.sight_scenes,
            args.seed,
        )
        for name in ("as_is", f"noslip_{CONVERGED_NOSLIP[0]}_closing")
        for view in get_args(SideView)
    }
    radius = KINDS[world.object].parts[0].size[0]  # a cylinder_x part: (radius, x0, x1)
    mu = contact_friction(PickingWorld(world))
    half_width = world.gripper.finger_width / 2
    record["rigid_jam_deg"] = round(rigid_jam_deg(radius, half_width, mu), 2)
    record["rigid_model"] = {"radius_m": radius, "pad_half_width_m": half_width, "mu": mu}
    record["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
