"""Command-line options generated from the config dataclasses, with draccus (as LeRobot does).

Every field of a command's config is an option named by its dotted path (`--n_env 10`,
`--ssd.train.batch_size 8`, `--world.optimum left`), its help taken from the field's comment. A
preset is the base the options override: draccus merges the options into it exactly as into
a config file given with `--config_path`.
"""

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path

import draccus
from draccus.argparsing import ArgumentParser
from draccus.utils import DraccusException

from siamgrasp.errors import ConfigError, SiamgraspError


def parse_config[T](config_class: type[T], args: Sequence[str], *, base: T | None = None) -> T:
    """The config `args` describe over `base` (the class defaults when None).

    Raises ConfigError with one line for an unknown option, a value of the wrong type, or a
    value the config's own checks refuse.
    """
    with tempfile.TemporaryDirectory() as folder:
        config_path = None
        if base is not None:
            config_path = Path(folder) / "base.yaml"
            with config_path.open("w") as stream:
                draccus.dump(base, stream)
        try:
            return draccus.parse(
                config_class, config_path=config_path, args=list(args), exit_on_error=False
            )
        except (DraccusException, argparse.ArgumentError) as error:
            raise ConfigError(_first_cause(error)) from error


def config_help(config: object, prog: str) -> str:
    """The generated options of `config` (a dataclass instance: its values are the defaults)."""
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
