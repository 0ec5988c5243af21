"""Pinned torch threads: CPU training and inference are bit-reproducible only for a fixed count."""

import contextlib
from collections.abc import Iterator

import torch

from siamgrasp.models.device import resolve_device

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


def pin_process_threads(device: str = "cpu") -> None:
    """At the start of a process that trains or scores (a run, a spawned worker): its torch
    threads and, on a CUDA device, torch's deterministic algorithms, which a spawned process
    does not inherit from the one that set them (`resolve_device`)."""
    torch.set_num_threads(STAGE_THREADS)
    if device == "cuda":
        resolve_device(device)
