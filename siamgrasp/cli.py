"""The `siamgrasp` console command: a thin shell around the stages.

Each command has its own options (the root, the seed, the versions it reads) and, generated
from its config dataclass (`cli_config.py`), one option per config field: `--n_obj 3`,
`--world.optimum left`, `--ssd.train.batch_size 8`. `run` and `compare` start from a preset.

Every user-facing error is a `SiamgraspError`; it is printed on one line and the command exits
with status 2, leaving no half-written version behind (stages publish atomically).
"""

import argparse
import contextlib
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from siamgrasp import __version__
from siamgrasp.errors import ConfigError, DatasetError, SiamgraspError
from siamgrasp.worlds import DEFAULT_WORLD, WORLDS, in_world

Handler = Callable[[argparse.Namespace], int]
PRESET_NAMES = ("quick", "medium", "paper", "tiny")  # run_config.PRESETS, without importing sim


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args, rest = parser.parse_known_args(argv)
    except SystemExit as done:  # argparse has printed the usage error (2) or help (0)
        return int(done.code or 0)
    try:
        base = args.config_base(args) if getattr(args, "config_base", None) else None
        if base is not None and getattr(args, "world", None):  # the world, then the options
            base = in_world(base, args.world)
        if base is None and rest:
            raise ConfigError(f"unrecognized arguments: {' '.join(rest)}")
        if getattr(args, "help", False):
            return _print_help(args.subparser, base)
        if base is not None:
            from siamgrasp.cli_config import parse_config

            args.config = parse_config(type(base), rest, base=base)
            if args.print_config:  # needs no run directory: it only resolves the options
                import draccus

                draccus.dump(args.config, sys.stdout)  # the result: stdout
                return 0
        _required(args, "root")
        # The result (JSON, a listing, a path) is stdout; every log line goes to stderr, so
        # `siamgrasp evaluate ... | python -c 'import json, sys; json.load(sys.stdin)'` works.
        args.result = _printer(sys.stdout)
        with contextlib.redirect_stdout(sys.stderr):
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


