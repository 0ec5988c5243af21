"""What several benchmark scripts share: the machine record, the cell a script names (a named
world, and the two settings a benchmark sweeps that no named world fixes), grasps at an
object's design, angle bands, and the helper modules the tests keep (synthetic images)."""

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import platform
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import get_args

import numpy as np

from siamgrasp.errors import SiamgraspError
from siamgrasp.robot import wrap_half_turn
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import SideView
from siamgrasp.worlds import WORLD_NAMES, in_world

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"  # every script's records
# Angle-error bands of the tables by angle (deg); 5 is condition (1)'s.
ANGLE_BANDS_DEG = ((0.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, 90.0))


def machine_record() -> dict:
    """Platform, CPU (model, caches, the SIMD level torch uses: float sums, hence hashes, are
    bit-identical only on one kind of CPU), CPU count and the load when the measurement
    started (shared cores: the load says how far absolute times can be trusted;
    `load_average_at_end` is added last)."""
    import torch  # here: common.py itself loads no torch

    return {
        "platform": platform.platform(),
        "cpu": cpu_facts(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cpus": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
    }


def cpu_facts() -> dict:
    facts: dict = {}
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return facts
    for line in lines:
        key, _, value = line.partition(":")
        key = key.strip()
        if key in ("model name", "model", "stepping", "cache size") and key not in facts:
            facts[key] = value.strip()
    return facts


def noslip_world(world: WorldConfig, iterations: int) -> WorldConfig:
    """`world` with noslip at `iterations`, also while the jaws close. The named worlds fix
    two settings of it (3 iterations in lift and hold only, or the converged count while
    closing too); a benchmark that sweeps the count sets it here."""
    physics = dataclasses.replace(
        world.physics, noslip_iterations=iterations, noslip_while_closing=True
    )
    return dataclasses.replace(world, physics=physics)


def with_view(world: WorldConfig, view: str) -> WorldConfig:
    """`world` with camera 2's side view `view`: a benchmark sweeps every view, where the
    named worlds have two (the closing axis, and it stacked with the view from above)."""
    return dataclasses.replace(world, scene=dataclasses.replace(world.scene, side_view=view))


def add_world_options(parser: argparse.ArgumentParser, default: str) -> None:
    """--world NAME, and --side-view / --noslip-iterations over it (`world_from_options`)."""
    parser.add_argument(
        "--world", default=default, choices=WORLD_NAMES, help="the named world of the cell"
    )
    parser.add_argument(
        "--side-view", choices=get_args(SideView), help="camera 2's view instead of the world's"
    )
    parser.add_argument(
        "--noslip-iterations",
        type=int,
        help="noslip at N iterations, also while the jaws close, instead of the world's",
    )


def world_from_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> WorldConfig:
    """The cell `add_world_options`' options name (the cylinder at its centre design); a bad
    value is the parser's error: one line, exit 2."""
    world = in_world(WorldConfig(), args.world)
    try:
        if args.side_view:
            world = with_view(world, args.side_view)
        if args.noslip_iterations is not None:
            world = noslip_world(world, args.noslip_iterations)
    except SiamgraspError as error:
        parser.error(str(error))
    return world


def world_settings(name: str, world: WorldConfig) -> dict:
    """How a record names its cell: the named world and the settings the options change."""
    return {
        "world": name,
        "side_view": world.scene.side_view,
        "pad_contact": world.gripper.pad_contact,
        "noslip_iterations": world.physics.noslip_iterations,
        "noslip_while_closing": world.physics.noslip_while_closing,
    }


def run_record_from_command_line(description: str, record_of: Callable[[Path], dict]) -> dict:
    """The command line of a script that makes a per-run record of a compare root: `ROOT
    [--out FILE.json]`; a bad root or record is one line and exit 2."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("root", type=Path, help="a compare root (or a gathered layout of one)")
    parser.add_argument("--out", type=Path, help="write the record as JSON here too")
    args = parser.parse_args()
    try:
        record = record_of(args.root)
        if args.out is not None:
            record = write_run_record(args.out, record)
    except SiamgraspError as error:
        parser.error(str(error))
    return record


def write_run_record(out: Path, record: dict) -> dict:
    """Write a per-run record (run name -> figures) as JSON and return it, keeping the runs an
    earlier record in `out` holds that this one does not: run directories are not committed,
    so a new run is added beside the ones gathered before (as `gather_compare` keeps their
    events); a run in both is the new one."""
    if out.exists():
        try:
            kept = json.loads(out.read_text())
        except json.JSONDecodeError as error:
            raise SiamgraspError(f"{out} is not a JSON record: {error}") from None
        if not isinstance(kept, dict):
            raise SiamgraspError(f"{out} is not a per-run record (a JSON object)")
        record = {**kept, **record}
    from siamgrasp.models.checkpoint import atomic_write  # here: common.py loads no torch

    record = dict(sorted(record.items()))
    out.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(record, indent=2, sort_keys=True) + "\n"
    atomic_write(out, lambda tmp: tmp.write_text(text))  # whole or not at all
    return record


def world_of_record(record: dict) -> WorldConfig:
    """The cell a stage's record holds (`config_dict` of a WorldConfig, which leaves settings
    at their defaults out), options included."""
    default = WorldConfig()
    fields = {}
    for name, value in record.items():
        current = getattr(default, name)
        fields[name] = dataclasses.replace(current, **value) if isinstance(value, dict) else value
    return WorldConfig(**fields)


def design_pose(world: PickingWorld, seed: int, skew_deg: float, offset_cm: float):
    """Scene `seed` with one object, and its design's grasp skewed and moved along it."""
    world.reset(seed=seed, n_objects=1)
    optimum = world.optimum_grasps()[0]
    body = world.model.body(f"obj{world.object_indices_left[0]}").id
    along = world.data.xmat[body].reshape(3, 3)[:2, 0]  # the object's +x in the table plane
    x, y = np.array([optimum.x, optimum.y]) + along * offset_cm / 100
    return float(x), float(y), wrap_half_turn(optimum.theta + math.radians(skew_deg))


