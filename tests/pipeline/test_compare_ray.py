"""`compare --executor ray` on a local Ray cluster: the figures of the local executor, even
when a worker is SIGKILLed mid-run (Ray retries the task; the run resumes)."""

import os
import signal
import threading
import time
from pathlib import Path

from siamgrasp.datasets import RunStore
from siamgrasp.datasets.lock import LOCK_FILE
from siamgrasp.pipeline.compare import compare
from siamgrasp.pipeline.run_config import preset

BASE = preset("tiny", n_env=2)
DESIGNS = [("cylinder", "center")]
SEEDS = [0]  # with both methods: two runs, one of them killed mid-way


def final_hashes(root: Path) -> dict[str, str]:
    return {
        str(lock.parent.relative_to(root)): [
            v.content_hash for v in RunStore(lock.parent).versions()
        ]
        for lock in sorted(root.rglob(LOCK_FILE))
    }


def kill_first_worker(root: Path, stop: threading.Event, killed: list[int]) -> None:
    """SIGKILL the first Ray worker seen holding the lock of a run that is under way."""
    while not stop.is_set() and not killed:
        for lock in root.rglob(LOCK_FILE):
            text = lock.read_text().split()
            started = any((lock.parent / "datasets" / "trials").glob("v*"))
            checkpoints = len(list((lock.parent / "checkpoints" / "ssd").glob("v*")))
            mid_run = started and checkpoints < BASE.n_env  # the run's last SSD is not out
            if len(text) == 2 and int(text[1]) != os.getpid() and mid_run:
                try:
                    os.kill(int(text[1]), signal.SIGKILL)
                except ProcessLookupError:
                    continue  # that run has just finished: try another
                killed.append(int(text[1]))
                return
        time.sleep(0.05)


def test_a_ray_sweep_with_a_killed_worker_gives_the_local_figures(tmp_path: Path) -> None:
    quiet = lambda _line: None  # noqa: E731
    local = compare(tmp_path / "local", BASE, designs=DESIGNS, seeds=SEEDS, log=quiet)
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=kill_first_worker, args=(tmp_path / "ray", stop, killed))
    killer.start()
    try:
        on_ray = compare(
            tmp_path / "ray",
            BASE,
            designs=DESIGNS,
            seeds=SEEDS,
            executor="ray",
            workers=2,
            log=quiet,
        )
    finally:
        stop.set()
        killer.join()
    assert killed, "the test must kill a worker mid-run to mean anything"
    assert on_ray == local
    assert final_hashes(tmp_path / "ray") == final_hashes(tmp_path / "local")
    # A second call finds every run finished (by provenance) and only aggregates.
    again = compare(
        tmp_path / "ray", BASE, designs=DESIGNS, seeds=SEEDS, executor="ray", workers=2, log=quiet
    )
    assert again == local
