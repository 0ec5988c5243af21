"""The `collect` stage: scenes of Algorithm 1 (lines 4-19) on a robot, appended as a trials version.

Crash safety: every completed trial is appended to an fsync'd journal before the next trial
starts. A re-run of the same command (same provenance key) reads the journal back: completed
scenes are taken as they are, and the scene that was interrupted is replayed from its seed —
the world and the policy are deterministic, so the replay reproduces the journaled trials
(checked pose by pose) and continues past them. Nothing completed is lost or duplicated.
"""

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from siamgrasp.artifacts import TRIALS
from siamgrasp.config_checks import positive
from siamgrasp.datasets import (
    RunStore,
    TrialJournal,
    VersionInfo,
    input_ref,
    read_trial_table,
    write_trials,
)
from siamgrasp.datasets.features import EPISODE_INDEX, SOURCE, SUCCESS
from siamgrasp.datasets.records import SOURCE_RANDOM, SOURCE_SSD, SimTruth, TrialRecord
from siamgrasp.errors import DatasetError, PhysicsFault
from siamgrasp.models.device import device_facts
from siamgrasp.pipeline.proposer import Proposer, ssd_proposer
from siamgrasp.pipeline.random_policy import RandomPolicyConfig, jittered, random_grasp
from siamgrasp.pipeline.seeding import derive_seed, rng_for
from siamgrasp.pipeline.stage import (
    StageResult,
    config_dict,
    earlier_run,
    provenance_key,
    run_stage,
)
from siamgrasp.robot import GraspingRobot, GraspOutcome, GraspPose, RobotFactory
from siamgrasp.sim import PickingWorld, WorldConfig


@dataclass(frozen=True)
class CollectConfig:
    """Algorithm 1's scene loop. Names follow the paper's parameters."""

    n_obj: int = 5  # N_obj (Algorithm 1): objects placed in each scene
    n_trial: int = 5  # N_trial (Algorithm 1): predicted candidates tried before random poses
    max_attempts: int = 40  # cap on grasp attempts per scene, so that every scene ends

    def __post_init__(self) -> None:
        positive("CollectConfig", "n_obj", self.n_obj)
        positive("CollectConfig", "n_trial", self.n_trial)
        positive("CollectConfig", "max_attempts", self.max_attempts)


@dataclass(frozen=True)
class CollectOptions(CollectConfig):
    """The `collect` command's options: the stage's settings and the cell it runs in."""

    world: WorldConfig = field(default_factory=WorldConfig)  # the simulated robot cell
    policy: RandomPolicyConfig = field(default_factory=RandomPolicyConfig)  # d_rand of Alg. 1

    def __post_init__(self) -> None:
        super().__post_init__()
        self.world.require_room("collect", "n_obj", self.n_obj)


def task_text(world: WorldConfig) -> str:
    return f"pick the {world.object} at its {world.optimum} grasp"


def collect(
    store: RunStore,
    *,
    episodes: int,
    seed: int,
    config: CollectConfig,
    world: WorldConfig,
    policy: RandomPolicyConfig,
    base: VersionInfo | None = None,
    ssd: VersionInfo | None = None,
    redo: bool = False,
    device: str = "cpu",
    make_robot: RobotFactory = PickingWorld,
    log: Callable[[str], None] = print,
) -> StageResult:
    """Run `episodes` scenes and publish base's trials followed by the new ones as a new version.

    `policy` is d_rand (and the candidates' jitter); `device` runs the SSD proposing
    candidates (recorded in provenance unless the CPU); `make_robot(world)` builds the cell
    the trials run on (the simulator by default; anything implementing `GraspingRobot`, e.g.
    a real arm)."""
    positive("collect", "episodes", episodes)
    world.require_room("collect", "n_obj", config.n_obj)
    inputs = [v for v in (base, ssd) if v is not None]
    cfg = _stage_config(episodes, config, world, policy, device)
    first_scene = _episode_count(base)
    journal = TrialJournal(
        store.root / "journal" / f"collect-{provenance_key('collect', inputs, cfg, seed)[:16]}"
    )

    def build(out_dir: Path) -> None:
        robot = make_robot(world)
        proposer = None
        if ssd is not None:  # N_trial is the one knob of how many candidates are tried
            proposer = ssd_proposer(ssd, robot.camera, device=device, top_k=config.n_trial)
        loop = SceneLoop(robot, seed, config, policy, proposer)
        journaled = _group_by_scene(journal.records())
        scenes = [
            _collect_scene(loop, scene_index, journal, journaled, log)
            for scene_index in range(first_scene, first_scene + episodes)
        ]
        write_trials(
            out_dir,
            scenes,
            base=base.path if base else None,
            image_shape=(world.image_size, world.image_size, 3),
            task=task_text(world),
        )

    result = run_stage(
        store,
        stage="collect",
        kind="dataset",
        name=TRIALS,
        inputs=inputs,
        config=cfg,
        seed=seed,
        build=build,
        redo=redo,
        log=log,
    )
    journal.remove()  # the published version now holds every journaled trial
    return result