def _printer(stream) -> Callable[[str], None]:
    return lambda text: print(text, file=stream, flush=True)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def _print_help(sub: argparse.ArgumentParser, base: object | None) -> int:
    print(sub.format_help())
    if base is not None:
        from siamgrasp.cli_config import config_help

        print(
            f"options of {type(base).__name__}, one per field (defaults shown are the "
            "dataclass's; --print-config shows the values a command line resolves to):"
        )
        print(config_help(base, sub.prog))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="siamgrasp",
        description="Online self-supervised grasp learning (SSD + Siamese networks) "
        "on versioned LeRobot datasets.",
    )
    parser.add_argument("--version", action="version", version=f"siamgrasp {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_presample(commands)
    _add_collect(commands)
    _add_score(commands)
    _add_rescore(commands)
    _add_train_ssd(commands)
    _add_evaluate(commands)
    _add_versions(commands)
    _add_push(commands)
    _add_pull(commands)
    _add_compare(commands)
    _add_viz(commands)
    _add_report(commands)
    _add_run(commands)
    _add_scene(commands)
    return parser


def _config_command(
    commands: argparse._SubParsersAction, name: str, help: str, base: Callable
) -> argparse.ArgumentParser:
    """A command whose config fields are options too; `base(args)` is the config they override."""
    sub = commands.add_parser(
        name,
        help=help,
        add_help=False,
        allow_abbrev=False,
        epilog="Every field of the command's config is an option as well: see --help.",
    )
    sub.add_argument("-h", "--help", action="store_true", help="show the options and exit")
    sub.add_argument(
        "--print-config",
        action="store_true",
        help="print the config the options resolve to (YAML, usable as --config_path) and exit",
    )
    sub.set_defaults(config_base=base, subparser=sub)
    return sub


def _world_option(sub: argparse.ArgumentParser) -> None:
    """`--world NAME`: the named cell variant (worlds.py) the --world.* options then override."""
    names = "; ".join(f"{name}: {world.description}" for name, world in WORLDS.items())
    sub.add_argument(
        "--world",
        default=DEFAULT_WORLD,
        metavar="NAME",
        help=f"the named world (default {DEFAULT_WORLD}): {names}",
    )


def _version_option(sub: argparse.ArgumentParser, flag: str, help: str) -> None:
    """An option naming a version the command reads; absent (None), the command's default."""
    sub.add_argument(flag, default=None, metavar="NAME@N", help=help)


def _device_option(sub: argparse.ArgumentParser) -> None:
    sub.add_argument(
        "--device",
        default="auto",
        choices=("auto", "cpu", "cuda"),  # models.device.DEVICES, without importing torch
        help="where the networks run: auto (cuda when available; default), cpu or cuda",
    )


def _norm_option(sub: argparse.ArgumentParser) -> None:
    from siamgrasp.models.grasp_score import NORMS, ScoreConfig

    sub.add_argument(
        "--norm",
        default=ScoreConfig.norm,
        choices=NORMS,
        help=f"Eq. 6's norm, SN distance -> S (default: {ScoreConfig.norm}); the SN is the same",
    )


def _scoring(args: argparse.Namespace):
    from siamgrasp.models.grasp_score import ScoreConfig

    return ScoreConfig(norm=args.norm)


def _device(args: argparse.Namespace) -> str:
    from siamgrasp.models.device import resolve_device

    return resolve_device(args.device)


def _common(sub: argparse.ArgumentParser, *, seed: bool = True, redo: bool = True) -> None:
    # Not required by argparse, so that --help works alone; `main` checks it.
    sub.add_argument("--root", type=Path, help="run directory holding the versions (required)")
    if seed:
        sub.add_argument("--seed", type=int, default=0, help="the stage's seed (default 0)")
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
    sub = _config_command(
        commands, "presample", "make the pre-samples of the optimum (Alg. 1, l. 1)", _presample
    )
    _common(sub)
    _world_option(sub)
    sub.set_defaults(handler=_run_presample)


def _add_collect(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "collect", "run scenes of Algorithm 1 and append a trials version", _collect
    )
    _common(sub)
    _world_option(sub)
    sub.add_argument("--episodes", type=int, help="scenes to collect (required)")
    _version_option(
        sub, "--input", "trials version to append to, e.g. trials@3 (default: the latest)"
    )
    sub.add_argument("--fresh", action="store_true", help="start a new history (no base version)")
    _version_option(
        sub, "--ssd", "SSD checkpoint proposing candidates, e.g. ssd@2 (default: random poses)"
    )
    _device_option(sub)
    sub.set_defaults(handler=_run_collect)


def _add_score(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "score", "train/update the SN and give S and y to the unscored trials", _sn
    )
    _common(sub)
    _world_option(sub)
    _version_option(sub, "--input", "trials version to score (default: latest)")
    _norm_option(sub)
    _device_option(sub)
    sub.set_defaults(handler=_run_score)


def _add_rescore(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("rescore", help="recompute S and y of every trial (Alg. 1, l. 20)")
    _common(sub, seed=False)
    _version_option(sub, "--input", "trials version to rescore (default: latest)")
    _version_option(sub, "--sn", "SN checkpoint, e.g. sn@2 (default: latest)")
    _norm_option(sub)
    _device_option(sub)
    sub.set_defaults(handler=_run_rescore)


def _add_train_ssd(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "train-ssd", "train the SSD on a trials version (Eq. 1-2)", _train_ssd
    )
    _common(sub)
    _version_option(sub, "--input", "trials version (default: the latest)")
    _version_option(
        sub, "--continue-from", "SSD checkpoint to continue training, e.g. ssd@1 (default: fresh)"
    )
    _device_option(sub)
    sub.set_defaults(handler=_run_train_ssd)


def _add_evaluate(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "evaluate", "the paper's test protocol for an SSD checkpoint", _evaluate
    )
    _common(sub)
    _world_option(sub)
    _version_option(sub, "--ssd", "SSD checkpoint (default: the latest)")
    sub.add_argument(
        "--workers", type=int, default=1, help="processes sharing the trials (same results)"
    )
    _device_option(sub)
    sub.set_defaults(handler=_run_evaluate)


def _add_versions(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("versions", help="list every version in a run directory")
    sub.add_argument("--root", type=Path, required=True, help="run directory")
    sub.add_argument("--json", action="store_true", help="one JSON object per line")
    sub.set_defaults(handler=_run_versions)


def _remote_option(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--repo", required=True, help="dataset repo OWNER/NAME (one dataset name)")
    sub.add_argument(
        "--remote",
        type=Path,
        default=None,
        help="a directory standing in for the Hub (DIR/OWNER/NAME/vNNNN); default: the Hub",
    )


def _add_push(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("push", help="share dataset versions, each as its Hub revision vNNNN")
    sub.add_argument("--root", type=Path, required=True, help="run directory")
    _remote_option(sub)
    _version_option(sub, "--version", "one version, e.g. trials@8 (default: all)")
    sub.add_argument("--name", default="trials", help="dataset whose versions to push (all)")
    sub.add_argument("--private", action="store_true", help="create the Hub repo private")
    sub.set_defaults(handler=_run_push)


def _add_pull(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("pull", help="bring one shared revision back as a new version")
    _common(sub, seed=False)
    _remote_option(sub)
    sub.add_argument("--revision", required=True, help="the revision, vNNNN")
    sub.set_defaults(handler=_run_pull)


def _remote(args: argparse.Namespace):
    from siamgrasp.datasets.remotes import DirectoryRemote, HubRemote

    return DirectoryRemote(args.remote) if args.remote is not None else HubRemote()


def _run_push(args: argparse.Namespace) -> int:
    from siamgrasp.pipeline.share import push

    store = _existing_store(args)
    if args.version:
        versions = [store.resolve(args.version)]
    else:
        versions = store.versions(args.name, kind="dataset")
        if not versions:
            raise DatasetError(f"no {args.name} dataset in {args.root}")
    for revision in push(store, args.repo, versions, _remote(args), private=args.private):
        args.result(f"{args.repo}@{revision}")
    return 0


def _run_pull(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.share import pull

    version = pull(RunStore(args.root), args.repo, args.revision, _remote(args), redo=args.redo)
    args.result(version.ref)
    return 0


def _add_run(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "run", "the main job: Algorithm 1's online loop end to end", _preset
    )
    _common(sub, redo=False)  # a run reuses its stages; rebuild one with that stage's --redo
    _preset_option(sub)
    _world_option(sub)
    sub.add_argument(
        "--live",
        action="store_true",
        help="show the run in a Rerun viewer, refreshed after every scene",
    )
    sub.set_defaults(handler=_run_main)


def _add_compare(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "compare", "proposed vs baseline over objects and seeds", _preset
    )
    sub.add_argument("--root", type=Path, help="folder for the runs and figures (required)")
    _preset_option(sub)
    _world_option(sub)
    sub.add_argument("--objects", default="cylinder", help="comma list, e.g. cylinder,pen")
    sub.add_argument("--optima", default="center", help="cylinder designs, e.g. center,left,right")
    sub.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per method (default 5)")
    sub.add_argument(
        "--workers", type=int, default=1, help="runs at once, one process and core each"
    )
    sub.add_argument(
        "--executor",
        default="local",
        choices=("local", "ray"),  # pipeline.executors.EXECUTORS, without importing it
        help="local: worker processes here (default); ray: one Ray task per run",
    )
    sub.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster to join (default: start a local one of --workers CPUs)",
    )
    sub.set_defaults(handler=_run_compare)


def _preset_option(sub: argparse.ArgumentParser) -> None:
    sub.add_argument(
        "--preset",
        default="quick",
        choices=PRESET_NAMES,
        help="the RunConfig the options override: quick (a few minutes on 2 cores), medium "
        "(the smallest loop that measures the method, ~10 minutes), paper (Algorithm 1's "
        "parameters) or tiny (a smoke test); default quick",
    )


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


def _add_scene(commands: argparse._SubParsersAction) -> None:
    sub = _config_command(
        commands, "scene", "one seeded scene as an MJCF file for MuJoCo's viewer", _scene
    )
    _world_option(sub)
    sub.add_argument("--out", type=Path, help="the .xml to write (required)")
    sub.add_argument("--seed", type=int, default=0, help="the scene's seed (default 0)")
    sub.set_defaults(handler=_run_scene, root=Path("."))  # writes no run root


# The config each command's generated options override (imported late: sim imports mujoco).
def _scene(args: argparse.Namespace):
    from siamgrasp.sim.scene_file import SceneFileConfig

    return SceneFileConfig()


def _run_scene(args: argparse.Namespace) -> int:
    from siamgrasp.sim.scene_file import write_scene_file

    _required(args, "out")
    written = write_scene_file(args.out, args.config, args.seed)
    args.result(str(written))
    return 0


def _presample(args: argparse.Namespace):
    from siamgrasp.pipeline.presample import PresampleOptions

    return PresampleOptions()


def _collect(args: argparse.Namespace):
    from siamgrasp.pipeline.collect import CollectOptions

    return CollectOptions()


def _sn(args: argparse.Namespace):
    from siamgrasp.models.siamese import SiameseConfig

    return SiameseConfig()


def _train_ssd(args: argparse.Namespace):
    from siamgrasp.pipeline.train_ssd import TrainSSDOptions

    return TrainSSDOptions()


def _evaluate(args: argparse.Namespace):
    from siamgrasp.pipeline.evaluate import EvaluateOptions

    return EvaluateOptions()


def _preset(args: argparse.Namespace):
    from siamgrasp.pipeline.run_config import preset

    return preset(args.preset)


def _required(args: argparse.Namespace, *names: str) -> None:
    missing = [f"--{n.replace('_', '-')}" for n in names if getattr(args, n) is None]
    if missing:
        raise ConfigError(f"the following arguments are required: {', '.join(missing)}")


def _run_presample(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.presample import PresampleConfig, presample
    from siamgrasp.pipeline.stage import settings_of

    config = settings_of(PresampleConfig, args.config)
    world = args.config.world
    presample(RunStore(args.root), seed=args.seed, config=config, world=world, redo=args.redo)
    return 0


def _run_collect(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.collect import TRIALS, CollectConfig, collect, rerun_of
    from siamgrasp.pipeline.stage import settings_of

    _required(args, "episodes")
    store = RunStore(args.root)
    ssd = store.resolve(args.ssd, kind="checkpoint") if args.ssd else None
    call = {"episodes": args.episodes, "seed": args.seed, "ssd": ssd, "device": _device(args)}
    call["config"] = settings_of(CollectConfig, args.config)
    call |= {"world": args.config.world, "policy": args.config.policy}
    if args.fresh:
        base = None
    elif args.input:
        base = store.resolve(args.input)
    else:  # appends to the latest version, unless that is this very command's output
        base = store.latest(TRIALS)
        if rerun_of(base, **call):
            if not args.redo:
                print(f"collect: {base.ref} is this command's output already; nothing to do")
                return 0
            base = store.input_of(base, TRIALS)  # --redo rebuilds that output from its base
    collect(store, base=base, redo=args.redo, **call)
    return 0


def _run_score(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.score import score

    store = RunStore(args.root)
    trials = store.resolve(args.input) if args.input else None
    score(
        store,
        seed=args.seed,
        config=args.config,
        scoring=_scoring(args),
        trials=trials,
        redo=args.redo,
        device=_device(args),
    )
    return 0


def _run_rescore(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.score import rescore

    store = RunStore(args.root)
    trials = store.resolve(args.input) if args.input else None
    sn = store.resolve(args.sn, kind="checkpoint") if args.sn else None
    rescore(
        store, trials=trials, sn=sn, scoring=_scoring(args), redo=args.redo, device=_device(args)
    )
    return 0


def _run_train_ssd(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.stage import settings_of
    from siamgrasp.pipeline.train_ssd import TrainSSDConfig, train_ssd

    store = RunStore(args.root)
    trials = store.resolve(args.input) if args.input else None
    previous = store.resolve(args.continue_from, kind="checkpoint") if args.continue_from else None
    train_ssd(
        store,
        seed=args.seed,
        config=settings_of(TrainSSDConfig, args.config),
        method=args.config.method,
        ssd=args.config.ssd,
        trials=trials,
        previous=previous,
        redo=args.redo,
        device=_device(args),
    )
    return 0


def _run_evaluate(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.evaluate import EvaluateConfig, append_metrics, eval_event, evaluate
    from siamgrasp.pipeline.score import require_latest
    from siamgrasp.pipeline.stage import settings_of
    from siamgrasp.pipeline.train_ssd import SSD

    store = RunStore(args.root)
    ssd = (
        store.resolve(args.ssd, kind="checkpoint")
        if args.ssd
        else require_latest(store, SSD, "train-ssd", kind="checkpoint")
    )
    result, figures = evaluate(
        store,
        ssd=ssd,
        seed=args.seed,
        config=settings_of(EvaluateConfig, args.config),
        world=args.config.world,
        policy=args.config.policy,
        redo=args.redo,
        device=_device(args),
        workers=args.workers,
    )
    if not result.reused:
        append_metrics(
            store, eval_event(ssd, result.version, args.seed, args.config.world, figures)
        )
    args.result(json.dumps(figures, sort_keys=True))
    return 0


def _existing_store(args: argparse.Namespace):
    """The RunStore of `--root` for a command that only reads it (it must exist)."""
    from siamgrasp.datasets import RunStore

    if not args.root.is_dir():
        raise DatasetError(f"no run directory at {args.root}")
    return RunStore(args.root)


def _run_versions(args: argparse.Namespace) -> int:
    for version in _existing_store(args).versions():
        if args.json:
            args.result(json.dumps(version.to_json(), sort_keys=True))
        else:
            inputs = ", ".join(f"{i['name']}@v{i['version']}" for i in version.inputs) or "-"
            short_hash = version.content_hash.removeprefix("sha256:")[:12]
            args.result(
                f"{version.name}@v{version.version}  {version.stage:<10} {short_hash}  "
                f"inputs: {inputs}  {version.path}"
            )
    return 0


def _run_compare(args: argparse.Namespace) -> int:
    from siamgrasp.pipeline.compare import compare, parse_designs

    _required(args, "root")
    base = _preset(args)
    if (args.config.method, args.config.world.object, args.config.world.optimum) != (
        base.method,
        base.world.object,
        base.world.optimum,
    ):
        raise ConfigError("compare sets method and world per run: use --objects and --optima")
    summary = compare(
        args.root,
        args.config,
        designs=parse_designs(args.objects, args.optima),
        seeds=range(args.seeds),
        workers=args.workers,
        executor=args.executor,
        ray_address=args.ray_address,
    )
    args.result(json.dumps(summary, sort_keys=True))
    return 0


def _run_viz(args: argparse.Namespace) -> int:
    from siamgrasp.viz import write_recording

    out = args.out or args.root / "run.rrd"
    args.result(str(write_recording(args.root, out, spawn=args.spawn, serve=args.serve)))
    return 0


def _run_report(args: argparse.Namespace) -> int:
    from siamgrasp.viz import write_report

    args.result(str(write_report(args.root, args.out)))
    return 0


def _run_main(args: argparse.Namespace) -> int:
    from siamgrasp.datasets.metrics import EVAL_EVENT, events_of
    from siamgrasp.pipeline.main_job import main_job

    state = main_job(args.root, args.config, seed=args.seed, live=args.live)
    evals = events_of(state.events, EVAL_EVENT)
    if evals:  # the result: the final evaluation's figures, as `evaluate` prints them
        args.result(json.dumps(evals[-1], sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
