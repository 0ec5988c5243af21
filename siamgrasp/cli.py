"""The `siamgrasp` console command: a thin shell around the stages.

Every user-facing error is a `SiamgraspError`; it is printed on one line and the command exits
with status 2, leaving no half-written version behind (stages publish atomically).
"""

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from siamgrasp.errors import DatasetError, SiamgraspError

Handler = Callable[[argparse.Namespace], int]


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if getattr(args, "writes", False):
            from siamgrasp.datasets.lock import writer_lock

            with writer_lock(args.root, wait=not args.no_wait, log=_stderr):
                return int(args.handler(args))
        return int(args.handler(args))
    except SiamgraspError as error:
        print(f"siamgrasp {args.command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # not a directory, read-only, no space, file too large, ...
        where = f": {error.filename}" if error.filename else ""
        print(f"siamgrasp {args.command}: error: {error.strerror or error}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"siamgrasp {args.command}: interrupted; re-run the same command to resume",
            file=sys.stderr,
        )
        return 130


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="siamgrasp",
        description="Online self-supervised grasp learning (SSD + Siamese networks) "
        "on versioned LeRobot datasets.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_presample(commands)
    _add_collect(commands)
    _add_score(commands)
    _add_rescore(commands)
    _add_train_ssd(commands)
    _add_evaluate(commands)
    _add_versions(commands)
    _add_compare(commands)
    _add_viz(commands)
    _add_report(commands)
    _add_run(commands)
    return parser


def _common(
    sub: argparse.ArgumentParser, *, seed: bool = True, world: bool = True, redo: bool = True
) -> None:
    sub.add_argument("--root", type=Path, required=True, help="run directory holding the versions")
    if seed:
        sub.add_argument("--seed", type=int, default=0, help="the stage's seed (default 0)")
    if world:
        sub.add_argument(
            "--object",
            default="cylinder",
            help="cylinder, pen, scissors, ladle or rice_paddle (default cylinder)",
        )
        sub.add_argument(
            "--optimum",
            default="center",
            help="designed optimum: center, left or right for the cylinder",
        )
    if redo:
        sub.add_argument(
            "--redo",
            action="store_true",
            help="rebuild even if an identical run already made a version",
        )
    sub.add_argument(
        "--no-wait",
        action="store_true",
        help="fail at once when another command is writing to the root (default: wait)",
    )
    sub.set_defaults(writes=True)  # holds the root's writer lock (datasets/lock.py)


def _add_presample(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser(
        "presample", help="make the pre-samples of the optimum (Alg. 1, l. 1)"
    )
    _common(sub)
    sub.add_argument("--n-presamples", type=int, default=30, help="|d'| (default 30)")
    sub.set_defaults(handler=_run_presample)


def _add_collect(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser(
        "collect", help="run scenes of Algorithm 1 and append a trials version"
    )
    _common(sub)
    sub.add_argument("--episodes", type=int, required=True, help="scenes to collect")
    sub.add_argument("--n-obj", type=int, default=5, help="N_obj: objects per scene (default 5)")
    sub.add_argument(
        "--n-trial",
        type=int,
        default=5,
        help="N_trial: candidates tried before random poses (default 5)",
    )
    sub.add_argument("--max-attempts", type=int, default=40, help="grasp attempts per scene cap")
    sub.add_argument(
        "--angle-spread-deg",
        type=float,
        default=None,
        help="random grasps: angle spread around the blob's cross axis (deg)",
    )
    sub.add_argument(
        "--input",
        default=None,
        help="trials version to append to, e.g. trials@3 (default: the latest)",
    )
    sub.add_argument("--fresh", action="store_true", help="start a new history (no base version)")
    sub.add_argument(
        "--ssd",
        default=None,
        help="SSD checkpoint proposing candidates, e.g. ssd@2 (default: random poses)",
    )
    sub.set_defaults(handler=_run_collect)


def _add_score(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser(
        "score", help="train/update the SN and give S and y to the unscored trials"
    )
    _common(sub, world=False)
    sub.add_argument("--input", default=None, help="trials version to score (default: latest)")
    # None: SiameseConfig's own default (one place for every default).
    sub.add_argument("--input-size", type=int, default=None, help="SN input side in pixels")
    sub.add_argument("--pretrain-steps", type=int, default=None, help="SN pre-training steps")
    sub.add_argument("--train-steps", type=int, default=None, help="SN steps on trials")
    sub.add_argument("--norm", default=None, help="Eq. 6 norm: exp, minmax or clip")
    sub.add_argument("--lr", type=float, default=None, help="Adam step size of the SN")
    sub.set_defaults(handler=_run_score)


def _add_rescore(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("rescore", help="recompute S and y of every trial (Alg. 1, l. 20)")
    _common(sub, seed=False, world=False)
    sub.add_argument("--input", default=None, help="trials version to rescore (default: latest)")
    sub.add_argument("--sn", default=None, help="SN checkpoint, e.g. sn@2 (default: latest)")
    sub.set_defaults(handler=_run_rescore)


def _add_train_ssd(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("train-ssd", help="train the SSD on a trials version (Eq. 1-2)")
    _common(sub, world=False)
    sub.add_argument("--iterations", type=int, default=200, help="SSD training iterations")
    sub.add_argument("--baseline", action="store_true", help="alpha_k = 1 and S = 1 (Sec. V-A)")
    sub.add_argument("--input", default=None, help="trials version (default: the latest)")
    sub.add_argument(
        "--continue-from",
        default=None,
        help="SSD checkpoint to continue training, e.g. ssd@1 (default: fresh)",
    )
    sub.add_argument("--backbone", default="small", help="small (CPU) or vgg16 (SSD300, GPU)")
    sub.set_defaults(handler=_run_train_ssd)


def _add_evaluate(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("evaluate", help="the paper's test protocol for an SSD checkpoint")
    _common(sub)
    sub.add_argument("--ssd", default=None, help="SSD checkpoint (default: the latest)")
    sub.add_argument("--trials-per-setup", type=int, default=20, help="trials per object count")
    sub.set_defaults(handler=_run_evaluate)


def _add_versions(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("versions", help="list every version in a run directory")
    sub.add_argument("--root", type=Path, required=True, help="run directory")
    sub.add_argument("--json", action="store_true", help="one JSON object per line")
    sub.set_defaults(handler=_run_versions)


def _add_run(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("run", help="the main job: Algorithm 1's online loop end to end")
    _common(sub, redo=False)  # a run reuses its stages; rebuild one with that stage's --redo
    sub.add_argument(
        "--preset",
        default="quick",
        help="quick (a few minutes on 2 cores), medium (the smallest loop that measures the "
        "method, ~10 minutes), paper (Algorithm 1's parameters) or tiny (a smoke test)",
    )
    sub.add_argument("--method", default="proposed", help="proposed or baseline (S = alpha = 1)")
    sub.add_argument(
        "--schedule", default=None, help="pipelined (training in a second process) or sequential"
    )
    sub.add_argument(
        "--live",
        action="store_true",
        help="show the run in a Rerun viewer, refreshed after every scene",
    )
    sub.set_defaults(handler=_run_main)


def _add_compare(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("compare", help="proposed vs baseline over objects and seeds")
    sub.add_argument("--root", type=Path, required=True, help="folder for the runs and figures")
    sub.add_argument("--objects", default="cylinder", help="comma list, e.g. cylinder,pen")
    sub.add_argument("--optima", default="center", help="cylinder designs, e.g. center,left,right")
    sub.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per method (default 5)")
    sub.add_argument("--preset", default="quick", help="run preset: quick, medium, paper or tiny")
    sub.add_argument(
        "--workers", type=int, default=1, help="runs at once, one process and core each"
    )
    sub.set_defaults(handler=_run_compare)


def _add_viz(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("viz", help="write a Rerun recording of the run's trial history")
    sub.add_argument("--root", type=Path, required=True, help="run directory")
    sub.add_argument("--out", type=Path, default=None, help="the .rrd to write (default R/run.rrd)")
    viewer = sub.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    viewer.add_argument("--serve", action="store_true", help="serve the Rerun web viewer")
    sub.set_defaults(handler=_run_viz)


def _add_report(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("report", help="figures (Fig. 4-6), Table II and report.md")
    sub.add_argument("--root", type=Path, required=True, help="run directory")
    sub.add_argument("--out", type=Path, default=None, help="folder (default R/report)")
    sub.set_defaults(handler=_run_report)


def _given(args: argparse.Namespace, names: Sequence[str]) -> dict:
    """The options the user gave (not None), as config keyword arguments."""
    return {name: getattr(args, name) for name in names if getattr(args, name) is not None}


def _world_config(args: argparse.Namespace):
    from siamgrasp.sim import WorldConfig

    return WorldConfig(object=args.object, optimum=args.optimum)


def _run_presample(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.presample import PresampleConfig, presample

    config = PresampleConfig(n_presamples=args.n_presamples, world=_world_config(args))
    presample(RunStore(args.root), seed=args.seed, config=config, redo=args.redo)
    return 0


def _run_collect(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.collect import TRIALS, CollectConfig, collect
    from siamgrasp.pipeline.random_policy import RandomPolicyConfig

    store = RunStore(args.root)
    config = CollectConfig(
        n_obj=args.n_obj,
        n_trial=args.n_trial,
        max_attempts=args.max_attempts,
        world=_world_config(args),
        policy=RandomPolicyConfig(**_given(args, ("angle_spread_deg",))),
    )
    if args.fresh:
        base = None
    else:
        base = store.resolve(args.input) if args.input else store.latest(TRIALS)
    ssd = store.resolve(args.ssd, kind="checkpoint") if args.ssd else None
    collect(
        store,
        episodes=args.episodes,
        seed=args.seed,
        config=config,
        base=base,
        ssd=ssd,
        redo=args.redo,
    )
    return 0


def _run_score(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.models.siamese import SiameseConfig
    from siamgrasp.pipeline.score import score

    store = RunStore(args.root)
    names = ("input_size", "pretrain_steps", "train_steps", "norm", "lr")
    config = SiameseConfig(**_given(args, names))
    trials = store.resolve(args.input) if args.input else None
    score(store, seed=args.seed, config=config, trials=trials, redo=args.redo)
    return 0


def _run_rescore(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.score import rescore

    store = RunStore(args.root)
    trials = store.resolve(args.input) if args.input else None
    sn = store.resolve(args.sn, kind="checkpoint") if args.sn else None
    rescore(store, trials=trials, sn=sn, redo=args.redo)
    return 0


def _run_train_ssd(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.models.ssd import SSDConfig
    from siamgrasp.pipeline.train_ssd import TrainSSDConfig, train_ssd

    store = RunStore(args.root)
    size = 300 if args.backbone == "vgg16" else 128
    config = TrainSSDConfig(
        iterations=args.iterations,
        baseline=args.baseline,
        ssd=SSDConfig(backbone=args.backbone, input_size=size),
    )
    trials = store.resolve(args.input) if args.input else None
    previous = store.resolve(args.continue_from, kind="checkpoint") if args.continue_from else None
    train_ssd(
        store, seed=args.seed, config=config, trials=trials, previous=previous, redo=args.redo
    )
    return 0


def _run_evaluate(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.evaluate import EvaluateConfig, append_metrics, evaluate
    from siamgrasp.pipeline.score import require_latest
    from siamgrasp.pipeline.train_ssd import SSD

    store = RunStore(args.root)
    ssd = (
        store.resolve(args.ssd, kind="checkpoint")
        if args.ssd
        else require_latest(store, SSD, "train-ssd", kind="checkpoint")
    )
    config = EvaluateConfig(trials_per_setup=args.trials_per_setup, world=_world_config(args))
    result, figures = evaluate(store, ssd=ssd, seed=args.seed, config=config, redo=args.redo)
    if not result.reused:
        append_metrics(
            store,
            {
                "event": "eval",
                "ssd": ssd.ref,
                "eval": result.version.ref,
                "seed": args.seed,
                "object": args.object,
                "optimum": args.optimum,
                **figures,
            },
        )
    print(json.dumps(figures, sort_keys=True))
    return 0


def _run_versions(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore

    if not args.root.is_dir():
        raise DatasetError(f"no run directory at {args.root}")
    for version in RunStore(args.root).versions():
        if args.json:
            print(json.dumps(version.to_json(), sort_keys=True))
        else:
            inputs = ", ".join(f"{i['name']}@v{i['version']}" for i in version.inputs) or "-"
            short_hash = version.content_hash.removeprefix("sha256:")[:12]
            print(
                f"{version.name}@v{version.version}  {version.stage:<10} {short_hash}  "
                f"inputs: {inputs}  {version.path}"
            )
    return 0


def _run_compare(args: argparse.Namespace) -> int:
    from siamgrasp.pipeline.compare import compare, parse_designs
    from siamgrasp.pipeline.run_config import preset

    designs = parse_designs(args.objects, args.optima)
    summary = compare(
        args.root,
        preset(args.preset),
        designs=designs,
        seeds=range(args.seeds),
        workers=args.workers,
    )
    print(json.dumps(summary, sort_keys=True))
    return 0


def _run_viz(args: argparse.Namespace) -> int:
    from siamgrasp.viz import write_recording

    out = args.out or args.root / "run.rrd"
    print(f"viz: wrote {write_recording(args.root, out, spawn=args.spawn, serve=args.serve)}")
    return 0


def _run_report(args: argparse.Namespace) -> int:
    from siamgrasp.viz import write_report

    print(f"report: wrote {write_report(args.root, args.out)}")
    return 0


def _run_main(args: argparse.Namespace) -> int:
    from siamgrasp.pipeline.main_job import main_job
    from siamgrasp.pipeline.run_config import preset

    overrides = {"method": args.method, "world": _world_config(args)}
    if args.schedule:
        overrides["schedule"] = args.schedule
    main_job(args.root, preset(args.preset, **overrides), seed=args.seed, live=args.live)
    return 0


if __name__ == "__main__":
    sys.exit(main())
