"""SIGTERM handled as SIGINT is: the command stops where it is, cleans up, and says so.

A `kill PID` (SIGTERM, also what a batch system or `timeout` sends) would otherwise end the
process at once: no message, and the staging directory of the version being built left
behind. Here it raises `Terminated`, a KeyboardInterrupt, inside the command, so every
`finally` and staging clean-up runs as for Ctrl-C; the worker processes the command started
get SIGINT, as a terminal's Ctrl-C gives the whole process group.
"""

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Iterator

EXIT_TERMINATED = 128 + signal.SIGTERM  # the shell's status of a process ended by SIGTERM


class Terminated(KeyboardInterrupt):
    """The command received SIGTERM."""


def _raise_terminated(_signum: int, _frame: object) -> None:
    for child in multiprocessing.active_children():
        if child.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child.pid, signal.SIGINT)
    raise Terminated


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises `Terminated` (only in the main thread, where Python
    delivers signals; elsewhere the block runs unchanged)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
