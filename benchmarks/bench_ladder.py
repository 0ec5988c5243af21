"""The ablation ladder: which part of the method loses condition (1)?

Everything is held fixed but one thing per rung: the world, the SSD design and its training
budget (iterations), the 100-trial evaluation (1..5 objects x 20) and the seed. R1-R3 share one
random-policy trial set (the same `collect` stage in every rung's root: the same content hash).

- R0: oracle grasps at the designed optimum, S = 1 (the detector alone).
- R1: the random trials, S from the simulator's true error with Eq. 6's norm:
  S = exp(-d^2 / margin), d^2 = (position error / 1.0 cm)^2 + (angle error / 5 deg)^2,
  i.e. d in units of condition (1)'s tolerances (a perfect score, angle included).
- R2: the random trials, S from the SNs trained on them (the method's score, offline).
- R3: the random trials, S = alpha = 1 (the baseline's loss).
- R4 / R5: the online loop (Algorithm 1, the SSD proposing its own trials), proposed /
  baseline: the `medium` preset, whose 2,000 iterations are the ladder's budget (its 20 scenes
  collect fewer trials than the offline set: the loop chooses its own).
- R6: the trial set an online run collected, with its own S (`--from-run`, an R4-like run's
  root), trained offline from fresh weights with the same budget: whether the online loop's
  figure is lost in the trials it chose (their poses and S) or in how it trained on them
  (growing data, each stage continuing the last).
- R7: the online loop with the oracle's S (R1's teaching signal, online: `teacher="oracle"`):
  what Algorithm 1 reaches when S is perfect, angle included.
- R8: the same with the true position error alone (`teacher="oracle-position"`): the best a
  camera 2 blind to the grasp's skew could teach.
- R9-R11, Algorithm 1's line 1 (the pre-samples d' in D1, `--train_ssd.with_presamples`):
  R9 the pre-samples alone (no trial: what the person's 30 grasps teach the detector by
  themselves), R10 R2 with them, R11 R4 with them. R9 against R10 and R11 is the share of the
  pre-samples in the method's figure, and what the trials and their S add to it.
- R5 is the like-for-like baseline: Algorithm 1 with binary teaching, its D1 beginning as d'
  too (each pre-sample a success with S = 1). R12 is the baseline without d' (D1 the trials
  alone). R13 / R14 split Eq. 1-2's feedback, both with d' in D1: R13 S's weighting of the
  positives alone (alpha_k = 1), R14 alpha_k alone (S = 1). So R11 - R5 is the method's
  effect, R11 - R14 S's share, R11 - R13 alpha_k's, R5 - R12 and R11 - R4 d''s.
- R15 / R16: the other reading of line 1, D1 beginning as the optimum pre-samples alone
  (`--train_ssd.presamples_in_d1 optimum`): R15 the baseline (no sub-optimal pre-sample shown
  it as a success), R16 the proposed method. R16 - R15 is the method's effect in that reading,
  R15 - R5 what the sub-optimal pre-samples cost the baseline.

Every rung orders the candidates by p(grasp) (SSDConfig's default). `--world.<field>` and
`--sn.<field>` options set the cell and the SNs of every rung (as `siamgrasp run` does).
`--online-root` puts the online rungs where `siamgrasp compare --preset medium` keeps its seed runs
(<root>/cylinder-<optimum>/<method>/seed<k>): R11 and R5 are compare's proposed and baseline
runs (D1 with the pre-samples is compare's default), so each reuses the other's stages; a rung
that departs from compare's run is named so (R4: proposed-no-d1, R7: proposed-oracle-no-d1).

    .venv/bin/python -m benchmarks.bench_ladder [--scenes 50] [--iterations 2000] [--workers 2]
        [--rungs R5,R11,R12,R13,R14] [--world NAME] [--world.gripper.pad_contact point ...]
"""

import argparse
import dataclasses
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import torch

