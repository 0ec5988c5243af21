"""The `score` and `rescore` stages: the SN side of the method (Sections III-B to III-D).

`score` trains (or updates) the SN on the pre-samples and the successful trials, publishes the
SN checkpoint as a versioned artifact, and writes a trials version whose new trials carry S
(Eq. 6) and y. `rescore` recomputes S and y of every trial with the current SN (Algorithm 1,
line 20), as a new version, without re-encoding images.
"""

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from siamgrasp.artifacts import SN
from siamgrasp.datasets import (
    RunStore,
    VersionInfo,
    read_presamples,
    read_side_images,
    read_trial_table,
    with_scores,
)
from siamgrasp.datasets.features import LABEL, SCORE, SUCCESS
from siamgrasp.datasets.records import LABEL_UNSCORED
from siamgrasp.errors import DatasetError
from siamgrasp.models.checkpoint import checkpoint_extra
from siamgrasp.models.device import device_facts
from siamgrasp.models.grasp_score import DEFAULT_SCORING, ScoreConfig
from siamgrasp.models.siamese import SiameseConfig, SiameseNet, load_siamese, save_siamese
from siamgrasp.models.sn_training import (
    collapsed,
    pretrain_from_inits,
    score_images,
    train_on_trials,
    unless_collapsed,
)
from siamgrasp.models.teaching import TeachingSignal, calibrate
from siamgrasp.pipeline.collect import TRIALS
from siamgrasp.pipeline.presample import PRESAMPLES
from siamgrasp.pipeline.seeding import derive_seed
from siamgrasp.pipeline.stage import StageResult, config_dict, earlier_run, run_stage
from siamgrasp.pipeline.threads import torch_threads
from siamgrasp.sim.config import recorded_cell_shape, recorded_pictures

# Initialisations pre-training may try before it gives up on keeping the pre-samples apart:
# the paper trained "on random seeds with five values of initial weighting schemes" (IV-A).
N_INITS = 5
# What a checkpoint's extra says when its collapse guard acted (absent when it did not):
# {INITS_TRIED: n} when pre-training needed n > 1 initialisations, {UPDATE_REFUSED: True}.
SN_GUARD = "collapse_guard"
INITS_TRIED, UPDATE_REFUSED = "inits_tried", "update_refused"


def update_refused(sn: VersionInfo) -> bool:
    """Whether the collapse guard refused the online update that made this SN checkpoint."""
    return bool(checkpoint_extra(sn.path).get(SN_GUARD, {}).get(UPDATE_REFUSED))


@dataclass(frozen=True)
class PresampleSet:
    images: np.ndarray  # (P, H, W, 3) uint8 camera-2 images
    optimal: np.ndarray  # (P,) bool
    groups: np.ndarray  # (P,) int: the designed optimum each shows (one per kind and size)
    pictures: int = 1  # camera 2's pictures stacked in each image (the world they were made in)

    @property
    def optimum_images(self) -> np.ndarray:
        return self.images[self.optimal]

    @property
    def optimum_groups(self) -> np.ndarray:
        return self.groups[self.optimal]


def load_presample_set(version: VersionInfo) -> PresampleSet:
    records = read_presamples(version.path)
    return PresampleSet(
        images=np.stack([r.image_side for r in records]),
        optimal=np.array([r.optimal for r in records], dtype=bool),
        groups=np.array([r.group for r in records], dtype=np.int64),
        pictures=recorded_pictures(version.config.get("world", {})),
    )


def require_latest(store: RunStore, name: str, hint: str, kind: str = "dataset") -> VersionInfo:
    version = store.latest(name, kind=kind)
    if version is None:
        raise DatasetError(f"no {name} {kind} in {store.root}; run `siamgrasp {hint}` first")
    return version


