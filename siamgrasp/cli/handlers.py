"""The commands' bodies: each reads its parsed options (and `args.config`, the config its
options resolve to) and calls its stage. Each prints its result with `args.result` (stdout);
log lines go to stderr. The heavy packages are imported inside each handler, so that the
parser and `--help` load neither MuJoCo nor torch.
"""

import argparse
import json

from siamgrasp.cli.config_bridge import preset_base
from siamgrasp.errors import ConfigError, DatasetError


def _scoring(args: argparse.Namespace):
    from siamgrasp.models.grasp_score import ScoreConfig

    return ScoreConfig(norm=args.norm)


def _device(args: argparse.Namespace) -> str:
    from siamgrasp.models.device import resolve_device

    return resolve_device(args.device)


def _remote(args: argparse.Namespace):
    from siamgrasp.datasets.remotes import DirectoryRemote, HubRemote

    return DirectoryRemote(args.remote) if args.remote is not None else HubRemote()


def _existing_store(args: argparse.Namespace):
    """The RunStore of `--root` for a command that only reads it (it must exist)."""
    from siamgrasp.datasets import RunStore

    if not args.root.is_dir():
        raise DatasetError(f"no run directory at {args.root}")
    return RunStore(args.root)


def require_options(args: argparse.Namespace, *names: str) -> None:
    missing = [f"--{n.replace('_', '-')}" for n in names if getattr(args, n) is None]
    if missing:
        raise ConfigError(f"the following arguments are required: {', '.join(missing)}")


def run_push(args: argparse.Namespace) -> int:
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


