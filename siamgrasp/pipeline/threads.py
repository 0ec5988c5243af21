"""Pinned torch threads: CPU training and inference are bit-reproducible only for a fixed count."""

import contextlib
from collections.abc import Iterator

import torch

STAGE_THREADS = 1  # torch threads inside every stage that trains or scores (same hash anywhere)


@contextlib.contextmanager
def torch_threads(count: int = STAGE_THREADS) -> Iterator[None]:
    """Run a block with `count` torch CPU threads, restoring the previous count afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def pin_process_threads() -> None:
    """At the start of a process that trains or scores (a run, a spawned worker)."""
    torch.set_num_threads(STAGE_THREADS)