from benchmarks.supervised_check import SupervisedCheckConfig, collect_oracle_trials
from siamgrasp import __version__
from siamgrasp.cli.config_bridge import parse_config
from siamgrasp.datasets import RunStore, VersionInfo, read_trial_table
from siamgrasp.datasets.lock import writer_lock
from siamgrasp.errors import ConfigError
from siamgrasp.models.device import PRECISIONS
from siamgrasp.models.siamese import SiameseConfig
from siamgrasp.models.ssd import SSDConfig
from siamgrasp.models.ssd.config import LR_SCHEDULES
from siamgrasp.pipeline.collect import CollectConfig, collect
from siamgrasp.pipeline.compare import FIGURES, run_name
from siamgrasp.pipeline.evaluate import EvaluateConfig, evaluate
from siamgrasp.pipeline.oracle_score import oracle_score
from siamgrasp.pipeline.presample import PresampleConfig, presample
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.run import run
from siamgrasp.pipeline.run_config import MEDIUM, PAPER, RunConfig
from siamgrasp.pipeline.score import score
from siamgrasp.pipeline.train_ssd import TrainSSDConfig, train_ssd
from siamgrasp.sim import WorldConfig
from siamgrasp.statistics import wilson_interval
from siamgrasp.worlds import DEFAULT_WORLD, WORLD_NAMES, in_world

# R6 needs --from-run, so it runs only when asked for by name.
RUNGS = tuple(f"R{k}" for k in (0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16))
RUNG_NAMES = {
    "R0": "oracle grasps, S = 1",
    "R1": "random trials, true S (Eq. 6 norm of the true error)",
    "R2": "random trials, S from the SNs (offline)",
    "R3": "random trials, S = alpha = 1 (baseline loss)",
    "R4": "online loop, proposed",
    "R5": "online loop, baseline (d' in D1: like for like)",
    "R6": "the online loop's trials and S, trained offline",
    "R7": "online loop, proposed, true S (the oracle teacher)",
    "R8": "online loop, proposed, true S of the position alone",
    "R9": "the pre-samples alone in D1 (no trial)",
    "R10": "random trials, S from the SNs (offline), pre-samples in D1",
    "R11": "online loop, proposed, pre-samples in D1",
    "R12": "online loop, baseline without d' (D1 the trials alone)",
    "R13": "online loop, S weights the positives alone (alpha_k = 1), d' in D1",
    "R14": "online loop, alpha_k alone (S = 1), d' in D1",
    "R15": "online loop, baseline, the optimum pre-samples alone in D1",
    "R16": "online loop, proposed, the optimum pre-samples alone in D1",
}
# The rungs whose D1 holds the pre-samples (Algorithm 1, line 1).
D1_RUNGS = ("R5", "R9", "R10", "R11", "R13", "R14", "R15", "R16")
# The rungs whose D1 begins as the optimum pre-samples alone.
OPTIMUM_D1_RUNGS = ("R15", "R16")


ONLINE_RUNGS = {
    "R4": ("proposed", "sn"),
    "R5": ("baseline", "sn"),
    "R7": ("proposed", "oracle"),
    "R8": ("proposed", "oracle-position"),
    "R11": ("proposed", "sn"),
    "R12": ("baseline", "sn"),
    "R13": ("score_only", "sn"),
    "R14": ("alpha_only", "sn"),
    "R15": ("baseline", "sn"),
    "R16": ("proposed", "sn"),
}


# The medium preset's SNs with the default world's teaching rule.
LADDER_SN = in_world(MEDIUM.sn, DEFAULT_WORLD)


@dataclasses.dataclass(frozen=True)
class LadderSettings:
    scenes: int = 50  # scenes of the random trial set and of the online loop (paper: N_env 50)
    n_obj: int = 5  # objects per scene (paper: N_obj 5)
    iterations: int = 2000  # SSD training iterations of every rung
    eval_trials_per_setup: int = 20  # 1..5 objects x this (paper: 20, 100 trials)
    sn: SiameseConfig = LADDER_SN  # the SNs (R2, R4); train_steps are its updates per scene
    online_scenes: int = MEDIUM.n_env  # scenes of the online rungs R4 / R5
    seed: int = 0
    world: WorldConfig = dataclasses.field(
        default_factory=lambda: in_world(WorldConfig(), DEFAULT_WORLD)
    )
    ssd: SSDConfig = PAPER.ssd  # the detector of every rung (`--precision` sets its training's)
    presample: PresampleConfig = PAPER.presample  # d' of the rungs that make pre-samples
    from_run: str = ""  # R6: the online run whose latest trial set it trains on