def _stage_config(
    episodes: int,
    config: CollectConfig,
    world: WorldConfig,
    policy: RandomPolicyConfig,
    device: str,
) -> dict:
    cell = {"world": config_dict(world), "policy": config_dict(policy)}
    return {"episodes": episodes, **config_dict(config), **cell, **device_facts(device)}


def rerun_of(
    latest: VersionInfo | None,
    *,
    episodes: int,
    seed: int,
    config: CollectConfig,
    world: WorldConfig,
    policy: RandomPolicyConfig,
    ssd: VersionInfo | None = None,
    device: str = "cpu",
) -> bool:
    """Whether `latest` is what this very collect call published (it appends to the latest
    version): then running it again is a no-op, whether a crash came before or after its
    publish. Its config, seed and SSD are in the version's provenance."""
    if latest is None or latest.stage != "collect":
        return False
    ssd_inputs = [i for i in latest.inputs if i["name"] != TRIALS]
    wanted = [input_ref(ssd)] if ssd is not None else []
    return (
        latest.seed == seed
        and latest.config == config_dict(_stage_config(episodes, config, world, policy, device))
        and ssd_inputs == wanted
    )


def earlier_collect(store: RunStore, latest: VersionInfo | None, **call: Any) -> VersionInfo | None:
    """This very collect call's earlier output (`rerun_of`, given the same keyword arguments
    `call`) where the latest trials version is it or was made from it (scored, rescored,
    appended to by another command), else None. A call that appends to the latest trials is
    then a re-run: it has nothing to do, however many stages ran after it (`--redo` rebuilds
    that output from its own base)."""
    return earlier_run(store, latest, lambda version: rerun_of(version, **call))


@dataclass(frozen=True)
class SceneLoop:
    """What Algorithm 1's scene loop (lines 4-19) runs on: the robot, the stage's seed and
    settings, d_rand, and the SSD proposing candidates (None: random poses only)."""

    robot: GraspingRobot
    seed: int
    config: CollectConfig
    policy: RandomPolicyConfig
    proposer: Proposer | None


def _collect_scene(
    loop: SceneLoop,
    scene_index: int,
    journal: TrialJournal,
    journaled: dict[int, list[TrialRecord]],
    log: Callable[[str], None],
) -> list[TrialRecord]:
    """One scene: replays what the journal already holds, journals every new trial."""
    done = journaled.get(scene_index, [])
    if done and scene_index < max(journaled):
        return done  # a later scene was started, so this one was completed before the crash
    trials: list[TrialRecord] = []
    for record in scene_trials(loop, scene_index, log):
        if record.trial_index < len(done):
            _check_replay(done[record.trial_index], record)
            trials.append(done[record.trial_index])
        else:
            journal.append(record)
            trials.append(record)
    return trials


