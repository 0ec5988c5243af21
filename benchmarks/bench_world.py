"""Benchmark of the simulated cell on one core: camera-1 render, grasp trial, scene reset.

Writes JSON (default benchmarks/results/bench_world.json): the machine, the settings, the
median times, and the ratio of a trial's time to its floor measured in the same run, where
the floor is (bare mj_step time) x (steps the trial takes) + (camera-2 render time). The
bare step time is a tight mj_step loop from the settled 5-object scene, without any of the
world's Python around it, timed without and with noslip (which the world turns on only for
the lift and hold steps). Targets: a trial <= 100 ms, a 300 x 300 render <= 10 ms.

    .venv/bin/python -m benchmarks.bench_world [--out PATH] [--repeats N] [--object KIND]
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from siamgrasp.sim import OBJECT_KINDS, PickingWorld, WorldConfig

TARGET_TRIAL_S = 0.100
TARGET_RENDER_S = 0.010
N_OBJECTS = 5


def _pin_to_one_core() -> int | None:
    """Run on a single CPU (the first one this process may use); returns it, or None."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _bare_step_time(world: PickingWorld, steps: int, noslip: int) -> float:
    """Seconds per mj_step in a tight loop from the current (settled) state; state restored.

    `noslip`: the noslip iterations of the phase measured (the world uses them only while
    lifting and holding).
    """
    snapshot = mujoco.MjData(world.model)
    mujoco.mj_copyData(snapshot, world.model, world.data)
    world.model.opt.noslip_iterations = noslip
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(world.model, world.data)
    elapsed = time.perf_counter() - start
    world.model.opt.noslip_iterations = 0
    mujoco.mj_copyData(world.data, world.model, snapshot)
    return elapsed / steps


def _trial_times(world: PickingWorld, repeats: int) -> tuple[list[float], list[int], int]:
    """Times and physics steps of `repeats` successful oracle trials in fresh 5-object scenes."""
    times, steps, successes = [], [], 0
    for seed in range(repeats):
        world.reset(seed=1000 + seed, n_objects=N_OBJECTS)
        pose = world.optimum_grasps()[0]
        before = world.steps_taken
        start = time.perf_counter()
        outcome = world.grasp(*pose)
        times.append(time.perf_counter() - start)
        steps.append(world.steps_taken - before)
        successes += outcome.success
    return times, steps, successes


def run(object_kind: str, repeats: int) -> dict[str, object]:
    cpu = _pin_to_one_core()
    config = WorldConfig(object=object_kind)
    world = PickingWorld(config)
    world.reset(seed=0, n_objects=N_OBJECTS)
    world.observe()  # warm the renderer up

    render_s = _median_time(world.observe, repeats)
    side_render_s = _median_time(world.observe_side, repeats)
    reset_s = _median_time(lambda: world.reset(seed=1, n_objects=N_OBJECTS), repeats)
    world.reset(seed=2, n_objects=N_OBJECTS)
    p = config.physics
    step_s = statistics.median(_bare_step_time(world, 500, 0) for _ in range(5))
    step_noslip_s = statistics.median(
        _bare_step_time(world, 500, p.noslip_iterations) for _ in range(5)
    )
    trial_times, trial_steps, successes = _trial_times(world, repeats)
    trial_s = statistics.median(trial_times)
    steps_per_trial = int(statistics.median(trial_steps))
    held_steps = p.lift_steps + p.hold_steps  # the steps run with noslip
    floor_s = step_s * (steps_per_trial - held_steps) + step_noslip_s * held_steps + side_render_s

    return {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "pinned_cpu": cpu,
            "load_average_1m": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "python": sys.version.split()[0],
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "mujoco_gl": os.environ.get("MUJOCO_GL"),
        },
        "settings": {
            "object": object_kind,
            "n_objects": N_OBJECTS,
            "image_size": config.image_size,
            "repeats": repeats,
            "timestep_s": config.physics.timestep,
            "noslip_iterations": config.physics.noslip_iterations,
            "threads": 1,
        },
        "median_s": {
            "render_camera_1": render_s,
            "render_camera_2": side_render_s,
            "trial": trial_s,
            "reset": reset_s,
            "bare_mj_step": step_s,
            "bare_mj_step_noslip": step_noslip_s,
        },
        "trial": {
            "steps": steps_per_trial,
            "steps_with_noslip": held_steps,
            "renders": 1,
            "successes": successes,
            "floor_s": floor_s,
            "ratio_to_floor": trial_s / floor_s,
        },
        "targets": {
            "trial_s": TARGET_TRIAL_S,
            "render_s": TARGET_RENDER_S,
            "trial_met": trial_s <= TARGET_TRIAL_S,
            "render_met": render_s <= TARGET_RENDER_S,
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_world.json"))
    parser.add_argument("--repeats", type=int, default=30, help="timed repeats per figure")
    parser.add_argument("--object", default="cylinder", choices=OBJECT_KINDS)
    args = parser.parse_args()
    result = run(args.object, args.repeats)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["median_s"] | result["trial"], indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
