"""How the cell holds a skewed grasp: the in-hand yaw left after the jaws close, by skew.

Condition (1) asks for the commanded angle within 5 deg, while S sees only camera 2's image
of the held object; so what reaches camera 2 of a skewed grasp is the held object's own
misalignment. For each skew (deg, both signs) this grasps single cylinders at their designed
point (the centre design: no droop) and records success and the in-hand misalignment
(`held_angle_error_deg`: the pads' closing line against the designed closing axis, in the
object's frame) and the as-held point's error (cm).

Two checks beside it:
- `noslip_closing`: the same grasps with MuJoCo's noslip solver on while the jaws close too
  (the cell turns it on for the lift and hold only). MuJoCo's soft friction lets a contact
  creep under a steady tangential load, which noslip removes: if the cylinder turned by
  creep, it would keep its skew here.
- `rigid_jam_deg`: the skew below which two rigid Coulomb contacts would hold the cylinder
  where it is, from the cell's geometry. A flat pad meets a skewed cylinder at its vertical
  edge, half a pad width off the grasp point, and the two pads at opposite edges; the two
  contact forces must then lie on the line joining the contacts, inside the friction cone
  about the cylinder's radial normal: axial offset <= mu * r, with the offset
  (r + w/2 sin t) tan t + w/2 cos t. Skews below it would stay in the hand; above it the
  cylinder would turn down to it.
And `camera2_px`: how far the held cylinder's ends move in the SN's input image for the
measured in-hand yaw (and `camera2_px_rigid` for a yaw equal to the skew, what rigid
contacts would keep below the jam angle), since camera 2 looks along the closing axis: a yaw
turns the cylinder toward the camera, not across the image.

    .venv/bin/python benchmarks/bench_skew_hold.py [--scenes 6] [--out ...json]
"""

import argparse
import json
import math
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from machine import machine_record

from siamgrasp.models.siamese import SiameseConfig
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.objects import KINDS

SKEWS_DEG = (0, 3, 5, 8, 10, 13, 15, 17, 20, 25, 30, 45)


def held_by_skew(world: PickingWorld, scenes: int, seed: int) -> dict:
    out = {}
    for skew in SKEWS_DEG:
        rows = []
        for scene in range(scenes):
            for sign in (1, -1):
                world.reset(seed=seed + scene, n_objects=1)
                optimum = world.optimum_grasps()[0]
                outcome = world.grasp(
                    optimum.x, optimum.y, optimum.theta + sign * math.radians(skew)
                )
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


def with_noslip_while_closing(world: PickingWorld) -> PickingWorld:
    """The same cell with noslip on during the closing phase as well (a what-if of the
    benchmark, not an option of the cell)."""
    run = world._run

    def closing_without_creep(steps: int, phase: str) -> None:
        if phase == "closing":
            world.model.opt.noslip_iterations = world.config.physics.noslip_iterations
        run(steps, phase)

    world._run = closing_without_creep
    return world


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


def camera2_px(world: WorldConfig, length: float, yaw_deg: float) -> float:
    """How far (SN input pixels) the farther-moving end of a held cylinder of `length` moves
    in camera 2 when it is yawed by `yaw_deg`: a pinhole at `side_distance` on the closing
    axis, `side_fovy_deg` across the image (square). One end comes nearer, the other goes
    away: both shift the same way, to first order in the yaw (perspective), and both move
    in by the foreshortening (second order)."""
    distance = world.scene.side_distance
    view = 2 * distance * math.tan(math.radians(world.scene.side_fovy_deg) / 2)
    px_per_m = SiameseConfig().input_size / view  # at the held object's distance
    yaw, half = math.radians(yaw_deg), length / 2

    def image_x(end: float) -> float:  # end = +-1; the plane of the object, metres
        return distance * end * half * math.cos(yaw) / (distance - end * half * math.sin(yaw))

    return px_per_m * max(abs(image_x(end) - end * half) for end in (1.0, -1.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_skew_hold.json"))
    args = parser.parse_args()
    world = WorldConfig()  # the cylinder, centre design
    record = {"benchmark": "bench_skew_hold", "machine": machine_record()}
    record["settings"] = {
        "scenes": args.scenes,
        "signs": 2,
        "seed": args.seed,
        "skews_deg": SKEWS_DEG,
    }
    record["as_is"] = held_by_skew(PickingWorld(world), args.scenes, args.seed)
    noslip = with_noslip_while_closing(PickingWorld(world))
    record["noslip_closing"] = held_by_skew(noslip, args.scenes, args.seed)
    parts = KINDS[world.object].parts  # cylinder_x parts: size (radius, x_from, x_to)
    radius, length = parts[0].size[0], sum(p.size[2] - p.size[1] for p in parts)
    mu = contact_friction(PickingWorld(world))
    half_width = world.gripper.finger_width / 2
    record["rigid_jam_deg"] = round(rigid_jam_deg(radius, half_width, mu), 2)
    record["rigid_model"] = {"radius_m": radius, "pad_half_width_m": half_width, "mu": mu}
    record["camera2_px"] = {
        skew: round(camera2_px(world, length, held["held_yaw_deg_mean"]), 4)
        for skew, held in record["as_is"].items()
    }
    record["camera2_px_rigid"] = {
        str(skew): round(camera2_px(world, length, skew), 4) for skew in SKEWS_DEG
    }
    record["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
