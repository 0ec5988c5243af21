"""The `train-ssd` stage: the SSD of Section III-A trained on a trials version (Eq. 1-2).

Trains on the successful trials (their camera-1 image, grasp box, S and object count K) and
publishes an `ssd` checkpoint version. Online learning continues from the previous checkpoint
(the weights are never re-initialised, Section III-D). Baseline mode (Section V-A): alpha_k = 1
and S = 1 for every sample of D1, the pre-samples of Algorithm 1's line 1 included.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from siamgrasp.artifacts import PRESAMPLES, SSD
from siamgrasp.config_checks import omit_if, one_of, positive, require
from siamgrasp.datasets import (
    RunStore,
    VersionInfo,
    read_presamples,
    read_top_images,
    read_trial_table,
)
from siamgrasp.datasets.features import BOX, LABEL, N_OBJECTS, SCORE, SUCCESS
from siamgrasp.datasets.records import LABEL_UNSCORED
from siamgrasp.errors import DatasetError
from siamgrasp.models.device import device_facts, resolve_precision
from siamgrasp.models.ssd import GraspSample, GraspSSD, SSDConfig, SSDTrainer, build_ssd
from siamgrasp.models.ssd.checkpoint import load_optimizer_state, load_ssd_with_extra, save_ssd
from siamgrasp.pipeline.collect import TRIALS
from siamgrasp.pipeline.score import require_latest
from siamgrasp.pipeline.seeding import derive_seed
from siamgrasp.pipeline.stage import StageResult, config_dict, run_stage
from siamgrasp.pipeline.threads import torch_threads

# The one switch between the paper's two methods: "proposed" (S and alpha_k, Eq. 1-2) or
# "baseline" (Section V-A: alpha_k = 1 and S = 1, binary teaching); and, for the ablation
# ladder, each of Eq. 1-2's two feedbacks alone: "score_only" (S weights the positives,
# alpha_k = 1) and "alpha_only" (alpha_k spares the potential positions, S = 1).
Method = Literal["proposed", "baseline", "score_only", "alpha_only"]
METHODS = ("proposed", "baseline")  # the paper's two, which compare and Table II set apart
# Per method, (S weights the positive terms (Eq. 1), alpha_k for the top K-1 negatives (Eq. 2)).
FEEDBACKS = {
    "proposed": (True, True),
    "baseline": (False, False),
    "score_only": (True, False),
    "alpha_only": (False, True),
}
assert set(FEEDBACKS) == set(get_args(Method))
PresamplesInD1 = Literal["all", "optimum"]
PRESAMPLES_IN_D1 = get_args(PresamplesInD1)


def uses_score(method: Method) -> bool:
    """Whether the method's SSD is taught by S (so the SNs score its trials)."""
    return FEEDBACKS[method][0]


@dataclass(frozen=True)
class TrainSSDConfig:
    iterations: int = (
        200  # SSD training iterations run by this stage (batches of ssd.train.batch_size)
    )
    # CPU threads torch uses while training: float sums (hence the weights' bytes) are
    # reproducible only for a fixed count, so it is part of the provenance.
    torch_threads: int = 1
    # Algorithm 1, line 1: "add d' to D1", the pre-samples join the SSD's training set (their
    # camera-1 image and box) for both methods: Algorithm 1 is one algorithm, and Section V-A
    # changes only the teaching signals. The proposed method gives S = 1 to one at the optimum
    # and 0 to a sub-optimal one, the labels the person who made them gave; the baseline, whose
    # signals are binary, S = 1 to each (every pre-sample shows a successful grasp). Off (an
    # ablation for both methods alike): D1 is the trials alone; records without the field
    # mean off.
    with_presamples: bool = field(default=True, metadata=omit_if(False))
    # Which of them join D1: "all", or "optimum", only those at the designed optimum. The
    # second is the other reading of line 1 for the baseline: the person's sub-optimal grasps
    # are shown it as successes under "all" (binary teaching knows no other label), while the
    # proposed method's S = 0 keeps them out of its positive terms either way.
    presamples_in_d1: PresamplesInD1 = field(default="all", metadata=omit_if("all"))

    def __post_init__(self) -> None:
        positive("TrainSSDConfig", "iterations", self.iterations)
        positive("TrainSSDConfig", "torch_threads", self.torch_threads)
        one_of("TrainSSDConfig", "presamples_in_d1", self.presamples_in_d1, PRESAMPLES_IN_D1)