def collect_random_trials(store: RunStore, s: LadderSettings) -> VersionInfo:
    """The shared random-policy trial set: `collect` without an SSD (every pose random)."""
    config = CollectConfig(n_obj=s.n_obj)
    cell = {"world": s.world, "policy": RandomPolicyConfig()}
    return collect(store, episodes=s.scenes, seed=s.seed, config=config, **cell, log=_quiet).version


def online_trials(s: LadderSettings) -> VersionInfo:
    """R6's trial set: the latest trials version of an online run, as it scored them."""
    if not s.from_run:
        raise SystemExit("rung R6 needs --from-run (an online run's root)")
    return RunStore(Path(s.from_run)).latest("trials")


def run_rung(rung: str, root: Path, s: LadderSettings, online_root: Path | None = None) -> dict:
    """One rung in its own run root; returns its figures (and what it trained on)."""
    torch.set_num_threads(1)
    started = time.perf_counter()
    store = RunStore(root)
    extra: dict = {}
    if rung in ONLINE_RUNGS:
        extra = _online(rung, _online_path(rung, root, s, online_root), s)
    else:
        ssd, extra = _offline(rung, store, s)
        eval_cfg = EvaluateConfig(trials_per_setup=s.eval_trials_per_setup)
        cell = {"world": s.world, "policy": RandomPolicyConfig()}
        _, figures = evaluate(store, ssd=ssd, seed=s.seed, config=eval_cfg, **cell, log=_quiet)
        extra["figures"] = figures
    figures = extra.pop("figures")
    n = figures["trials"]
    return {
        "name": RUNG_NAMES[rung],
        **{k: figures[k] for k in FIGURES},
        "eval_trials": n,
        "cond1_wilson95": wilson_interval(round(figures["cond1"] * n), n),
        **extra,
        "wall_s": round(time.perf_counter() - started, 1),
    }


def _offline(rung: str, store: RunStore, s: LadderSettings) -> tuple[VersionInfo, dict]:
    baseline = rung == "R3"
    with_d1 = rung in D1_RUNGS
    extra: dict = {}
    trials = _offline_trials(rung, store, s)
    if trials is not None:
        extra["trial_set"] = _describe(trials)
    if rung == "R1":
        trials = oracle_score(store, trials=trials, margin=PAPER.sn.margin, log=_quiet).version
    elif rung in ("R2", "R10"):
        trials = _sn_scores(store, trials, s, with_d1)
        extra["sn_ranking"] = _ranking(trials)
    presamples = _presamples(store, s, with_image1=True) if with_d1 else None
    config = TrainSSDConfig(iterations=s.iterations, with_presamples=with_d1)
    detector = {"method": "baseline" if baseline else "proposed", "ssd": s.ssd}
    ssd = train_ssd(
        store,
        seed=s.seed,
        config=config,
        **detector,
        trials=trials,
        presamples=presamples,
        log=_quiet,
    )
    return ssd.version, extra


def _offline_trials(rung: str, store: RunStore, s: LadderSettings) -> VersionInfo | None:
    """The trial set an offline rung trains on (R9 has none: the pre-samples alone)."""
    if rung == "R0":
        oracle = SupervisedCheckConfig(train_scenes=s.scenes, n_obj=s.n_obj, world=s.world)
        return collect_oracle_trials(store, seed=s.seed, config=oracle, log=_quiet).version
    if rung == "R6":
        return online_trials(s)
    if rung == "R9":
        return None
    return collect_random_trials(store, s)


def _presamples(store: RunStore, s: LadderSettings, with_image1: bool) -> VersionInfo:
    """d': camera 2's pictures for the SNs, and camera 1's with their boxes for D1."""
    config = dataclasses.replace(s.presample, record_image1=with_image1)
    return presample(store, seed=s.seed, config=config, world=s.world, log=_quiet).version


