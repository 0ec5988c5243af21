"""One writer per run root: a second writer waits or fails at once; OS errors are one line."""

import threading
import time

from siamgrasp.cli import main
from siamgrasp.datasets.lock import writer_lock


def test_second_writer_with_no_wait_fails_in_one_line(tmp_path, capsys) -> None:
    root = tmp_path / "run"
    with writer_lock(root):
        assert main(["rescore", "--root", str(root), "--no-wait"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "another siamgrasp command" in err and "is writing to" in err


def test_second_writer_waits_for_the_first(tmp_path, capsys) -> None:
    root = tmp_path / "run"
    held = threading.Event()

    def first_writer() -> None:
        with writer_lock(root):
            held.set()
            time.sleep(0.5)

    thread = threading.Thread(target=first_writer)
    thread.start()
    held.wait()
    started = time.perf_counter()
    # It waits, then runs: an empty root has no trials to rescore (exit 2, one line).
    assert main(["rescore", "--root", str(root)]) == 2
    assert time.perf_counter() - started >= 0.4
    thread.join()
    err = capsys.readouterr().err
    assert "waiting for another siamgrasp command" in err
    assert "no trials dataset" in err


def test_a_root_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    root = tmp_path / "file"
    root.write_text("not a run")
    assert main(["rescore", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not a directory" in err


def test_the_lock_is_released_when_its_holder_ends(tmp_path) -> None:
    root = tmp_path / "run"
    with writer_lock(root):
        pass
    with writer_lock(root, wait=False):  # free again
        pass