def score(
    store: RunStore,
    *,
    seed: int,
    config: SiameseConfig,
    scoring: ScoreConfig = DEFAULT_SCORING,
    trials: VersionInfo | None = None,
    presamples: VersionInfo | None = None,
    redo: bool = False,
    continue_latest: bool = True,
    device: str = "cpu",
    log: Callable[[str], None] = print,
) -> tuple[StageResult, StageResult]:
    """Train/update the SN, then give S and y to the trials that have none yet.

    `continue_latest=False` starts from the pre-trained SN instead of the root's latest one,
    so that re-running the same call reuses its versions. Trials whose S is not finite are
    refused before anything is published (the checkpoint and the scores come together).

    Without `trials` the latest trials are scored, unless they are this very call's output
    (or were only rescored since, `earlier_score`): then the call takes the inputs that
    output was made from and reuses its versions, instead of training the SN again on them."""
    call = {"seed": seed, "config": config, "scoring": scoring, "device": device}
    trials, presamples, previous = _score_inputs(
        store, trials, presamples, continue_latest=continue_latest, **call
    )
    require_finite_scores(trials)
    sn = train_sn(
        store,
        seed=seed,
        config=config,
        trials=trials,
        presamples=presamples,
        previous=previous,
        redo=redo,
        device=device,
        log=log,
    )
    scored = write_scores(
        store,
        trials=trials,
        presamples=presamples,
        sn=sn.version,
        scoring=scoring,
        only_unscored=True,
        stage="score",
        redo=redo,
        device=device,
        log=log,
    )
    return sn, scored


def _score_inputs(
    store: RunStore,
    trials: VersionInfo | None,
    presamples: VersionInfo | None,
    **call,
) -> tuple[VersionInfo, VersionInfo, VersionInfo | None]:
    """(trials, presamples, previous SN) of a score call: those given, else those its earlier
    output was made from (`earlier_score`), else the latest."""
    rerun = earlier_score(store, presamples=presamples, **call) if trials is None else None
    if rerun is not None:
        return rerun_inputs(store, rerun)
    trials = trials or require_latest(store, TRIALS, "collect")
    presamples = presamples or require_latest(store, PRESAMPLES, "presample")
    continued = call["continue_latest"]
    previous = _continued_sn(store, call["config"], call["device"]) if continued else None
    return trials, presamples, previous


def _continued_sn(store: RunStore, config: SiameseConfig, device: str) -> VersionInfo | None:
    """The latest SN checkpoint, when it has this SN design (else the SN starts afresh)."""
    previous = store.latest(SN, kind="checkpoint")
    # The checkpoint's provenance holds the config it was trained with: no need to load it.
    if previous is not None and previous.config != sn_provenance_config(config, device):
        return None
    return previous


def earlier_score(
    store: RunStore,
    *,
    seed: int,
    config: SiameseConfig,
    scoring: ScoreConfig,
    presamples: VersionInfo | None,
    continue_latest: bool,
    device: str,
) -> VersionInfo | None:
    """This very score call's earlier output where the latest trials are it, or it rescored
    since (no trial added after it: `earlier_run`'s same_rows), else None."""
    cell = cell_shape(presamples or store.latest(PRESAMPLES))
    wanted = config_dict(scores_config(True, scoring, device, cell))
    sn_wanted = config_dict(sn_provenance_config(config, device))

    def made_by_this_call(version: VersionInfo) -> bool:
        if version.stage != "score" or version.config != wanted:
            return False
        if presamples is not None and not _has_input(version, presamples):
            return False
        try:
            sn = store.input_of(version, SN, "checkpoint")
        except DatasetError:  # a ref that does not resolve: not a version to reuse
            return False
        return (
            sn is not None
            and sn.seed == seed
            and sn.config == sn_wanted
            and (continue_latest or not any(i["name"] == SN for i in sn.inputs))
        )

    return earlier_run(store, store.latest(TRIALS), made_by_this_call, same_rows=True)


def rerun_inputs(
    store: RunStore, scored: VersionInfo
) -> tuple[VersionInfo, VersionInfo, VersionInfo | None]:
    """(trials, presamples, previous SN) a score output was made from."""
    sn = store.input_of(scored, SN, "checkpoint")
    trials = store.input_of(scored, TRIALS)
    presamples = store.input_of(scored, PRESAMPLES)
    if sn is None or trials is None or presamples is None:
        raise DatasetError(f"{scored.ref} does not name the trials, pre-samples and SN it used")
    return trials, presamples, store.input_of(sn, SN, "checkpoint")


def _has_input(version: VersionInfo, wanted: VersionInfo) -> bool:
    return any(
        i["name"] == wanted.name and i["content_hash"] == wanted.content_hash
        for i in version.inputs
    )


def scores_config(
    only_unscored: bool, scoring: ScoreConfig, device: str, cell: tuple[int, int]
) -> dict:
    """The config a scores version (score, rescore) records: `centres` as it works in the
    cell (`cell_shape`), and only where that is not the nearest group, which every version
    made before it means."""
    centres = scoring.in_effect(*cell)
    chosen = {} if centres == "nearest_group" else {"centres": centres}
    return {"only_unscored": only_unscored, "norm": scoring.norm} | chosen | device_facts(device)