def _sn_scores(
    store: RunStore, trials: VersionInfo, s: LadderSettings, with_image1: bool
) -> VersionInfo:
    """R2, R10: pre-samples, the SN pre-trained and trained on the whole set, S and y of every
    trial.

    One SN update of train_steps x scenes steps: the online loop's number of steps."""
    pre = _presamples(store, s, with_image1)
    sn_cfg = dataclasses.replace(s.sn, train_steps=s.sn.train_steps * s.scenes)
    _, scored = score(
        store,
        seed=s.seed,
        config=sn_cfg,
        trials=trials,
        presamples=pre,
        continue_latest=False,  # a re-run reuses this rung's SN, not a newer one
        log=_quiet,
    )
    return scored.version


def online_config(rung: str, s: LadderSettings) -> RunConfig:
    """The online rungs (ONLINE_RUNGS): the medium preset's loop with the ladder's budget,
    world and evaluation."""
    method, teacher = ONLINE_RUNGS[rung]
    return dataclasses.replace(
        MEDIUM,
        method=method,
        teacher=teacher,
        n_env=s.online_scenes,
        collect=dataclasses.replace(MEDIUM.collect, n_obj=s.n_obj),
        train_ssd=TrainSSDConfig(
            iterations=max(1, s.iterations // s.online_scenes),
            with_presamples=_with_presamples(rung, method),
            presamples_in_d1="optimum" if rung in OPTIMUM_D1_RUNGS else "all",
        ),
        presample=s.presample,
        evaluate=EvaluateConfig(trials_per_setup=s.eval_trials_per_setup),
        schedule="sequential",
        world=s.world,
        sn=s.sn,
        ssd=s.ssd,
    )


def _with_presamples(rung: str, method: str) -> bool:
    """D1 holds the pre-samples in the D1 rungs only (for either method, as in compare's runs,
    so R11 and R5 are compare's proposed and baseline runs)."""
    return rung in D1_RUNGS


def _online_path(rung: str, root: Path, s: LadderSettings, online_root: Path | None) -> Path:
    """The rung's run under `--online-root`, named as compare names its run where the two are
    the same run, and after what departs from it otherwise."""
    if online_root is None:
        return root
    config = online_config(rung, s)
    method = config.method if config.teacher == "sn" else f"{config.method}-{config.teacher}"
    if not config.train_ssd.with_presamples:
        method += "-no-d1"
    elif config.train_ssd.presamples_in_d1 == "optimum":
        method += "-optimum-d1"
    return online_root / run_name(s.world.object, s.world.optimum, method, s.seed)


def _online(rung: str, root: Path, s: LadderSettings) -> dict:
    config = online_config(rung, s)
    with writer_lock(root, log=_quiet):
        state = run(root, config, seed=s.seed, log=_quiet)
    scenes = [e for e in state.events if e["event"] == "collect"]
    evals = [e for e in state.events if e["event"] == "eval"]
    return {
        "figures": evals[-1],
        "trial_set": _describe(state.trials),
        "ssd_share_per_scene": [round(e["ssd_share"], 3) for e in scenes],
        "iterations": config.train_ssd.iterations * config.n_env,
    }


def _describe(trials: VersionInfo) -> dict:
    table = read_trial_table(trials.path)
    success = table["grasp.success"].astype(bool)
    return {
        "version": trials.ref,
        "content_hash": trials.content_hash,
        "trials": len(success),
        "successes": int(success.sum()),
        "successes_within_1cm_5deg": int((success & table["sim.strict"].astype(bool)).sum()),
    }


def _ranking(trials: VersionInfo) -> dict:
    """How S ranks the successes by their true error (Spearman; -1 = perfect)."""
    from scipy.stats import spearmanr

    table = read_trial_table(trials.path)
    ok = table["grasp.success"].astype(bool)
    S = table["grasp.score"][ok]
    near = table["sim.angle_error_deg"][ok] <= 10.0
    return {
        "spearman_S_position_error": float(spearmanr(S, table["sim.position_error_cm"][ok])[0]),
        "spearman_S_angle_error": float(spearmanr(S, table["sim.angle_error_deg"][ok])[0]),
        "spearman_S_position_error_within_10deg": float(
            spearmanr(S[near], table["sim.position_error_cm"][ok][near])[0]
        ),
        "n_successes": int(ok.sum()),
    }


def ladder(
    out: Path,
    s: LadderSettings,
    rungs=RUNGS,
    workers: int = 1,
    online_root: Path | None = None,
) -> dict:
    """Run the rungs (each in out/<rung>, reused when finished) and write the JSON record."""
    started = time.perf_counter()
    load_start = os.getloadavg()
    if workers == 1:
        results = {r: run_rung(r, out / r, s, online_root) for r in rungs}
    else:  # rungs are independent runs: one process each, one torch thread per process
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            futures = {r: pool.submit(run_rung, r, out / r, s, online_root) for r in rungs}
            results = {r: f.result() for r, f in futures.items()}
    return {
        "benchmark": "bench_ladder",
        "rungs": results,
        "settings": dataclasses.asdict(s)
        | {"workers": workers, "ssd": s.ssd.to_dict(), "online_root": str(online_root)},
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "torch": torch.__version__,
            "siamgrasp": __version__,
            "load_average_at_start": load_start,
            "load_average_at_end": os.getloadavg(),
        },
        "wall_s": round(time.perf_counter() - started, 1),
    }


