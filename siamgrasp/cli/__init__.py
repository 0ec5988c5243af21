"""The `siamgrasp` console command: a thin shell around the stages.

Each command has its own options (the root, the seed, the versions it reads) and, generated
from its config dataclass, one option per config field: `--n_obj 3`, `--world.optimum left`,
`--ssd.train.batch_size 8`. `run` and `compare` start from a preset; every command that builds
a cell starts from a named world (`--world NAME`). One job a file: `parsers.py` builds the
argparse parsers, `handlers.py` holds the commands' bodies, `config_bridge.py` turns the
options into the config dataclasses; this module runs a command line through them.

Every user-facing error is a `SiamgraspError`; it is printed on one line and the command exits
with status 2, leaving no half-written version behind (stages publish atomically).
"""

import argparse
import contextlib
import io
import os
import sys
from collections.abc import Callable, Sequence

from siamgrasp.errors import ConfigError, SiamgraspError


def main(argv: Sequence[str] | None = None) -> int:
    from siamgrasp.cli.parsers import build_parser

    parser = build_parser()
    try:
        args, rest = parser.parse_known_args(argv)
    except SystemExit as done:  # argparse has printed the usage error (2) or help (0)
        return int(done.code or 0)
    from siamgrasp.cli.signals import EXIT_TERMINATED, Terminated, sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            return _run(args, rest)
    except SiamgraspError as error:
        print(f"siamgrasp {args.command}: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader has gone (`versions | head -1`): nothing is lost
        _stdout_to_devnull()
        return 0
    except OSError as error:  # not a directory, read-only, no space, file too large, ...
        # A failed write() names no file (a full disk): the run root is where it was writing.
        root = getattr(args, "root", None)
        where = f": {error.filename}" if error.filename else (f" (in {root})" if root else "")
        print(f"siamgrasp {args.command}: error: {error.strerror or error}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM (signals.py): the same clean-up
        how = "terminated" if isinstance(stop, Terminated) else "interrupted"
        print(
            f"siamgrasp {args.command}: {how}; re-run the same command to resume",
            file=sys.stderr,
        )
        return EXIT_TERMINATED if isinstance(stop, Terminated) else 130


def _run(args: argparse.Namespace, rest: list[str]) -> int:
    """The parsed command: its config resolved from the options left over, then its handler."""
    from siamgrasp.cli import config_bridge
    from siamgrasp.cli.handlers import require_options

    base = config_bridge.config_base(args)
    if base is None and rest:
        raise ConfigError(f"unrecognized arguments: {' '.join(rest)}")
    if getattr(args, "help", False):
        return _print_help(args.subparser, base)
    if base is not None:
        args.config = config_bridge.parse_config(type(base), rest, base=base)
        if args.print_config:  # needs no run directory: it only resolves the options
            config_bridge.print_config(args.config)  # the result: stdout
            return 0
    require_options(args, "root")
    if getattr(args, "check", None):  # refused before the root (and its lock file) exists
        args.check(args)
    # The result (JSON, a listing, a path) is stdout; every log line goes to stderr, so
    # `siamgrasp evaluate ... | python -c 'import json, sys; json.load(sys.stdin)'` works.
    args.result = _printer(sys.stdout)
    with contextlib.redirect_stdout(sys.stderr):
        if getattr(args, "writes", False):
            from siamgrasp.datasets.lock import writer_lock

            with writer_lock(args.root, wait=not args.no_wait, log=_stderr):
                return int(args.handler(args))
        return int(args.handler(args))


def _stdout_to_devnull() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush finds no broken pipe."""
    with contextlib.suppress(OSError, ValueError, io.UnsupportedOperation):  # not a file
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _printer(stream) -> Callable[[str], None]:
    return lambda text: print(text, file=stream, flush=True)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def _print_help(sub: argparse.ArgumentParser, base: object | None) -> int:
    from siamgrasp.cli.config_bridge import config_help

    print(sub.format_help())
    if base is not None:
        print(
            f"options of {type(base).__name__}, one per field (defaults shown are the "
            "dataclass's; --print-config shows the values a command line resolves to):"
        )
        print(config_help(base, sub.prog))
    return 0