@dataclass(frozen=True)
class TrainSSDOptions(TrainSSDConfig):
    """The `train-ssd` command's options: the stage's settings, the method and the detector."""

    method: Method = "proposed"  # "proposed" (S and alpha_k, Eq. 1-2) or "baseline" (S = alpha = 1)
    ssd: SSDConfig = field(default_factory=SSDConfig)  # detector design and optimiser

    def __post_init__(self) -> None:
        super().__post_init__()
        check_method("TrainSSDOptions", self.method, self.ssd)


def check_method(owner: str, method: str, ssd: SSDConfig) -> None:
    """The method is the one switch of Eq. 1-2's feedback: the detector's flags must not be
    set apart from it (detector_config sets them)."""
    one_of(owner, "method", method, FEEDBACKS)
    require(
        ssd.loss.potential_alpha and ssd.loss.use_score_weight,
        "ssd.loss.potential_alpha and ssd.loss.use_score_weight follow the method: set "
        "method instead",
    )


def detector_config(ssd: SSDConfig, method: Method) -> SSDConfig:
    """The SSD config with Eq. 1-2's feedback switched by the method.

    A method without S (the baseline, alpha_only) orders its candidates by p(grasp): with
    S = 1 for every success its s head is taught no order.
    """
    score, alpha = FEEDBACKS[method]
    if score:
        return ssd.replace(potential_alpha=alpha, use_score_weight=True)
    return ssd.replace(potential_alpha=alpha, use_score_weight=False, rank_by="conf")


def training_samples(trials: VersionInfo, baseline: bool) -> list[GraspSample]:
    """Successful trials as SSD samples; the proposed method needs every one of them scored."""
    table = read_trial_table(trials.path)
    rows = np.flatnonzero(table[SUCCESS].astype(bool))
    if len(rows) == 0:
        raise DatasetError(f"{trials.ref} has no successful trial to train the SSD on")
    unscored = int((table[LABEL][rows] == LABEL_UNSCORED).sum())
    if not baseline and unscored:
        raise DatasetError(
            f"{trials.ref} has {unscored} unscored successful trials; run `siamgrasp score` first"
        )
    images = read_top_images(trials.path, rows)
    scores = np.ones(len(rows)) if baseline else table[SCORE][rows]
    return [
        GraspSample(images[i], table[BOX][row], float(scores[i]), int(table[N_OBJECTS][row]))
        for i, row in enumerate(rows)
    ]


def presample_samples(
    presamples: VersionInfo, baseline: bool, kept: PresamplesInD1 = "all"
) -> list[GraspSample]:
    """The pre-samples `kept` as SSD samples (Algorithm 1, line 1): S = 1 at the optimum, 0 for
    a sub-optimal one, or 1 for each in the baseline (binary teaching: each is a success);
    K = 1, the one object a person showed each on."""
    records = read_presamples(presamples.path)
    if records[0].image_top is None:
        raise DatasetError(
            f"{presamples.ref} holds no camera-1 images (made with presample.record_image1 off); "
            "make the pre-samples again with it to train the SSD on them"
        )
    return [
        GraspSample(
            r.image_top,
            np.asarray(r.box, dtype=np.float32),
            1.0 if baseline else float(r.optimal),
            1,
        )
        for r in records
        if kept == "all" or r.optimal
    ]


def uses_presamples(config: TrainSSDConfig) -> bool:
    """Whether D1 holds the pre-samples: for either method, unless switched off."""
    return config.with_presamples


