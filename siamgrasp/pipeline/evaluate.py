"""The `evaluate` stage: the paper's protocol (Section IV-D) for one SSD checkpoint.

Scenes of 1 to 5 objects, `trials_per_setup` trials each, every trial a fresh scene in which
the SSD's top candidate by s (among its detected boxes; its most confident box when it detects
none) is tried once. Success under condition (1) (within 5 deg and 1.0 cm of the designed
optimum) and (2) (any successful pick), per setup and overall (and, for a mixed scene, per
kind of the object each trial was measured against; for several sizes, per size). The
evaluation trials are published as an `eval` dataset version (one episode per setup) whose
provenance carries the figures, and appended to the run's metrics.

Evaluation scenes are seeded from ("eval", n_objects, i); training scenes from ("scene", i):
different derivations of the seed, so evaluation never replays a training scene.
"""

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from siamgrasp.artifacts import EVAL
from siamgrasp.config_checks import positive
from siamgrasp.datasets import RunStore, VersionInfo, read_trial_table, write_trials
from siamgrasp.datasets.features import (
    ANGLE_ERROR,
    EPISODE_INDEX,
    HELD_ANGLE_ERROR,
    HELD_POSITION_ERROR,
    N_OBJECTS,
    OBJECT_INDEX,
    POSITION_ERROR,
    STRICT,
    SUCCESS,
)
from siamgrasp.datasets.metrics import (
    COMMAND,
    EVAL_EVENT,
    EVALUATE_COMMAND,
    NO_KIND,
    PER_KIND,
    PER_SIZE,
    append_events,
)
from siamgrasp.datasets.records import SOURCE_RANDOM, SOURCE_SSD, TrialRecord
from siamgrasp.errors import PhysicsFault
from siamgrasp.models.device import device_facts
from siamgrasp.pipeline.collect import task_text, trial_record
from siamgrasp.pipeline.proposer import Proposer, ssd_proposer
from siamgrasp.pipeline.random_policy import RandomPolicyConfig, random_grasp
from siamgrasp.pipeline.seeding import derive_seed, rng_for
from siamgrasp.pipeline.stage import StageResult, config_dict, run_stage
from siamgrasp.pipeline.threads import pin_process_threads
from siamgrasp.robot import GraspingRobot, RobotFactory
from siamgrasp.robot.conditions import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.sim import PickingWorld, WorldConfig
from siamgrasp.sim.config import kind_of_slot, size_of_slot

MAX_REDRAWS = 3  # scenes drawn again when a trial's physics faults


@dataclass(frozen=True)
class EvaluateConfig:
    trials_per_setup: int = 20  # Section IV-D: 20 trials for each object count (100 in all)
    max_objects: int = 5  # setups of 1..max_objects objects (Section IV-D: 1 to 5)

    def __post_init__(self) -> None:
        positive("EvaluateConfig", "trials_per_setup", self.trials_per_setup)
        positive("EvaluateConfig", "max_objects", self.max_objects)


@dataclass(frozen=True)
class EvaluateOptions(EvaluateConfig):
    """The `evaluate` command's options: the protocol's settings and the cell it runs in."""

    world: WorldConfig = field(default_factory=WorldConfig)  # the robot cell
    policy: RandomPolicyConfig = field(default_factory=RandomPolicyConfig)  # when no candidate

    def __post_init__(self) -> None:
        super().__post_init__()
        self.world.require_room("evaluate", "max_objects", self.max_objects)


@dataclass(frozen=True)
class Protocol:
    """What every evaluation trial runs under: the stage's seed and settings, the cell, the
    fallback policy, the device of the SSD and the robot factory (picklable, for workers)."""

    seed: int
    config: EvaluateConfig
    world: WorldConfig
    policy: RandomPolicyConfig
    device: str = "cpu"
    make_robot: RobotFactory = PickingWorld


