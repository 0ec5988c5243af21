"""Command-line options generated from the config dataclasses, with draccus (as LeRobot does).

Every field of a command's config is an option named by its dotted path (`--n_env 10`,
`--ssd.train.batch_size 8`, `--world.optimum left`), its help taken from the field's comment.
The base config the options override is the command's own (a preset for `run` and `compare`),
laid in the named world `--world NAME` (worlds.py) first: draccus then merges the options into
it exactly as into a config file given with `--config_path`.
"""

import argparse
import importlib
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from siamgrasp.errors import ConfigError, SiamgraspError
from siamgrasp.worlds import in_world


def config_base(args: argparse.Namespace) -> object | None:
    """The config the command's options override, in its named world; None for a command
    without a config."""
    base = args.config_base(args) if getattr(args, "config_base", None) else None
    if base is not None and getattr(args, "world", None):  # the world, then the options
        base = in_world(base, args.world)
    return base


def print_config(config: object) -> None:
    """`config` as YAML on stdout (the result of --print-config, usable as --config_path)."""
    import draccus

    draccus.dump(config, sys.stdout)


def parse_config[T](config_class: type[T], args: Sequence[str], *, base: T | None = None) -> T:
    """The config `args` describe over `base` (the class defaults when None).

    Raises ConfigError with one line for an unknown option, a value of the wrong type, or a
    value the config's own checks refuse.
    """
    import draccus  # here, not at the top: building the parser needs none of draccus
    from draccus.utils import DraccusException

    args, config_path = _config_file(args)  # a whole config: it takes the base's place
    with tempfile.TemporaryDirectory() as folder:
        if config_path is None and base is not None:
            config_path = Path(folder) / "base.yaml"
            with config_path.open("w") as stream:
                draccus.dump(base, stream)
        try:
            return draccus.parse(
                config_class, config_path=config_path, args=list(args), exit_on_error=False
            )
        except (DraccusException, argparse.ArgumentError) as error:
            raise ConfigError(_first_cause(error)) from error


def _config_file(args: Sequence[str]) -> tuple[list[str], Path | None]:
    """`args` without `--config_path FILE`, and FILE once it reads as a YAML mapping: checked
    here, as draccus would report a bad file as the repr of its stream."""
    import yaml

    rest, path = list(args), None
    for i, arg in enumerate(rest):
        if arg == "--config_path" and i + 1 < len(rest):
            path, rest = Path(rest[i + 1]), rest[:i] + rest[i + 2 :]
            break
        if arg.startswith("--config_path="):
            path, rest = Path(arg.partition("=")[2]), rest[:i] + rest[i + 1 :]
            break
    if path is None:
        return rest, None
    try:
        loaded = yaml.safe_load(path.read_text())
    except OSError as error:
        raise ConfigError(f"--config_path {path}: {error.strerror or error}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        where = getattr(error, "problem_mark", None)
        line = f" (line {where.line + 1})" if where is not None else ""
        raise ConfigError(f"--config_path {path}: not YAML{line}") from None
    if not isinstance(loaded, dict):
        raise ConfigError(f"--config_path {path}: not a config (a YAML mapping of its fields)")
    return rest, path


def config_help(config: object, prog: str) -> str:
    """The generated options of `config` (a dataclass instance: its values are the defaults)."""
    from draccus.argparsing import ArgumentParser

    return ArgumentParser(config, prog=prog).parser.format_help()


def _first_cause(error: BaseException) -> str:
    """Our own check's message when a config refused its value, else draccus's first line."""
    cause: BaseException | None = error
    while cause is not None:
        if isinstance(cause, SiamgraspError):
            return str(cause)
        cause = cause.__cause__ or cause.__context__
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def default_of(module: str, name: str) -> Callable[[argparse.Namespace], object]:
    """A command's base config: class `name` of `module` at its defaults, imported only when
    the command runs (sim imports MuJoCo, the models torch)."""

    def base(args: argparse.Namespace) -> object:
        return getattr(importlib.import_module(module), name)()

    return base


# The config each command's generated options override.
scene_base = default_of("siamgrasp.sim.scene_file", "SceneFileConfig")
presample_base = default_of("siamgrasp.pipeline.presample", "PresampleOptions")
collect_base = default_of("siamgrasp.pipeline.collect", "CollectOptions")
sn_base = default_of("siamgrasp.models.siamese", "SiameseConfig")
train_ssd_base = default_of("siamgrasp.pipeline.train_ssd", "TrainSSDOptions")
evaluate_base = default_of("siamgrasp.pipeline.evaluate", "EvaluateOptions")


def preset_base(args: argparse.Namespace):
    """`run`'s and `compare`'s base: the preset `--preset` names."""
    from siamgrasp.pipeline.run_config import preset

    return preset(args.preset)