def train_ssd(
    store: RunStore,
    *,
    seed: int,
    config: TrainSSDConfig,
    method: Method,
    ssd: SSDConfig,
    trials: VersionInfo | None = None,
    previous: VersionInfo | None = None,
    presamples: VersionInfo | None = None,
    redo: bool = False,
    device: str = "cpu",
    log: Callable[[str], None] = print,
) -> StageResult:
    """Train on `trials` (default: the latest trials version; none yet is allowed when the
    pre-samples are in D1) and publish an `ssd` checkpoint.

    `method` decides Eq. 1-2's feedback on the detector `ssd` (detector_config).
    `previous` continues that checkpoint's weights and Adam state (same architecture; the
    paper never re-initialises), and its `iterations_total` accumulates. `presamples`
    (default: the latest) join the samples when `uses_presamples`. Raises DatasetError
    (no usable trials, unscored trials in proposed mode, another architecture) or
    TrainingDiverged (a non-finite loss); either way no version is published.
    """
    check_method("train-ssd", method, ssd)
    # The precision this device trains in, in the key and the checkpoint: "auto" would name
    # other weights on another machine.
    ssd = ssd.replace(train_precision=resolve_precision(ssd.train.train_precision, device))
    presamples = (
        (presamples or require_latest(store, PRESAMPLES, "presample"))
        if uses_presamples(config)
        else None
    )
    # Algorithm 1's D1 begins as d': with the pre-samples in it, a root without trials yet
    # trains on them alone.
    if trials is None:
        trials = (
            store.latest(TRIALS)
            if presamples is not None
            else require_latest(store, TRIALS, "collect")
        )
    inputs = [v for v in (trials, previous, presamples) if v is not None]
    cfg = detector_config(ssd, method)

    def build(out_dir: Path) -> None:
        tried = (
            training_samples(trials, baseline=not uses_score(method)) if trials is not None else []
        )
        shown = (
            presample_samples(
                presamples, baseline=not uses_score(method), kept=config.presamples_in_d1
            )
            if presamples is not None
            else []
        )
        samples = tried + shown
        with torch_threads(config.torch_threads):
            model, done = _starting_model(previous, cfg, seed, device)
            state = load_optimizer_state(previous.path) if previous is not None else None
            trainer = SSDTrainer(
                model, cfg, derive_seed(seed, "ssd-train", done), state, iterations_done=done
            )
            history = trainer.train(samples, config.iterations)
        total = done + config.iterations
        log(
            f"train-ssd: {config.iterations} iterations on {len(tried)} trials"
            f"{f' and {len(shown)} pre-samples' if shown else ''} (total {total}), "
            f"last loss {history[-1]['loss']:.4f}"
        )
        save_ssd(
            out_dir,
            model,
            cfg,
            extra={"iterations_total": total, "loss_last": history[-1]["loss"]},
            optimizer=trainer.optimizer,
        )

    return run_stage(
        store,
        stage="train-ssd",
        kind="checkpoint",
        name=SSD,
        inputs=inputs,
        config=config_dict(config)
        | {"method": method, "ssd": config_dict(ssd)}
        | device_facts(device),
        seed=seed,
        build=build,
        redo=redo,
        log=log,
    )


def _starting_model(
    previous: VersionInfo | None, cfg: SSDConfig, seed: int, device: str
) -> tuple[GraspSSD, int]:
    """(model, iterations already trained): the previous checkpoint, or a fresh seeded one."""
    if previous is None:
        # Initialised on the CPU from its seed, then moved: the same start on every device.
        return build_ssd(cfg, seed=derive_seed(seed, "ssd-init")).to(device), 0
    model, old_cfg, extra = load_ssd_with_extra(previous.path, device)
    if not cfg.same_architecture(old_cfg):
        raise DatasetError(f"{previous.ref} has another SSD architecture than the one requested")
    model.train()
    return model, int(extra.get("iterations_total", 0))