def evaluate(
    store: RunStore,
    *,
    ssd: VersionInfo,
    seed: int,
    config: EvaluateConfig,
    world: WorldConfig,
    policy: RandomPolicyConfig,
    redo: bool = False,
    device: str = "cpu",
    workers: "int | EvaluationWorkers" = 1,
    make_robot: RobotFactory = PickingWorld,
    log: Callable[[str], None] = print,
) -> tuple[StageResult, dict]:
    """Run the protocol; returns the published eval version and its figures.

    `policy` poses a trial whose SSD detects nothing; `workers` processes share the trials
    (identical results, so not in provenance): a count (processes for this call) or an
    `EvaluationWorkers` the caller keeps between evaluations; `device` runs the SSD (in
    provenance unless the CPU); `make_robot` builds each worker's cell (a picklable factory:
    the simulator by default, a real arm with one worker)."""
    if not isinstance(workers, EvaluationWorkers):
        positive("evaluate", "workers", workers)
    world.require_room("evaluate", "max_objects", config.max_objects)
    protocol = Protocol(seed, config, world, policy, device, make_robot)

    def build(out_dir: Path) -> None:
        setups = evaluation_trials(ssd, protocol, workers)
        write_trials(
            out_dir,
            setups,
            image_shape=_image_shape(world),
            task=task_text(world),
            repo_id="siamgrasp/eval",
        )

    result = run_stage(
        store,
        stage="evaluate",
        kind="dataset",
        name=EVAL,
        inputs=[ssd],
        config=config_dict(config)
        | {"world": config_dict(world), "policy": config_dict(policy)}
        | device_facts(device),
        seed=seed,
        build=build,
        redo=redo,
        log=log,
    )
    figures = figures_of(result.version, world)
    log(
        f"evaluate: condition (1) {figures['cond1']:.3f} (as held {figures['held_cond1']:.3f}), "
        f"condition (2) {figures['cond2']:.3f} over {figures['trials']} trials"
    )
    return result, figures


class EvaluationWorkers:
    """The processes evaluation trials run in, kept from one evaluation to the next.

    One worker is this process. More are spawned processes, started at once (each importing
    torch and mujoco and compiling `world`'s cell while the caller goes on) and kept until
    `close`: a run's evaluations share them, so that start-up is paid once a run, not once a
    checkpoint. Work is handed out in small chunks as workers come free. Every trial is its
    own seeded scene in a cell reset before it, so the trials are those of one process
    whatever a worker ran before (a test compares)."""

    def __init__(
        self, workers: int, world: WorldConfig, make_robot: RobotFactory = PickingWorld
    ) -> None:
        positive("evaluate", "workers", workers)
        self._pool = None
        if workers > 1:
            self._pool = ProcessPoolExecutor(
                workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_warm_worker,
                initargs=(world, make_robot),
            )
            for _ in range(workers):  # each submit with no idle worker spawns one
                self._pool.submit(int)

    def trials(
        self, ssd: VersionInfo, protocol: Protocol, keys: list[tuple[int, int]]
    ) -> list[TrialRecord]:
        """The trials `keys` ((n_objects, i) pairs), in the order of `keys`."""
        if self._pool is None:
            return _trials_of(ssd, protocol, keys)
        chunks = [keys[s : s + _CHUNK_TRIALS] for s in range(0, len(keys), _CHUNK_TRIALS)]
        parts = [self._pool.submit(_trials_of, ssd, protocol, chunk) for chunk in chunks]
        return [record for part in parts for record in part.result()]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "EvaluationWorkers":
        return self

    def __exit__(self, *_exc) -> None:
        self.close()


# Trials a worker takes at a time: small enough that 2 workers end together (a 5-object
# setup's trials cost more than a 1-object one's), large enough that handing out is cheap.
_CHUNK_TRIALS = 4


def evaluation_trials(
    ssd: VersionInfo, protocol: Protocol, workers: "int | EvaluationWorkers" = 1
) -> list[list[TrialRecord]]:
    """Every trial of the protocol, per setup of 1..max_objects objects.

    Each trial is its own seeded scene, so `workers` processes (a count, or kept workers),
    each with its own cell and detector, produce exactly the trials of one process, in the
    same order."""
    config = protocol.config
    keys = [
        (n, i) for n in range(1, config.max_objects + 1) for i in range(config.trials_per_setup)
    ]
    if isinstance(workers, EvaluationWorkers):
        records = workers.trials(ssd, protocol, keys)
    else:
        with EvaluationWorkers(workers, protocol.world, protocol.make_robot) as pool:
            records = pool.trials(ssd, protocol, keys)
    per_setup = config.trials_per_setup
    return [records[s : s + per_setup] for s in range(0, len(records), per_setup)]