def table_markdown(record: dict) -> str:
    """The ladder as a README table."""
    lines = [
        "| rung | what | cond. (1) [Wilson 95%] | cond. (2) | within 1 cm | within 5 deg "
        "| median pos. error | median angle error | cond. (1) as held |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for rung, r in record["rungs"].items():
        low, high = r["cond1_wilson95"]
        lines.append(
            f"| {rung} | {r['name']} | {100 * r['cond1']:.0f}% [{100 * low:.0f}, {100 * high:.0f}] "
            f"| {100 * r['cond2']:.0f}% | {100 * r['position_ok']:.0f}% "
            f"| {100 * r['angle_ok']:.0f}% | {r['median_position_error_cm']:.2f} cm "
            f"| {r['median_angle_error_deg']:.1f} deg | {_percent(r.get('held_cond1'))} |"
        )
    return "\n".join(lines)


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.0f}%"


@dataclasses.dataclass(frozen=True)
class LadderCell:
    """What the `--world.<field>` / `--sn.<field>` options set for every rung."""

    world: WorldConfig = dataclasses.field(
        default_factory=lambda: in_world(WorldConfig(), DEFAULT_WORLD)
    )
    sn: SiameseConfig = LadderSettings.sn


def cell_options(args: list[str], optimum: str, world: str = DEFAULT_WORLD) -> LadderCell:
    """The cell and SNs `args` describe over the named world `world` (the project's own option
    parser: ConfigError on an unknown option or a bad value)."""
    base = in_world(LadderCell(world=WorldConfig(optimum=optimum)), world)
    return parse_config(LadderCell, args, base=base)


def _quiet(_line: str) -> None:
    pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_ladder.json"))
    parser.add_argument("--runs", type=Path, default=Path("benchmarks/results/ladder_runs"))
    parser.add_argument("--scenes", type=int, default=LadderSettings.scenes)
    parser.add_argument("--iterations", type=int, default=LadderSettings.iterations)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rungs", default=",".join(RUNGS))
    parser.add_argument("--optimum", default="center")
    parser.add_argument("--world", default=DEFAULT_WORLD, choices=WORLD_NAMES)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--online-root", type=Path, default=None)
    parser.add_argument("--precision", choices=PRECISIONS, default=PAPER.ssd.train.train_precision)
    parser.add_argument("--lr-schedule", choices=LR_SCHEDULES, default=PAPER.ssd.train.lr_schedule)
    parser.add_argument("--from-run", default="", help="R6: an online run's root")
    args, rest = parser.parse_known_args()
    try:
        cell = cell_options(rest, args.optimum, args.world)
    except ConfigError as error:
        parser.error(str(error))
    settings = LadderSettings(
        scenes=args.scenes,
        iterations=args.iterations,
        seed=args.seed,
        world=cell.world,
        sn=cell.sn,
        ssd=PAPER.ssd.replace(train_precision=args.precision, lr_schedule=args.lr_schedule),
        from_run=args.from_run,
    )
    record = ladder(args.runs, settings, args.rungs.split(","), args.workers, args.online_root)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    print(table_markdown(record))
    print(f"wall {record['wall_s']} s -> {args.out}")


if __name__ == "__main__":
    main()
