"""The online self-supervised loop of Algorithm 1, as a chain of stages (the main job).

Per scene n (Algorithm 1, lines 3-21):
  collect scene n with SSD checkpoint C[n-2]     (lines 4-19; random poses while none exists)
  proposed: update the SN, rescore every trial   (lines 14 and 20; or the oracle's S)
  C[n-1] = train-ssd(C[n-2], trials up to n-1)   (line 2: training runs beside the trials)
  evaluate C[n-1] every `eval_every` scenes      (Section IV-D; while C[n] trains)

Scene n uses the checkpoint trained on scenes before n-1, so training on scene n-1 can run
in another process while scene n is collected ("pipelined"); "sequential" computes the same
dependencies in one process. Both give the same versions. Every step is a stage with a
provenance key, so re-running a killed run reuses what was published and `collect` resumes
its journal: the run continues where it stopped and ends with the same content hashes.
"""

import dataclasses
import multiprocessing
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from siamgrasp.datasets import RunStore, VersionInfo
from siamgrasp.datasets.metrics import (
    COLLECT_EVENT,
    EVAL_EVENT,
    SN_REFUSED,
    TRAIN_EVENT,
    append_events,
    events_of,
)
from siamgrasp.models.checkpoint import checkpoint_extra
from siamgrasp.models.device import resolve_device
from siamgrasp.pipeline.collect import collect, scene_summary
from siamgrasp.pipeline.evaluate import EvaluationWorkers, eval_event, evaluate
from siamgrasp.pipeline.oracle_score import oracle_score
from siamgrasp.pipeline.presample import PresampleConfig, presample
from siamgrasp.pipeline.run_config import RunConfig
from siamgrasp.pipeline.score import train_sn, update_refused, write_scores
from siamgrasp.pipeline.stage import StageResult
from siamgrasp.pipeline.threads import pin_process_threads
from siamgrasp.pipeline.train_ssd import train_ssd, uses_presamples


@dataclass
class RunState:
    """What the loop has produced so far (all of it published versions)."""

    presamples: VersionInfo
    trials: VersionInfo | None = None  # the latest trials version the SSD trains on
    sn: VersionInfo | None = None  # the latest SN checkpoint (proposed method)
    checkpoints: list[VersionInfo] = field(default_factory=list)  # C[0], C[1], ...
    events: list[dict] = field(default_factory=list)  # metrics of this run, in order
    seconds: dict[str, float] = field(default_factory=dict)  # wall time per stage (benchmarks)
    redo: bool = False  # rebuild every stage (`run --redo`) instead of reusing its version

    def timed(self, result: StageResult) -> VersionInfo:
        stage = result.version.stage
        self.seconds[stage] = self.seconds.get(stage, 0.0) + result.seconds
        return result.version


def run(
    root: Path,
    config: RunConfig,
    *,
    seed: int,
    log: Callable[[str], None] = print,
    on_scene: Callable[[RunState], None] | None = None,
    redo: bool = False,
) -> RunState:
    """Algorithm 1 end to end; returns the final state (versions and metrics).

    `on_scene(state)` is called after every scene (e.g. to refresh a live Rerun viewer).
    `redo` rebuilds every stage as a new version (the same contents: its events count once).
    """
    pin_process_threads()
    config = dataclasses.replace(
        config, device=resolve_device(config.device), ssd=detector_of_run(config)
    )
    store = RunStore(root)
    state = RunState(
        presamples=presample(
            store,
            seed=seed,
            log=log,
            config=presample_config(config),
            world=config.world,
            redo=redo,
        ).version,
        redo=redo,
    )
    scenes = tqdm(range(config.n_env), desc=f"run ({config.method})", unit="scene")
    due = None  # the newest checkpoint, when its evaluation is due
    # The evaluations' worker processes start here, kept for the run.
    with (
        _Trainer(config.schedule == "pipelined", config.device) as trainer,
        EvaluationWorkers(config.eval_workers, config.world) as evaluators,
    ):
        for n in scenes:
            pending = trainer.submit(_ssd_job(store, config, state, seed)) if n else None
            # The evaluation of C[n-2] runs while C[n-1] trains: it only reads C[n-2], so
            # the versions and the order of the events are those of a run that waits.
            _evaluate_due(store, config, state, due, seed, evaluators, log)
            _collect_scene(store, config, state, seed, n, log)
            due = _finish_training(store, config, state, pending, log) if pending else None
            scenes.set_postfix(progress(state, config))
            if on_scene is not None:
                on_scene(state)
        pending = trainer.submit(_ssd_job(store, config, state, seed))
        _evaluate_due(store, config, state, due, seed, evaluators, log)
        due = _finish_training(store, config, state, pending, log)
        _evaluate_due(store, config, state, due, seed, evaluators, log)
    scenes.close()  # the metrics of the last checkpoint are written
    log(f"run: {config.n_env} scenes done; final SSD {state.checkpoints[-1].ref}")
    return state


