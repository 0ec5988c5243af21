"""The supervised check of the SSD alone: oracle grasps in, condition-(1) rate out.

No Siamese network is involved: the teaching signal is the simulator's oracle. Three stages
on one run directory:

1. `supervised-collect`: scenes of `n_obj` objects; each trial grasps one object on the table
   at its designed optimum (`PickingWorld.optimum_grasps()`), so a scene yields trials with
   K = n_obj, n_obj - 1, ..., 1 objects in camera 1. A success is recorded with S = 1 and
   y = LABEL_SAME (it is the optimum); a failure (rare) is recorded too, unscored, and the
   detector never trains on it. Published as a real trials dataset (LeRobot v3).
2. `train-ssd` on that version, proposed mode with S = 1 everywhere: alpha_k of Eq. 2 spares
   the other objects' optimum boxes (true grasp positions that the single-box target of a
   trial would otherwise push to background); with S = 1, Eq. 1's weighting is the identity.
3. `evaluate`: the paper's protocol, 1..5 objects x `eval_trials_per_setup` trials.

Target: condition (1) >= 0.9 on the cylinder. Uses the simulator's ground truth only to pick
the oracle grasp and to judge condition (1); the detector sees images and boxes only.
"""

import dataclasses
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from siamgrasp.config_checks import positive, require
from siamgrasp.datasets import RunStore, VersionInfo, read_trial_table, write_trials
from siamgrasp.datasets.features import ANGLE_ERROR, POSITION_ERROR, SUCCESS
from siamgrasp.datasets.records import LABEL_SAME, SOURCE_RANDOM, TrialRecord
from siamgrasp.models.ssd import SSDConfig
from siamgrasp.pipeline.collect import TRIALS, task_text, trial_record
from siamgrasp.pipeline.evaluate import EvaluateConfig, evaluate
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.seeding import derive_seed, rng_for
from siamgrasp.pipeline.stage import StageResult, config_dict, run_stage
from siamgrasp.pipeline.train_ssd import Method, TrainSSDConfig, train_ssd
from siamgrasp.sim import PickingWorld, WorldConfig

TARGET_COND1 = 0.9  # at least 90 % condition-(1) success on 100 evaluation trials


def supervised_ssd_config() -> SSDConfig:
    """The small SSD as measured for the check: SSDConfig's defaults but two settings.

    - rank_by="conf": with S = 1 on every trial the s head has nothing to rank by; the check
      is of the detector alone (loc, conf, theta), so the test trial is the most confident box.
    - theta_loss_weight=3.0: condition (1) allows only 5 deg, and the check's misses were
      angle misses (bench_ssd.py --supervised-check measures both weights).
    The default boxes fit as they are: at 128 px the cylinder's grasp box is ~20 x 5 px
    (0.16 x 0.04 of the input) and its envelope matches the scale-0.1 boxes of the stride-8 map.
    """
    return SSDConfig.of(rank_by="conf", theta_loss_weight=3.0)


@dataclass(frozen=True)
class SupervisedCheckConfig:
    """The check's settings; the defaults are the ones measured to pass on the cylinder."""

    train_scenes: int = 60  # oracle scenes collected (each gives n_obj trials: 300)
    n_obj: int = 5  # objects per oracle scene (trials see K = n_obj .. 1)
    iterations: int = 1000  # SSD training iterations (batches of ssd.train.batch_size = 16)
    # "proposed": Eq. 2's alpha_k with S = 1; "baseline": alpha_k = 1 and S = 1
    method: Method = "proposed"
    eval_trials_per_setup: int = 20  # Section IV-D: 20 trials per object count (100 in all)
    world: WorldConfig = field(default_factory=WorldConfig)  # the robot cell (object kind)
    ssd: SSDConfig = field(default_factory=supervised_ssd_config)  # detector and optimiser

    def __post_init__(self) -> None:
        owner = "SupervisedCheckConfig"
        positive(owner, "train_scenes", self.train_scenes)
        positive(owner, "iterations", self.iterations)
        positive(owner, "eval_trials_per_setup", self.eval_trials_per_setup)
        require(
            isinstance(self.n_obj, int) and self.n_obj >= 1,
            f"{owner}.n_obj must be an int >= 1, got {self.n_obj!r}",
        )
        self.world.require_room(owner, "n_obj", self.n_obj)