def cell_shape(presamples: VersionInfo | None) -> tuple[int, int]:
    """(kinds, sizes) of the cell the pre-samples were made in, from their record."""
    return recorded_cell_shape(presamples.config.get("world", {}) if presamples else {})


def rescore(
    store: RunStore,
    *,
    trials: VersionInfo | None = None,
    sn: VersionInfo | None = None,
    presamples: VersionInfo | None = None,
    scoring: ScoreConfig = DEFAULT_SCORING,
    redo: bool = False,
    device: str = "cpu",
    log: Callable[[str], None] = print,
) -> StageResult:
    """Algorithm 1, line 20: S and y of every trial again, with the current SN.

    Without `trials` the latest trials are rescored, unless they are already this very
    call's output (the same SN, pre-samples and config, no trial added since): then its
    inputs are taken and its version is reused."""
    latest = trials or require_latest(store, TRIALS, "collect")
    presamples = presamples or require_latest(store, PRESAMPLES, "presample")
    sn = sn or require_latest(store, SN, "score", kind="checkpoint")
    if trials is None:
        wanted = scores_config(False, scoring, device, cell_shape(presamples))
        rerun = earlier_rescore(store, latest, sn, presamples, wanted)
        trials = store.input_of(rerun, TRIALS) if rerun is not None else latest
    return write_scores(
        store,
        trials=trials,
        presamples=presamples,
        sn=sn,
        scoring=scoring,
        only_unscored=False,
        stage="rescore",
        redo=redo,
        device=device,
        log=log,
    )


def earlier_rescore(
    store: RunStore, latest: VersionInfo, sn: VersionInfo, presamples: VersionInfo, config: dict
) -> VersionInfo | None:
    """The rescore output (by this SN, of these pre-samples, with this config) that the latest
    trials are, or were only rescored from since (`earlier_run`'s same_rows), else None."""
    wanted = config_dict(config)

    def made_by_this_call(version: VersionInfo) -> bool:
        return (
            version.stage == "rescore"
            and version.config == wanted
            and _has_input(version, sn)
            and _has_input(version, presamples)
        )

    return earlier_run(store, latest, made_by_this_call, same_rows=True)


def sn_provenance_config(config: SiameseConfig, device: str) -> dict:
    """What an SN checkpoint's provenance records as its config (the design with the precision
    the device trains in, and a non-CPU device): also what `score` compares to continue the
    latest checkpoint."""
    return config.resolved(device).to_dict() | device_facts(device)


def require_finite_scores(trials: VersionInfo) -> None:
    score = read_trial_table(trials.path)[SCORE]
    if not np.all(np.isfinite(score)):
        bad = int((~np.isfinite(score)).sum())
        raise DatasetError(f"{trials.ref} has {bad} trials whose S is not finite")


def train_sn(
    store: RunStore,
    *,
    seed: int,
    config: SiameseConfig,
    trials: VersionInfo,
    presamples: VersionInfo,
    previous: VersionInfo | None,
    redo: bool,
    log: Callable[[str], None],
    device: str = "cpu",
) -> StageResult:
    """Pre-train (first time) or update the SN and publish it as an `sn` checkpoint version."""
    inputs = [v for v in (presamples, trials, previous) if v is not None]
    config = config.resolved(device)  # "auto" would name other weights on another machine

    @torch_threads()
    def build(out_dir: Path) -> None:
        pre = load_presample_set(presamples)
        guard: dict[str, object] = {}
        if previous is None:
            net, teaching, tried = pretrained_sn(pre, config, seed, device, log)
            if tried > 1:
                guard[INITS_TRIED] = tried
        else:
            net, _, teaching = load_siamese(previous.path, device)
        sides = successful_side_images(trials.path)
        if len(sides):
            net.train()
            train_seed = derive_seed(seed, "sn-train")
            history, kept = unless_collapsed(
                net,
                pre.images,
                config,
                lambda: train_on_trials(
                    net, pre.images, pre.optimal, sides, teaching, config, train_seed
                ),
            )
            log(
                f"score: SN trained {len(history)} steps on {len(sides)} successful trials, "
                f"last loss {history[-1]['loss']:.4f}"
                if history
                else "score: no SN steps"
            )
            if not kept:
                guard[UPDATE_REFUSED] = True
                log("score: the update put every pre-sample at one point; kept the SN before it")
        save_siamese(out_dir, net, config, teaching, {SN_GUARD: guard} if guard else None)

    return run_stage(
        store,
        stage="score-sn",
        kind="checkpoint",
        name=SN,
        inputs=inputs,
        config=sn_provenance_config(config, device),
        seed=seed,
        build=build,
        redo=redo,
        log=log,
    )


