"""Child processes for fault injection, and the faults they suffer.

Children fork from multiprocessing's forkserver, a clean process started once with the package
preloaded: a kill -9 then costs a fork rather than an interpreter start, and no thread of the
test process (pytest-xdist's) is copied into a child. A child's exit code is what the
parent checks: 0, a command's status, or minus the signal that ended it.
"""

import json
import multiprocessing
import os
import signal
from pathlib import Path

from siamgrasp.datasets import RunStore
from siamgrasp.datasets.journal import TrialJournal

CONTEXT = multiprocessing.get_context("forkserver")
CONTEXT.set_forkserver_preload(
    ["siamgrasp.cli", "siamgrasp.pipeline.run", "siamgrasp.viz", "fault_children"]
)
TIMEOUT_S = 300  # a child that hangs fails its test instead of the suite
KILLED = -signal.SIGKILL


def in_child(target, *args) -> int:
    """`target(*args)` in a forked child; its exit code."""
    child = CONTEXT.Process(target=target, args=args)
    child.start()
    child.join(TIMEOUT_S)
    if child.exitcode is None:
        child.kill()
        child.join()
        raise AssertionError(f"{target.__name__}{args} did not end within {TIMEOUT_S} s")
    return child.exitcode


def cli(*argv: str | Path) -> None:
    """`siamgrasp ARGV` in this (child) process; its status is the child's exit code."""
    from siamgrasp.cli import main

    raise SystemExit(main([str(a) for a in argv]))


def run_loop(root: Path, config, seed: int, redo: bool = False) -> None:
    """Algorithm 1 on `root`; the order its versions were published in goes to order.json
    beside it (the kill points of the matrix are named by it)."""
    from siamgrasp.pipeline.run import run

    published: list[str] = []
    original = RunStore.publish

    def publish(self, tmp, kind, name, provenance):
        info = original(self, tmp, kind, name, provenance)
        published.append(f"{provenance['stage']}:{info.ref}")
        return info

    RunStore.publish = publish
    run(root, config, seed=seed, log=lambda _line: None, redo=redo)
    (Path(root).parent / f"{Path(root).name}.order.json").write_text(json.dumps(published))


def run_killed_at(root: Path, config, seed: int, point: tuple[str, int]) -> None:
    """Algorithm 1 on `root`, killed -9 at `point`: ("before", k) / ("after", k) the
    publish of the root's k-th version, ("trial", k) the k-th trial this child journals."""
    from siamgrasp.pipeline.run import run

    where, k = point
    if where == "trial":
        _kill_on_call(TrialJournal, "append", k, after=True)
    else:
        done = len(RunStore(root).versions())
        _kill_on_call(RunStore, "publish", k - done, after=where == "after")
    run(root, config, seed=seed, log=lambda _line: None)


def _kill_on_call(owner: type, method: str, k: int, *, after: bool) -> None:
    """Patch `owner.method` so that its k-th call in this process kills it (SIGKILL)."""
    original = getattr(owner, method)
    calls = [0]

    def patched(*args, **kwargs):
        calls[0] += 1
        if calls[0] == k and not after:
            os.kill(os.getpid(), signal.SIGKILL)
        result = original(*args, **kwargs)
        if calls[0] == k and after:
            os.kill(os.getpid(), signal.SIGKILL)
        return result

    setattr(owner, method, patched)