# This process's cell and detector, kept while the protocol's cell and the checkpoint stay
# the same: building a cell compiles the scene and opens a renderer.
_KEPT: dict = {}


def _warm_worker(world: WorldConfig, make_robot: RobotFactory) -> None:
    """A spawned worker's start: its threads pinned and its cell built before any trial."""
    pin_process_threads()
    _cell(world, make_robot)


def _cell(world: WorldConfig, make_robot: RobotFactory) -> GraspingRobot:
    key = (make_robot, world)
    if _KEPT.get("cell_key") != key:
        _KEPT.clear()
        _KEPT.update(cell_key=key, cell=make_robot(world))
    return _KEPT["cell"]


def _proposer(ssd: VersionInfo, protocol: Protocol, cell: GraspingRobot) -> Proposer:
    key = (str(ssd.path), ssd.content_hash, protocol.device)
    if _KEPT.get("proposer_key") != key:
        # The SSD's first candidate; with none (only with a threshold), its most confident box.
        propose = ssd_proposer(ssd, cell.camera, fallback_to_best=True, device=protocol.device)
        _KEPT.update(proposer_key=key, proposer=propose)
    return _KEPT["proposer"]


def _trials_of(
    ssd: VersionInfo, protocol: Protocol, keys: list[tuple[int, int]]
) -> list[TrialRecord]:
    """The trials `keys` ((n_objects, i) pairs) in this process: its kept cell and detector."""
    pin_process_threads(protocol.device)
    cell = _cell(protocol.world, protocol.make_robot)
    propose = _proposer(ssd, protocol, cell)
    return [_evaluation_trial(cell, propose, protocol, n, i) for n, i in keys]


def _evaluation_trial(
    world: GraspingRobot, propose: Proposer, protocol: Protocol, n_objects: int, i: int
) -> TrialRecord:
    """Trial i of a setup. A physics fault is never a trial result: the scene is drawn again
    from a derived seed (deterministically), at most MAX_REDRAWS times."""
    seed = protocol.seed
    for redraw in range(MAX_REDRAWS + 1):
        scene = ("eval", n_objects, i) + ((redraw,) if redraw else ())
        top = world.reset(seed=derive_seed(seed, *scene), n_objects=n_objects).top
        candidates = propose(top)
        if candidates:
            pose, source = candidates[0], SOURCE_SSD
        else:  # the detector returned no box at all: Algorithm 1's random pose
            rng = rng_for(seed, "eval-policy", n_objects, i)
            pose = random_grasp(top, world.camera, world.workspace, rng, protocol.policy)
            source = SOURCE_RANDOM
        try:
            outcome = world.grasp(pose.x, pose.y, pose.theta)
        except PhysicsFault:
            continue
        return trial_record(n_objects - 1, i, top, pose, outcome, n_objects, source, world)
    raise PhysicsFault(f"evaluation trial {n_objects}/{i}: {MAX_REDRAWS + 1} scenes faulted")


def figures_of(version: VersionInfo, world: WorldConfig) -> dict:
    """The figures of a published eval version of `world`, recomputed from its trials.

    A mixed scene adds `per_kind`: {kind: {trials, cond1, cond2}}, each trial counted under
    the kind of the object it was measured against (the one it picked, or the nearest when it
    missed: its `sim.object_index`); trials with no object there (-1) count under "none".
    Several sizes add `per_size` the same way, keyed by the scale factor as `sizes` writes it
    (e.g. "0.7")."""
    table = read_trial_table(version.path)
    success = table[SUCCESS].astype(bool)
    strict = success & table[STRICT].astype(bool)
    episodes = table[EPISODE_INDEX]
    setups = [str(int(table[N_OBJECTS][episodes == e][0])) for e in np.unique(episodes)]
    figures = {
        "trials": len(success),
        "cond1": float(strict.mean()),
        "cond2": float(success.mean()),
        "per_setup": _rates_by(setups, np.unique(episodes), episodes, strict, success),
        **condition_parts(table, success),
    }
    if len(world.kinds) > 1:
        kinds = np.array([kind_of_slot(world, int(i)) or NO_KIND for i in table[OBJECT_INDEX]])
        figures[PER_KIND] = _figures_by(kinds, world.kinds, table, strict, success)
    if len(world.scales) > 1:
        sizes = np.array([_size_label(world, int(i)) for i in table[OBJECT_INDEX]])
        labels = [f"{s:g}" for s in world.scales]
        figures[PER_SIZE] = _figures_by(sizes, labels, table, strict, success)
    return figures