def pretrained_sn(
    pre: PresampleSet, config: SiameseConfig, seed: int, device: str, log: Callable[[str], None]
) -> tuple[SiameseNet, TeachingSignal, int]:
    """Algorithm 1, line 1: calibrate the teaching signal and pre-train on the pre-samples
    (from up to `N_INITS` initialisations); also returns how many it tried."""
    opt, sub = pre.optimal, ~pre.optimal
    teaching = calibrate(
        pre.images[opt],
        pre.images[sub],
        config.pixel_threshold,
        pre.groups[opt],
        pre.groups[sub],
        config.teaching_rule,
        pre.pictures,
    )
    thresholds = " / ".join(f"{t:.0f}" for t in teaching.thresholds)
    log(
        f"score: teaching signal count threshold {thresholds} px ({teaching.rule}; "
        f"balanced accuracy {teaching.balanced_accuracy:.2f} on the pre-samples)"
    )
    # The first initialisation's seed is the one before the guard: the same SN where it holds.
    inits = [derive_seed(seed, "sn-init", *([k] if k else [])) for k in range(N_INITS)]
    net, tried = pretrain_from_inits(
        pre.images, pre.optimal, config, inits, derive_seed(seed, "sn-pretrain"), device
    )
    if collapsed(net, pre.images, config):
        log(f"score: pre-training put every pre-sample at one point from {tried} initialisations")
    elif tried > 1:
        log(f"score: pre-training kept the pre-samples apart from initialisation {tried}")
    return net, teaching, tried


def successful_side_images(trials: Path) -> np.ndarray:
    table = read_trial_table(trials)
    rows = np.flatnonzero(table[SUCCESS].astype(bool))
    return read_side_images(trials, rows) if len(rows) else np.zeros((0, 1, 1, 3), np.uint8)


def write_scores(
    store: RunStore,
    *,
    trials: VersionInfo,
    presamples: VersionInfo,
    sn: VersionInfo,
    scoring: ScoreConfig,
    only_unscored: bool,
    stage: str,
    redo: bool,
    log: Callable[[str], None],
    device: str = "cpu",
) -> StageResult:
    """A trials version with S (Eq. 6) and y of the successful trials; failures keep S=0, y=-1."""
    cell = cell_shape(presamples)

    @torch_threads()
    def scores() -> tuple[np.ndarray, np.ndarray]:
        net, config, teaching = load_siamese(sn.path, device)
        pre = load_presample_set(presamples)
        table = read_trial_table(trials.path)
        S = table[SCORE].astype(np.float64).copy()
        y = table[LABEL].astype(np.int64).copy()
        todo = table[SUCCESS].astype(bool)
        if only_unscored:
            todo &= y == LABEL_UNSCORED
        rows = np.flatnonzero(todo)
        if len(rows):
            sides = read_side_images(trials.path, rows)
            with torch.no_grad():
                groups = scoring.groups(pre.optimum_groups, n_sizes=cell[1])
                S[rows], _ = score_images(net, sides, pre.optimum_images, config, scoring, groups)
            y[rows] = [
                teaching.label_against(image, pre.optimum_images, pre.optimum_groups)
                for image in sides
            ]
        log(f"{stage}: S and y of {len(rows)} trials (norm '{scoring.norm}')")
        return S, y

    config = scores_config(only_unscored, scoring, device, cell)
    call = {"stage": stage, "config": config, "redo": redo, "log": log}
    return scored_trials(store, trials, [presamples, sn], scores, **call)


def scored_trials(
    store: RunStore,
    trials: VersionInfo,
    teachers: list[VersionInfo],
    scores: Callable[[], tuple[np.ndarray, np.ndarray]],
    **stage: Any,
) -> StageResult:
    """A stage publishing `trials` again with the S and y `scores()` gives them, made from
    `trials` and the `teachers` (the versions S and y come from). `stage`: run_stage's
    stage, config, redo and log."""

    def build(out_dir: Path) -> None:
        S, y = scores()
        with_scores(trials.path, out_dir, S, y)

    inputs = [trials, *teachers]
    return run_stage(
        store, kind="dataset", name=TRIALS, inputs=inputs, seed=None, build=build, **stage
    )