def run_supervised_check(
    seed: int,
    out_dir: Path,
    *,
    object: str = "cylinder",
    train_scenes: int = SupervisedCheckConfig.train_scenes,
    iterations: int = SupervisedCheckConfig.iterations,
    eval_trials_per_setup: int = 20,
    config: SupervisedCheckConfig | None = None,
    log: Callable[[str], None] = print,
) -> dict:
    """Run the check in a fresh run directory under `out_dir`; returns its figures.

    The run directory is `out_dir/supervised_check_seed<seed>.tmp` (git-ignored), removed
    first so that the timings are those of a fresh run, and kept afterwards for inspection.
    `config` overrides the keyword settings entirely when given.
    """
    config = config or SupervisedCheckConfig(
        train_scenes=train_scenes,
        iterations=iterations,
        eval_trials_per_setup=eval_trials_per_setup,
        world=WorldConfig(object=object),
    )
    root = Path(out_dir) / f"supervised_check_seed{seed}.tmp"
    _remove_tree(root)
    store = RunStore(root)
    seconds: dict[str, float] = {}

    start = time.perf_counter()
    trials = collect_oracle_trials(store, seed=seed, config=config, log=log).version
    seconds["collect"] = time.perf_counter() - start

    start = time.perf_counter()
    # The detector alone on oracle grasps: no pre-samples in D1.
    train_config = TrainSSDConfig(iterations=config.iterations, with_presamples=False)
    detector = {"method": config.method, "ssd": config.ssd}
    ssd = train_ssd(store, seed=seed, config=train_config, **detector, trials=trials, log=log)
    ssd = ssd.version
    seconds["train"] = time.perf_counter() - start

    start = time.perf_counter()
    eval_config = EvaluateConfig(trials_per_setup=config.eval_trials_per_setup)
    cell = {"world": config.world, "policy": RandomPolicyConfig()}
    result, figures = evaluate(store, ssd=ssd, seed=seed, config=eval_config, **cell, log=log)
    seconds["evaluate"] = time.perf_counter() - start
    return _report(config, seed, root, trials, ssd, result.version, figures, seconds)


def collect_oracle_trials(
    store: RunStore,
    *,
    seed: int,
    config: SupervisedCheckConfig,
    log: Callable[[str], None] = print,
) -> StageResult:
    """Stage `supervised-collect`: oracle-optimum trials as a new trials version."""
    cfg = {
        "train_scenes": config.train_scenes,
        "n_obj": config.n_obj,
        "world": config_dict(config.world),
    }

    def build(out_dir: Path) -> None:
        world = PickingWorld(config.world)
        scenes = [
            oracle_scene(world, scene_index, seed, config.n_obj)
            for scene_index in range(config.train_scenes)
        ]
        write_trials(
            out_dir,
            scenes,
            image_shape=(config.world.image_size, config.world.image_size, 3),
            task=task_text(config.world),
        )

    return run_stage(
        store,
        stage="supervised-collect",
        kind="dataset",
        name=TRIALS,
        inputs=[],
        config=cfg,
        seed=seed,
        build=build,
        log=log,
    )


def oracle_scene(world: PickingWorld, scene_index: int, seed: int, n_obj: int) -> list[TrialRecord]:
    """One scene: grasp a randomly chosen object at its optimum until the table is empty.

    Scene seeds come from ("oracle-scene", i): never an evaluation scene ("eval", K, i).
    At most 2 * n_obj attempts, so a scene whose oracle grasp keeps failing still ends.
    """
    world.reset(seed=derive_seed(seed, "oracle-scene", scene_index), n_objects=n_obj)
    rng = rng_for(seed, "oracle-pick", scene_index)
    trials: list[TrialRecord] = []
    for attempt in range(2 * n_obj):
        if world.n_objects_left == 0:
            break
        top = world.observe().top
        n_objects = world.n_objects_left
        optima = world.optimum_grasps()
        pose = optima[int(rng.integers(len(optima)))]
        outcome = world.grasp(pose.x, pose.y, pose.theta)
        record = trial_record(
            scene_index, attempt, top, pose, outcome, n_objects, SOURCE_RANDOM, world
        )
        if record.success:  # the oracle's teaching signal: the optimum, S = 1
            record = dataclasses.replace(record, score=1.0, label=LABEL_SAME)
        trials.append(record)
    return trials


def _report(
    config: SupervisedCheckConfig,
    seed: int,
    root: Path,
    trials: VersionInfo,
    ssd: VersionInfo,
    eval_version: VersionInfo,
    figures: dict,
    seconds: dict[str, float],
) -> dict:
    table = read_trial_table(trials.path)
    errors = read_trial_table(eval_version.path)
    success = errors[SUCCESS].astype(bool)
    return {
        "object": config.world.object,
        "seed": seed,
        "run_root": str(root),
        "settings": config_dict(config),
        "mode": "baseline (alpha_k = 1, S = 1)"
        if config.method == "baseline"
        else "proposed, S = 1",
        "train_trials": len(table[SUCCESS]),
        "train_successes": int(table[SUCCESS].sum()),
        "versions": {"trials": trials.ref, "ssd": ssd.ref, "eval": eval_version.ref},
        "cond1": figures["cond1"],
        "cond2": figures["cond2"],
        "per_setup": figures["per_setup"],
        "eval_trials": figures["trials"],
        "eval_position_error_cm_median": _median(errors[POSITION_ERROR][success]),
        "eval_angle_error_deg_median": _median(errors[ANGLE_ERROR][success]),
        "target_cond1": TARGET_COND1,
        "passed": bool(figures["cond1"] >= TARGET_COND1),
        "seconds": {name: round(value, 1) for name, value in seconds.items()},
        "seconds_total": round(sum(seconds.values()), 1),
    }


def _median(values: np.ndarray) -> float | None:
    return float(np.median(values)) if len(values) else None


def _remove_tree(path: Path) -> None:
    """Remove a previous run directory (its version files are read-only; directories are not)."""
    if path.exists():
        shutil.rmtree(path)