def _figures_by(labels: np.ndarray, order, table: dict, strict, success) -> dict:
    """Rates and `condition_parts` per label present (in `order`, then "none"): which half of
    condition (1) each kind's (or size's) designed optimum loses."""
    present = [name for name in (*order, NO_KIND) if (labels == name).any()]
    rates = _rates_by(present, present, labels, strict, success)
    return {
        name: rates[name]
        | condition_parts({k: v[labels == name] for k, v in table.items()}, success[labels == name])
        for name in present
    }


def _size_label(world: WorldConfig, object_index: int) -> str:
    scale = size_of_slot(world, object_index)
    return NO_KIND if scale is None else f"{scale:g}"


def _rates_by(names: list[str], values, groups: np.ndarray, strict, success) -> dict:
    """{name: {trials, cond1, cond2}} over the trials whose `groups` entry is each value."""
    return {
        name: {
            "trials": int((groups == value).sum()),
            "cond1": float(strict[groups == value].mean()),
            "cond2": float(success[groups == value].mean()),
        }
        for name, value in zip(names, values, strict=True)
    }


def condition_parts(table: dict, success: np.ndarray) -> dict:
    """Condition (1) split into its two halves (success within 1.0 cm; within 5 deg), and the
    median errors: which half limits a detector."""
    position = table[POSITION_ERROR]
    angle = table[ANGLE_ERROR]
    # As held after the lift (-1: nothing held): what the commanded errors turn into.
    held = success & (table[HELD_POSITION_ERROR] >= 0)
    held_position_ok = held & (table[HELD_POSITION_ERROR] <= STRICT_POSITION_CM)
    held_angle_ok = held & (table[HELD_ANGLE_ERROR] <= STRICT_ANGLE_DEG)
    return {
        "position_ok": float((success & (position <= STRICT_POSITION_CM)).mean()),
        "angle_ok": float((success & (angle <= STRICT_ANGLE_DEG)).mean()),
        "median_position_error_cm": float(np.median(position)),
        "median_angle_error_deg": float(np.median(angle)),
        "held_cond1": float((held_position_ok & held_angle_ok).mean()),
        "held_position_ok": float(held_position_ok.mean()),
        "held_angle_ok": float(held_angle_ok.mean()),
    }


def eval_event(
    ssd: VersionInfo,
    evaluation: VersionInfo,
    seed: int,
    world: WorldConfig,
    figures: dict,
    **run_facts: object,
) -> dict:
    """The one schema of an "eval" event in metrics.jsonl: the checkpoint and evaluation
    versions, the seed and design (and the sizes, unless every object is as built), the
    figures, and what a run knows besides (method, scene, ssd_iterations; `viz.eval_events`
    fills those from provenance when they are missing)."""
    return {
        "event": EVAL_EVENT,
        "ssd": ssd.ref,
        "eval": evaluation.ref,
        "seed": seed,
        "object": world.object,
        "optimum": world.optimum,
        **({"sizes": world.sizes} if world.scales != (1.0,) else {}),
        **run_facts,
        **figures,
    }


def standalone_event(
    ssd: VersionInfo, evaluation: VersionInfo, seed: int, world: WorldConfig, figures: dict
) -> dict:
    """The eval event of a standalone `evaluate` command: it says so, and is shown apart from
    the run's own evaluations (`metrics.standalone`)."""
    return eval_event(ssd, evaluation, seed, world, figures) | {COMMAND: EVALUATE_COMMAND}


def append_metrics(store: RunStore, event: dict) -> None:
    """One event in the run's metrics log (for reports and the Rerun recording)."""
    append_events(store.root, [event])


def _image_shape(world: WorldConfig) -> tuple[int, int, int]:
    return (world.image_size, world.image_size, 3)