def grasp_at_design(world: PickingWorld, seed: int, skew_deg: float, offset_cm: float):
    """The one object of scene `seed` grasped at its design, skewed and moved along it."""
    return world.grasp(*design_pose(world, seed, skew_deg, offset_cm))


def band_means(score, angle, inside, name: str = "mean_S") -> dict:
    """Mean `score` (S, or any per-row value: `name` its key) of the rows `inside` by
    ANGLE_BANDS_DEG band of their angle error."""
    out = {}
    for low, high in ANGLE_BANDS_DEG:
        rows = inside & (angle >= low) & (angle < high)
        out[f"{low:g}-{high:g} deg"] = {
            "n": int(rows.sum()),
            name: round(float(score[rows].mean()), 3) if rows.any() else None,
        }
    return out


def from_tests(name: str) -> ModuleType:
    """tests/`name`.py (e.g. "models/synthetic_side"), a helper module the tests keep, loaded
    from its file: tests/ is no package, and an installed library ships a `tests` package
    that an import by name would find instead."""
    module_name = Path(name).name
    if module_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(module_name, REPO / "tests" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # its dataclasses look their module up by name
        spec.loader.exec_module(module)
    return sys.modules[module_name]


def synthetic_grasp_samples(side: int, count: int) -> list:
    """`count` seeded noise images of `side` px, each with one grasp box at the centre: the
    SSD step's input where only its time is measured (bench_run, bench_run_gpu)."""
    from siamgrasp.models.ssd import GraspSample  # here: common.py itself loads no torch

    rng = np.random.default_rng(0)
    box = np.array([side / 2, side / 2, 40.0, 12.0, 0.3])
    return [
        GraspSample(rng.integers(0, 255, (side, side, 3), dtype=np.uint8), box, 0.5, 5)
        for _ in range(count)
    ]
