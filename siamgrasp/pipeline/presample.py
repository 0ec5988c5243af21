"""The `presample` stage: Algorithm 1, line 1 — the ~30 pre-samples that design the optimum.

In the paper a human makes them by hand at the designed optimum and at slightly sub-optimal
positions. Here scripted grasps stand in for the human: they use the designed optimum (which
the human knows by design) plus small placement noise, and known offsets along the object (or,
optionally, known turns at the design) for the sub-optimal ones. Only their camera-2 images
and labels are used downstream.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from siamgrasp.artifacts import PRESAMPLES
from siamgrasp.config_checks import (
    OMIT_IF_DEFAULT,
    in_range,
    non_negative,
    omit_if,
    positive,
    require,
)
from siamgrasp.datasets import RunStore, write_presamples
from siamgrasp.datasets.records import PresampleRecord
from siamgrasp.errors import ConfigError, PhysicsFault, SiamgraspError
from siamgrasp.pipeline.seeding import derive_seed, rng_for
from siamgrasp.pipeline.stage import StageResult, config_dict, run_stage
from siamgrasp.robot import GraspingRobot, GraspPose, OptimumOracle, RobotFactory
from siamgrasp.robot.geometry import along_object
from siamgrasp.sim import PickingWorld, WorldConfig


@dataclass(frozen=True)
class PresampleConfig:
    n_presamples: int = 30  # |d'| (Algorithm 1 parameters): pre-samples made before learning
    optimal_fraction: float = 0.5  # share at the optimum; the rest are slightly sub-optimal
    optimal_jitter_cm: float = 0.3  # placement noise of a "human" grasp at the optimum (cm)
    angle_jitter_deg: float = 2.0  # angular placement noise of every pre-sample (deg)
    suboptimal_min_cm: float = 2.0  # |offset| along the object of a sub-optimal pre-sample ...
    # ... drawn uniformly between these (cm), either side. Spanning the object (not only
    # 2-3.5 cm) is what lets the SN order far grasps: the pre-sample flags tie every
    # sub-optimal grasp to one group away from the optimum, so the chain of far trials
    # cannot fold back toward it inside the [-1, 1]^2 feature box (benchmarks/bench_siamese.py
    # measures both ranges, sim_ranking).
    suboptimal_max_cm: float = 8.0
    # The share of the sub-optimal pre-samples shown at the designed point but turned about it
    # (by a skew drawn uniformly between these, deg, either sign) instead of moved along the
    # object. Condition (1) holds the angle to 5 deg as it holds the place to 1 cm, and the
    # paper's "slightly sub-optimal grasping position" is the grasp's box, angle included;
    # with moved ones only, the teaching signal's threshold is set against places 2-8 cm off
    # and never told that a turned grasp is not the design. 0 keeps every one moved.
    suboptimal_skew_share: float = field(default=0.0, metadata=OMIT_IF_DEFAULT)
    # Smallest and largest |skew| of a turned sub-optimal pre-sample (deg): from twice
    # condition (1)'s 5 deg, so that a turn the condition accepts is never shown as "not this".
    suboptimal_skew_min_deg: float = field(default=10.0, metadata=OMIT_IF_DEFAULT)
    suboptimal_skew_max_deg: float = field(default=30.0, metadata=OMIT_IF_DEFAULT)
    # Also record camera 1's image before each grasp and the grasp's box in it, so that the
    # pre-samples can join D1, the SSD's dataset (Algorithm 1, line 1; a run sets this to
    # `uses_presamples`). Off: camera 2's images only (the SNs' pre-samples); records without
    # the field mean off.
    record_image1: bool = field(default=True, metadata=omit_if(False))
    # New scenes (and a new offset) tried when a scripted grasp slips or misses: an offset
    # toward the near end of an end design can fall off the object (bounded, deterministic).
    max_retries: int = 20

    def __post_init__(self) -> None:
        positive("PresampleConfig", "n_presamples", self.n_presamples)
        in_range("PresampleConfig", "optimal_fraction", self.optimal_fraction, 0.05, 1.0)
        non_negative("PresampleConfig", "optimal_jitter_cm", self.optimal_jitter_cm)
        non_negative("PresampleConfig", "angle_jitter_deg", self.angle_jitter_deg)
        positive("PresampleConfig", "suboptimal_min_cm", self.suboptimal_min_cm)
        require(
            self.suboptimal_max_cm >= self.suboptimal_min_cm,
            "PresampleConfig.suboptimal_max_cm must be >= suboptimal_min_cm, "
            f"got {self.suboptimal_max_cm} < {self.suboptimal_min_cm}",
        )
        positive("PresampleConfig", "max_retries", self.max_retries)
        in_range("PresampleConfig", "suboptimal_skew_share", self.suboptimal_skew_share, 0.0, 1.0)
        in_range(
            "PresampleConfig", "suboptimal_skew_min_deg", self.suboptimal_skew_min_deg, 0.0, 90.0
        )
        require(
            self.suboptimal_skew_min_deg <= self.suboptimal_skew_max_deg <= 90.0,
            "PresampleConfig.suboptimal_skew_max_deg must lie between suboptimal_skew_min_deg "
            f"and 90, got {self.suboptimal_skew_max_deg}",
        )


@dataclass(frozen=True)
class PresampleOptions(PresampleConfig):
    """The `presample` command's options: the stage's settings and the cell it runs in."""

    world: WorldConfig = field(default_factory=WorldConfig)  # the robot cell and its optimum


def presample(
    store: RunStore,
    *,
    seed: int,
    config: PresampleConfig,
    world: WorldConfig,
    redo: bool = False,
    make_robot: RobotFactory = PickingWorld,
    log: Callable[[str], None] = print,
) -> StageResult:
    """Algorithm 1, line 1: grasps at the designed optimum (and near it), with camera 2's
    pictures. `make_robot(world)` must also be an `OptimumOracle`: the simulator knows the
    optimum; with a real arm, a person shows it."""

    presample_plan(config, world.n_design_groups)  # refuse too few before anything runs

    def build(out_dir: Path) -> None:
        robot = make_robot(world)
        if not isinstance(robot, OptimumOracle):
            raise ConfigError(
                "presample needs a robot that shows each designed optimum (OptimumOracle: "
                "optimum_grasps, n_design_groups, reset_group)"
            )
        records = make_presamples(robot, config, seed)
        size = world.image_size
        write_presamples(
            out_dir,
            records,
            image_shape=(size, size, 3),
            task=f"pre-samples of the {world.object} at its {world.optimum} grasp",
        )

    return run_stage(
        store,
        stage="presample",
        kind="dataset",
        name=PRESAMPLES,
        inputs=[],
        config=config_dict(config) | {"world": config_dict(world)},
        seed=seed,
        build=build,
        redo=redo,
        log=log,
    )


class PresampleRobot(GraspingRobot, OptimumOracle, Protocol):
    """A robot that can also show each designed optimum: what `make_presamples` is handed."""


def presample_plan(config: PresampleConfig, n_groups: int) -> list[tuple[bool, int]]:
    """(optimal, design group) of each pre-sample, in index order: the optimum ones first,
    then the sub-optimal ones, each cycling through the groups, so that every designed
    optimum (one per kind and size) is shown about equally often. Every group needs 2 optimum
    pre-samples and 1 sub-optimal one (the SN's and the teaching signal's minimum)."""
    n_optimal = max(1, round(config.n_presamples * config.optimal_fraction))
    n_suboptimal = config.n_presamples - n_optimal
    require(
        n_optimal >= 2 * n_groups and n_suboptimal >= n_groups,
        f"PresampleConfig.n_presamples = {config.n_presamples} (optimal_fraction "
        f"{config.optimal_fraction}) gives {n_optimal} optimum and {n_suboptimal} sub-optimal "
        f"pre-samples; the {n_groups} design groups need at least {2 * n_groups} and {n_groups}",
    )
    optimum = [(True, i % n_groups) for i in range(n_optimal)]
    return optimum + [(False, i % n_groups) for i in range(n_suboptimal)]


def make_presamples(
    world: PresampleRobot, config: PresampleConfig, seed: int
) -> list[PresampleRecord]:
    plan = presample_plan(config, world.n_design_groups)
    skewed = _skewed_indices(plan, config.suboptimal_skew_share)
    return [
        _one_presample(world, config, seed, index, optimal, group, index in skewed)
        for index, (optimal, group) in enumerate(plan)
    ]


def _skewed_indices(plan: list[tuple[bool, int]], share: float) -> set[int]:
    """The sub-optimal pre-samples shown turned rather than moved: the first `share` of them
    (they cycle through the design groups as the plan does)."""
    suboptimal = [index for index, (optimal, _group) in enumerate(plan) if not optimal]
    return set(suboptimal[: round(len(suboptimal) * share)])


def _one_presample(
    world: PresampleRobot,
    config: PresampleConfig,
    seed: int,
    index: int,
    optimal: bool,
    group: int,
    skewed: bool,
) -> PresampleRecord:
    rng = rng_for(seed, "presample", index)
    for retry in range(config.max_retries):
        offset_cm = _draw_offset_cm(config, optimal or skewed, rng)  # a turned one: at the design
        # A scene that faults (an object knocked off the table) is one more retry, as a slip.
        try:
            scene_seed = derive_seed(seed, "presample-scene", index, retry)
            top = world.reset_group(seed=scene_seed, group=group).top
            pose = offset_along_object(world.optimum_grasps()[0], offset_cm)
            turn_deg = _draw_turn_deg(config, skewed, rng)
            pose = GraspPose(pose.x, pose.y, pose.theta + math.radians(turn_deg))
            outcome = world.grasp(pose.x, pose.y, pose.theta)
        except PhysicsFault:
            continue
        if outcome.success and outcome.side is not None:
            image1 = {}
            if config.record_image1:
                box = tuple(float(v) for v in world.camera.grasp_box(pose))
                image1 = {"image_top": top, "box": box}
            return PresampleRecord(
                index=index,
                image_side=outcome.side,
                pose=(pose.x, pose.y, pose.theta),
                optimal=optimal,
                offset_cm=offset_cm,
                extra={"skew_deg": turn_deg} if skewed else {},
                group=group,
                **image1,
            )
    raise SiamgraspError(
        f"pre-sample {index}: {config.max_retries} scripted grasps all slipped or faulted"
    )


def _draw_offset_cm(config: PresampleConfig, optimal: bool, rng: np.random.Generator) -> float:
    if optimal:
        return float(rng.normal(0.0, config.optimal_jitter_cm))
    magnitude = rng.uniform(config.suboptimal_min_cm, config.suboptimal_max_cm)
    return float(magnitude * rng.choice([-1.0, 1.0]))


def _draw_turn_deg(config: PresampleConfig, skewed: bool, rng: np.random.Generator) -> float:
    """The grasp's turn from the designed angle (deg): placement noise, or a sub-optimal skew."""
    if not skewed:
        return float(rng.normal(0.0, config.angle_jitter_deg))
    magnitude = rng.uniform(config.suboptimal_skew_min_deg, config.suboptimal_skew_max_deg)
    return float(magnitude * rng.choice([-1.0, 1.0]))


def offset_along_object(grasp: GraspPose, offset_cm: float) -> GraspPose:
    """Shift a grasp along the object, i.e. perpendicular to the gripper's closing axis."""
    dx, dy = along_object(grasp.theta)
    metres = offset_cm / 100.0
    return GraspPose(float(grasp.x + dx * metres), float(grasp.y + dy * metres), grasp.theta)