def scene_trials(
    loop: SceneLoop, scene_index: int, log: Callable[[str], None] = print
) -> Iterator[TrialRecord]:
    """Algorithm 1, lines 4-19, for one scene: yields each trial as it completes."""
    world, seed, config = loop.robot, loop.seed, loop.config
    world.reset(seed=derive_seed(seed, "scene", scene_index), n_objects=config.n_obj)
    rng = rng_for(seed, "policy", scene_index)
    jitter_rng = rng_for(seed, "candidate-jitter", scene_index)
    j = 0  # index of the next predicted candidate (reset after each success)
    for attempt in range(config.max_attempts):
        if world.n_objects_left == 0:
            return
        top = world.observe().top
        n_objects = world.n_objects_left
        pose, source = _choose_grasp(loop, top, j, rng)
        if source == SOURCE_SSD:
            j += 1
            pose = jittered(pose, jitter_rng, loop.policy)
        try:
            outcome = world.grasp(pose.x, pose.y, pose.theta)
        except PhysicsFault as fault:
            log(f"scene {scene_index}: physics fault at attempt {attempt} ({fault}); scene ended")
            return
        if outcome.success:
            j = 0
        yield trial_record(scene_index, attempt, top, pose, outcome, n_objects, source, world)


def _choose_grasp(
    loop: SceneLoop, top: np.ndarray, j: int, rng: np.random.Generator
) -> tuple[GraspPose, int]:
    """Algorithm 1, lines 7-12: the j-th best candidate while j < N_trial, else a random pose."""
    if loop.proposer is not None and j < loop.config.n_trial:
        candidates = loop.proposer(top)
        if j < len(candidates):
            return candidates[j], SOURCE_SSD
    world = loop.robot
    return random_grasp(top, world.camera, world.workspace, rng, loop.policy), SOURCE_RANDOM


def trial_record(
    scene_index: int,
    trial_index: int,
    top: np.ndarray,
    pose: GraspPose,
    outcome: GraspOutcome,
    n_objects: int,
    source: int,
    world: GraspingRobot,
) -> TrialRecord:
    side = outcome.side if outcome.side is not None else np.zeros_like(top)
    optimum = outcome.optimum
    return TrialRecord(
        scene_index=scene_index,
        trial_index=trial_index,
        image_top=top,
        image_side=side,
        box=tuple(float(v) for v in world.camera.grasp_box(pose)),
        pose=(float(pose.x), float(pose.y), float(pose.theta)),
        success=bool(outcome.success),
        width=float(outcome.width),
        n_objects=n_objects,
        source=source,
        sim=SimTruth(
            position_error_cm=float(outcome.position_error_cm),
            angle_error_deg=float(outcome.angle_error_deg),
            strict=bool(outcome.strict),
            object_index=int(outcome.object_index),
            optimum_pose=(float(optimum.x), float(optimum.y), float(optimum.theta)),
            held_position_error_cm=_held(outcome.held_position_error_cm),
            held_angle_error_deg=_held(outcome.held_angle_error_deg),
        ),
    )


def _held(value: float) -> float:
    """A robot's NaN (nothing held) as the dataset's finite filler -1."""
    return -1.0 if not np.isfinite(value) else float(value)


def _check_replay(journaled: TrialRecord, replayed: TrialRecord) -> None:
    if not np.allclose(journaled.pose, replayed.pose, atol=1e-9) or (
        journaled.success != replayed.success
    ):
        raise DatasetError(
            f"journal trial {journaled.scene_index}/{journaled.trial_index} does not match its "
            "replay: the world or the policy is not deterministic"
        )


def _group_by_scene(records: list[TrialRecord]) -> dict[int, list[TrialRecord]]:
    scenes: dict[int, list[TrialRecord]] = {}
    for record in sorted(records, key=lambda r: (r.scene_index, r.trial_index)):
        scenes.setdefault(record.scene_index, []).append(record)
    return scenes


def scene_summary(trials: VersionInfo, scene_index: int) -> dict[str, int | float]:
    """Trials, successes and SSD-proposed trials of one scene of a trials version."""
    table = read_trial_table(trials.path)
    in_scene = table[EPISODE_INDEX] == scene_index
    from_ssd = int((table[SOURCE][in_scene] == SOURCE_SSD).sum())
    n_trials = int(in_scene.sum())
    return {
        "trials": n_trials,
        "successes": int(table[SUCCESS][in_scene].astype(bool).sum()),
        "ssd_proposed": from_ssd,
        "ssd_share": from_ssd / n_trials if n_trials else 0.0,
    }


def _episode_count(base: VersionInfo | None) -> int:
    if base is None:
        return 0
    episodes = read_trial_table(base.path)[EPISODE_INDEX]
    return int(episodes.max()) + 1 if len(episodes) else 0