def presample_config(config: RunConfig) -> PresampleConfig:
    """The pre-samples record camera 1 exactly when D1 is to hold them (Algorithm 1, line 1),
    so both methods of one seed share one pre-sample version; the runs without them keep
    their camera-2-only pre-samples (and keys)."""
    used = uses_presamples(config.train_ssd)
    return dataclasses.replace(config.presample, record_image1=used)


def detector_of_run(config: RunConfig):
    """The detector whose cosine learning rate reaches 0 at the run's last iteration."""
    train = config.ssd.train
    if train.lr_schedule != "cosine" or train.lr_horizon is not None:
        return config.ssd
    return config.ssd.replace(lr_horizon=config.n_env * config.train_ssd.iterations)


def progress(state: RunState, config: RunConfig) -> dict[str, object]:
    """The progress bar's postfix: trials, SSD iterations and the latest success rates."""
    evals = events_of(state.events, EVAL_EVENT)
    latest = evals[-1] if evals else {}
    scenes = events_of(state.events, COLLECT_EVENT)
    return {
        "trials": state.trials.ref if state.trials else "-",
        "ssd_share": f"{scenes[-1]['ssd_share']:.2f}" if scenes else "-",
        "ssd_iterations": len(state.checkpoints) * config.train_ssd.iterations,
        "cond1": f"{latest['cond1']:.2f}" if latest else "-",
        "cond2": f"{latest['cond2']:.2f}" if latest else "-",
    }


def _collect_scene(
    store: RunStore, config: RunConfig, state: RunState, seed: int, n: int, log
) -> None:
    """Lines 4-20 for scene n: trials with C[n-2], then (proposed) the SN's scores."""
    ssd = state.checkpoints[n - 2] if n >= 2 else None
    trials = state.timed(
        collect(
            store,
            episodes=1,
            seed=seed,
            config=config.collect,
            world=config.world,
            policy=config.policy,
            base=state.trials,
            ssd=ssd,
            redo=state.redo,
            device=config.device,
            log=log,
        )
    )
    # Algorithm 1 tries the SSD's candidates first: the share of trials they make up per scene.
    event = (
        {"event": COLLECT_EVENT, "scene": n, "ssd": ssd.ref if ssd else None, "trials": trials.ref}
        | _run_keys(config, seed)
        | scene_summary(trials, n)
    )
    state.events.append(event)
    if config.teacher != "sn":
        with_angle = config.teacher == "oracle"
        oracle = oracle_score(
            store, trials=trials, margin=config.sn.margin, with_angle=with_angle, log=log
        )
        trials = state.timed(oracle)
    elif not config.baseline:
        state.sn = state.timed(
            train_sn(
                store,
                seed=seed,
                config=config.sn,
                trials=trials,
                presamples=state.presamples,
                previous=state.sn,
                redo=state.redo,
                device=config.device,
                log=log,
            )
        )
        # Whether the collapse guard refused this scene's update (its trials still count).
        event[SN_REFUSED] = update_refused(state.sn)
        trials = state.timed(
            write_scores(
                store,
                trials=trials,
                presamples=state.presamples,
                sn=state.sn,
                scoring=config.score,
                only_unscored=False,
                stage="rescore",
                redo=state.redo,
                device=config.device,
                log=log,
            )
        )
    state.trials = trials


def _ssd_job(store: RunStore, config: RunConfig, state: RunState, seed: int) -> "_SSDJob":
    """C[m] = train-ssd(C[m-1], the trials so far): runnable here or in the trainer process."""
    previous = state.checkpoints[-1] if state.checkpoints else None
    return _SSDJob(store.root, config, state.trials, previous, state.presamples, seed, state.redo)


