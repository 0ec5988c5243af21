"""One writer per run root: an OS file lock (`fcntl.flock`) on `R/.writer.lock`.

Every command that publishes holds it for its whole run, so a second writer resolves "the
latest version" only once the first has published, and identical commands end with one
version (the second finds the first's by its provenance key). Readers take no lock: versions
are immutable and appear by one atomic rename. The OS drops the lock when its holder dies,
so a killed command never leaves the root locked.
"""

import contextlib
import fcntl
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from siamgrasp.errors import DatasetError

LOCK_FILE = ".writer.lock"


@contextlib.contextmanager
def writer_lock(
    root: Path, *, wait: bool = True, log: Callable[[str], None] = print
) -> Iterator[None]:
    """Hold the run root's writer lock; wait for it (saying so) or, with wait=False, raise."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DatasetError(f"run root {root} is not a directory")
    root.mkdir(parents=True, exist_ok=True)
    path = root / LOCK_FILE
    with open(path, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(path)
            if not wait:
                raise DatasetError(
                    f"another siamgrasp command ({holder}) is writing to {root}; "
                    "wait for it or run without --no-wait"
                ) from None
            log(f"waiting for another siamgrasp command ({holder}) writing to {root} ...")
            fcntl.flock(handle, fcntl.LOCK_EX)
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}\n")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _holder(path: Path) -> str:
    try:
        return path.read_text().strip() or "pid unknown"
    except OSError:
        return "pid unknown"
