"""The command line's argparse parsers: one builder per command, and the options they share.

A command whose settings are a config dataclass is made with `_config_command`: its fields
become options too (config_bridge.py), over the base config the command names. Its handler (the
command's body) is in handlers.py.
"""

import argparse
from collections.abc import Callable
from pathlib import Path

from siamgrasp import __version__
from siamgrasp.cli import config_bridge as bases
from siamgrasp.cli import handlers
from siamgrasp.preset_names import DEFAULT_PRESET, PRESET_HELP, PRESET_NAMES
from siamgrasp.worlds import DEFAULT_WORLD, WORLDS

Commands = argparse._SubParsersAction  # what `add_subparsers` returns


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
    _add_verify(commands)
    _add_push(commands)
    _add_pull(commands)
    _add_compare(commands)
    _add_viz(commands)
    _add_report(commands)
    _add_run(commands)
    _add_scene(commands)
    return parser


def _config_command(
    commands: Commands, name: str, help: str, base: Callable, handler: Callable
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
    sub.set_defaults(config_base=base, subparser=sub, handler=handler)
    return sub


def _stage_command(
    commands: Commands, name: str, help: str, base: Callable, handler: Callable, **options: bool
) -> argparse.ArgumentParser:
    """A config command writing into --root (`_common`, given `seed` and `redo`), in a named
    world unless `world` is False (it builds no cell), with --device unless `device` is False
    (it runs no network)."""
    sub = _config_command(commands, name, help, base, handler)
    world, device = options.pop("world", True), options.pop("device", True)
    _common(sub, **options)
    if world:
        _world_option(sub)
    if device:
        _device_option(sub)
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


def _read_root(sub: argparse.ArgumentParser) -> None:
    """--root of a command that only reads the run directory (it takes no writer lock)."""
    sub.add_argument("--root", type=Path, required=True, help="run directory")


def _remote_option(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--repo", required=True, help="dataset repo OWNER/NAME (one dataset name)")
    sub.add_argument(
        "--remote",
        type=Path,
        default=None,
        help="a directory standing in for the Hub (DIR/OWNER/NAME/NAME-vNNNN); default: the Hub",
    )


def _preset_option(sub: argparse.ArgumentParser) -> None:
    presets = ", ".join(f"{name} ({what})" for name, what in PRESET_HELP.items())
    sub.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        choices=PRESET_NAMES,
        help=f"the RunConfig the options override: {presets}; default {DEFAULT_PRESET}",
    )


def _add_presample(commands: Commands) -> None:
    help = "make the pre-samples of the optimum (Alg. 1, l. 1)"
    _stage_command(
        commands, "presample", help, bases.presample_base, handlers.run_presample, device=False
    )


def _add_collect(commands: Commands) -> None:
    help = "run scenes of Algorithm 1 and append a trials version"
    sub = _stage_command(commands, "collect", help, bases.collect_base, handlers.run_collect)
    sub.add_argument("--episodes", type=int, help="scenes to collect (required)")
    sub.set_defaults(check=handlers.check_collect)
    _version_option(
        sub, "--input", "trials version to append to, e.g. trials@3 (default: the latest)"
    )
    _version_option(
        sub, "--ssd", "SSD checkpoint proposing candidates, e.g. ssd@2 (default: random poses)"
    )
    sub.add_argument("--fresh", action="store_true", help="start a new history (no base version)")


def _add_score(commands: Commands) -> None:
    help = "train/update the SN and give S and y to the unscored trials"
    sub = _stage_command(commands, "score", help, bases.sn_base, handlers.run_score)
    _version_option(sub, "--input", "trials version to score (default: latest)")
    _norm_option(sub)


def _add_rescore(commands: Commands) -> None:
    sub = commands.add_parser("rescore", help="recompute S and y of every trial (Alg. 1, l. 20)")
    _common(sub, seed=False)
    _version_option(sub, "--input", "trials version to rescore (default: latest)")
    _version_option(sub, "--sn", "SN checkpoint, e.g. sn@2 (default: latest)")
    _norm_option(sub)
    _device_option(sub)
    sub.set_defaults(handler=handlers.run_rescore)


def _add_train_ssd(commands: Commands) -> None:
    help, base = "train the SSD on a trials version (Eq. 1-2)", bases.train_ssd_base
    sub = _stage_command(commands, "train-ssd", help, base, handlers.run_train_ssd, world=False)
    _version_option(sub, "--input", "trials version (default: the latest)")
    _version_option(
        sub, "--continue-from", "SSD checkpoint to continue training, e.g. ssd@1 (default: fresh)"
    )


def _add_evaluate(commands: Commands) -> None:
    help = "the paper's test protocol for an SSD checkpoint"
    sub = _stage_command(commands, "evaluate", help, bases.evaluate_base, handlers.run_evaluate)
    _version_option(sub, "--ssd", "SSD checkpoint (default: the latest)")
    sub.add_argument(
        "--workers", type=int, default=1, help="processes sharing the trials (same results)"
    )


def _add_versions(commands: Commands) -> None:
    help = "list every version in a run directory, flagging an edited record or a file "
    help += "missing or added (`verify` reads every byte)"
    sub = commands.add_parser("versions", help=help)
    _read_root(sub)
    sub.add_argument("--json", action="store_true", help="one JSON object per line")
    sub.set_defaults(handler=handlers.run_versions)


def _add_verify(commands: Commands) -> None:
    help = "check versions against every digest stored with them; exit 2 naming each change"
    sub = commands.add_parser("verify", help=help)
    _read_root(sub)
    sub.add_argument(
        "--version",
        action="append",
        metavar="NAME@N",
        help="a version to check (repeatable; default: every version)",
    )
    sub.add_argument(
        "--bytes-only",
        action="store_true",
        help="check records and files only, not the content hash of the decoded values",
    )
    sub.set_defaults(handler=handlers.run_verify)


def _add_push(commands: Commands) -> None:
    sub = commands.add_parser("push", help="share dataset versions, each as its Hub tag NAME-vNNNN")
    _read_root(sub)
    _remote_option(sub)
    _version_option(sub, "--version", "one version, e.g. trials@8 (default: all)")
    sub.add_argument("--name", default="trials", help="dataset whose versions to push (all)")
    sub.add_argument("--private", action="store_true", help="create the Hub repo private")
    sub.set_defaults(handler=handlers.run_push)


def _add_pull(commands: Commands) -> None:
    sub = commands.add_parser("pull", help="bring one shared revision back as a new version")
    _common(sub, seed=False)
    _remote_option(sub)
    sub.add_argument(
        "--revision", required=True, help="a version's tag (e.g. trials-v0008), or v3.0: the latest"
    )
    sub.set_defaults(handler=handlers.run_pull)


def _add_run(commands: Commands) -> None:
    help = "the main job: Algorithm 1's online loop end to end"
    # A run reuses its stages; --redo rebuilds every one of them as a new version.
    sub = _stage_command(commands, "run", help, bases.preset_base, handlers.run_main, device=False)
    _preset_option(sub)
    sub.add_argument(
        "--live",
        action="store_true",
        help="show the run in a Rerun viewer, refreshed after every scene",
    )


def _add_compare(commands: Commands) -> None:
    help = "proposed vs baseline over objects and seeds"
    sub = _config_command(commands, "compare", help, bases.preset_base, handlers.run_compare)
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


def _add_viz(commands: Commands) -> None:
    sub = commands.add_parser("viz", help="write a Rerun recording of the run's trial history")
    _read_root(sub)
    sub.add_argument("--out", type=Path, default=None, help="the .rrd to write (default R/run.rrd)")
    viewer = sub.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    viewer.add_argument("--serve", action="store_true", help="serve the Rerun web viewer")
    sub.set_defaults(handler=handlers.run_viz)


def _add_report(commands: Commands) -> None:
    sub = commands.add_parser("report", help="figures (Fig. 4-6), Table II and report.md")
    _read_root(sub)
    sub.add_argument("--out", type=Path, default=None, help="folder (default R/report)")
    sub.set_defaults(handler=handlers.run_report)


def _add_scene(commands: Commands) -> None:
    help = "one seeded scene as an MJCF file for MuJoCo's viewer"
    sub = _config_command(commands, "scene", help, bases.scene_base, handlers.run_scene)
    _world_option(sub)
    sub.add_argument("--out", type=Path, help="the .xml to write (required)")
    sub.add_argument("--seed", type=int, default=0, help="the scene's seed (default 0)")
    sub.set_defaults(root=Path("."))  # writes no run root