@dataclass(frozen=True)
class _SSDJob:
    root: Path
    config: RunConfig
    trials: VersionInfo
    previous: VersionInfo | None
    presamples: VersionInfo  # D1's pre-samples when the config asks (train_ssd.uses_presamples)
    seed: int
    redo: bool = False

    def __call__(self) -> tuple[StageResult, list[str]]:
        """The checkpoint and the stage's log lines: the trainer process has no stdout of the
        command's to write to (stdout is the command's result), so the run logs them."""
        pin_process_threads(self.config.device)
        lines: list[str] = []
        result = train_ssd(
            RunStore(self.root),
            seed=self.seed,
            config=self.config.train_ssd,
            method=self.config.method,
            ssd=self.config.ssd,
            trials=self.trials,
            previous=self.previous,
            presamples=self.presamples,
            device=self.config.device,
            redo=self.redo,
            log=lines.append,
        )
        return result, lines


def _finish_training(
    store: RunStore, config: RunConfig, state: RunState, pending: Future, log
) -> VersionInfo | None:
    """Record the trained checkpoint; returns it when an evaluation of it is due."""
    result, lines = pending.result()
    for line in lines:
        log(line)
    checkpoint = state.timed(result)
    state.checkpoints.append(checkpoint)
    m = len(state.checkpoints) - 1
    state.events.append(
        {
            "event": TRAIN_EVENT,
            "model": "ssd",
            "iteration": (m + 1) * config.train_ssd.iterations,
            "ssd": checkpoint.ref,
            "trials": state.trials.ref,
            # The loss of the scene's last iteration, as train-ssd saved it (Rerun's loss view).
            "loss": checkpoint_extra(checkpoint.path)["loss_last"],
        }
    )
    _write_metrics(store, state)
    if (m + 1) % config.eval_every == 0 or m + 1 == config.n_env:
        return checkpoint
    return None


def _evaluate_due(
    store: RunStore,
    config: RunConfig,
    state: RunState,
    checkpoint: VersionInfo | None,
    seed: int,
    evaluators: EvaluationWorkers,
    log,
) -> None:
    """Section IV-D's evaluation of `checkpoint` (nothing when None), into the metrics."""
    if checkpoint is None:
        return
    result, figures = evaluate(
        store,
        ssd=checkpoint,
        seed=seed,
        config=config.evaluate,
        world=config.world,
        policy=config.policy,
        device=config.device,
        workers=evaluators,
        redo=state.redo,
        log=log,
    )
    state.timed(result)
    m = state.checkpoints.index(checkpoint)
    facts = {
        "method": config.method,
        **_teacher_key(config),
        "scene": m,
        "ssd_iterations": (m + 1) * config.train_ssd.iterations,
    }
    state.events.append(
        eval_event(checkpoint, result.version, seed, config.world, figures, **facts)
    )
    _write_metrics(store, state)


def _run_keys(config: RunConfig, seed: int) -> dict:
    """What names the run an event came from, when runs are compared."""
    return {
        "method": config.method,
        **_teacher_key(config),
        "object": config.world.object,
        "optimum": config.world.optimum,
        "seed": seed,
    }


def _teacher_key(config: RunConfig) -> dict:
    """The teacher, only when it is not the SNs: the method's own events keep their keys."""
    return {"teacher": config.teacher} if config.teacher != "sn" else {}


def _write_metrics(store: RunStore, state: RunState) -> None:
    """The run's events so far, appended where the log lacks them (a resumed run ends with
    the same log as an uninterrupted one, and other writers' events stay)."""
    append_events(store.root, state.events)


def _warm_trainer(device: str) -> None:
    pin_process_threads(device)


class _Trainer:
    """One extra process for SSD training (pipelined), or inline calls (sequential)."""

    def __init__(self, parallel: bool, device: str = "cpu") -> None:
        context = multiprocessing.get_context("spawn")
        self.pool = ProcessPoolExecutor(1, mp_context=context) if parallel else None
        if self.pool is not None:
            # Started now: its imports (this module's, by unpickling) overlap scene 0 instead
            # of delaying the first training, which the loop waits for.
            self.pool.submit(_warm_trainer, device)

    def submit(self, job: Callable[[], tuple[StageResult, list[str]]]) -> Future:
        if self.pool is not None:
            return self.pool.submit(job)
        done: Future = Future()
        done.set_result(job())
        return done

    def __enter__(self) -> "_Trainer":
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