def run_pull(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.share import pull

    version = pull(RunStore(args.root), args.repo, args.revision, _remote(args), redo=args.redo)
    args.result(version.ref)
    return 0


def run_scene(args: argparse.Namespace) -> int:
    from siamgrasp.sim.scene_file import write_scene_file

    require_options(args, "out")
    written = write_scene_file(args.out, args.config, args.seed)
    args.result(str(written))
    return 0


def run_presample(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.presample import PresampleConfig, presample
    from siamgrasp.pipeline.stage import settings_of

    config = settings_of(PresampleConfig, args.config)
    world = args.config.world
    presample(RunStore(args.root), seed=args.seed, config=config, world=world, redo=args.redo)
    return 0


def check_collect(args: argparse.Namespace) -> None:
    """collect's options that are wrong whatever the run directory holds."""
    from siamgrasp.config_checks import positive

    require_options(args, "episodes")
    positive("collect", "episodes", args.episodes)


def run_collect(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.collect import TRIALS, CollectConfig, collect, earlier_collect
    from siamgrasp.pipeline.stage import settings_of

    store = RunStore(args.root)
    ssd = _named(store, args.ssd, kind="checkpoint")
    call = {"episodes": args.episodes, "seed": args.seed, "ssd": ssd, "device": _device(args)}
    call["config"] = settings_of(CollectConfig, args.config)
    call |= {"world": args.config.world, "policy": args.config.policy}
    if args.fresh:
        base = None
    elif args.input:
        base = store.resolve(args.input)
    else:  # appends to the latest version, unless that holds this very command's output
        base = store.latest(TRIALS)
        earlier = earlier_collect(store, base, **call)
        if earlier is not None:
            if not args.redo:
                print(f"collect: {earlier.ref} is this command's output already; nothing to do")
                return 0
            base = store.input_of(earlier, TRIALS)  # --redo rebuilds it from its own base
    collect(store, base=base, redo=args.redo, **call)
    return 0


def run_score(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.score import score

    store = RunStore(args.root)
    trials = _named(store, args.input)
    score(store, config=args.config, scoring=_scoring(args), trials=trials, **_stage_call(args))
    return 0


def run_rescore(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.score import rescore

    store = RunStore(args.root)
    trials, sn = _named(store, args.input), _named(store, args.sn, kind="checkpoint")
    rescore(
        store, trials=trials, sn=sn, scoring=_scoring(args), redo=args.redo, device=_device(args)
    )
    return 0


def run_train_ssd(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.stage import settings_of
    from siamgrasp.pipeline.train_ssd import TrainSSDConfig, train_ssd

    store = RunStore(args.root)
    config, method, ssd = (
        settings_of(TrainSSDConfig, args.config),
        args.config.method,
        args.config.ssd,
    )
    inputs = {
        "trials": _named(store, args.input),
        "previous": _named(store, args.continue_from, kind="checkpoint"),
    }
    train_ssd(store, config=config, method=method, ssd=ssd, **inputs, **_stage_call(args))
    return 0


def _named(store, ref: str | None, kind: str = "dataset"):
    """The version `ref` (NAME@N) names in `store`; None when the option was not given."""
    if not ref:
        return None
    try:
        return store.resolve(ref, kind)
    except DatasetError:
        other = "checkpoint" if kind == "dataset" else "dataset"
        try:
            found = store.resolve(ref, other)
        except DatasetError:
            found = None
        if found is None:
            raise
        raise DatasetError(
            f"{ref} names a {found.name} version (a {other}), where a {kind} is expected"
        ) from None


def _stage_call(args: argparse.Namespace) -> dict:
    """The arguments every stage command passes its stage: seed, --redo, the device."""
    return {"seed": args.seed, "redo": args.redo, "device": _device(args)}


def run_evaluate(args: argparse.Namespace) -> int:
    from siamgrasp.datasets import RunStore
    from siamgrasp.pipeline.evaluate import (
        EvaluateConfig,
        append_metrics,
        evaluate,
        standalone_event,
    )
    from siamgrasp.pipeline.score import require_latest
    from siamgrasp.pipeline.stage import settings_of
    from siamgrasp.pipeline.train_ssd import SSD

    store = RunStore(args.root)
    ssd = _named(store, args.ssd, kind="checkpoint") or require_latest(
        store, SSD, "train-ssd", kind="checkpoint"
    )
    config, world = settings_of(EvaluateConfig, args.config), args.config.world
    call = {"policy": args.config.policy, "workers": args.workers} | _stage_call(args)
    result, figures = evaluate(store, ssd=ssd, config=config, world=world, **call)
    if not result.reused:
        append_metrics(
            store, standalone_event(ssd, result.version, args.seed, args.config.world, figures)
        )
    args.result(json.dumps(figures, sort_keys=True))
    return 0


def run_versions(args: argparse.Namespace) -> int:
    from siamgrasp.datasets.listing import listed_versions

    _existing_store(args)
    for row in listed_versions(args.root):
        args.result(json.dumps(row, sort_keys=True) if args.json else _version_line(row))
    return 0


def _version_line(row: dict) -> str:
    ref = f"{row['name']}@v{row['version']}"
    if "content_hash" not in row:  # its record is unreadable
        return f"{ref}  {row['kind']}  changed: {', '.join(row['problems'])}  {row['path']}"
    inputs = ", ".join(f"{i['name']}@v{i['version']}" for i in row["inputs"]) or "-"
    short_hash = row["content_hash"].removeprefix("sha256:")[:12]
    rows = f"{row['rows']} rows  " if row["rows"] is not None else ""
    changed = f"CHANGED: {', '.join(row['problems'])}  " if row["problems"] else ""
    return f"{ref}  {row['stage']:<10} {short_hash}  {rows}inputs: {inputs}  {changed}{row['path']}"


def run_verify(args: argparse.Namespace) -> int:
    import sys

    from siamgrasp.datasets.verify import check_versions, select, stored_versions

    _existing_store(args)
    chosen = select(stored_versions(args.root), args.version or [], args.root)
    changed = 0
    for checked in check_versions(chosen, values=not args.bytes_only):
        if checked.ok:
            args.result(checked.line())
        else:
            print(f"siamgrasp verify: error: {checked.line()}", file=sys.stderr)
            changed += 1
    if not chosen:
        print(f"verify: no versions in {args.root}")
    return 2 if changed else 0


def run_compare(args: argparse.Namespace) -> int:
    from siamgrasp.pipeline.compare import compare, parse_designs

    require_options(args, "root")
    base = preset_base(args)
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


def run_viz(args: argparse.Namespace) -> int:
    from siamgrasp.viz import write_recording

    out = args.out or args.root / "run.rrd"
    args.result(str(write_recording(args.root, out, spawn=args.spawn, serve=args.serve)))
    return 0


def run_report(args: argparse.Namespace) -> int:
    from siamgrasp.viz import write_report

    args.result(str(write_report(args.root, args.out)))
    return 0


def run_main(args: argparse.Namespace) -> int:
    from siamgrasp.datasets.metrics import EVAL_EVENT, events_of
    from siamgrasp.pipeline.main_job import main_job

    state = main_job(args.root, args.config, seed=args.seed, live=args.live, redo=args.redo)
    evals = events_of(state.events, EVAL_EVENT)
    if evals:  # the result: the final evaluation's figures, as `evaluate` prints them
        args.result(json.dumps(evals[-1], sort_keys=True))
    return 0
