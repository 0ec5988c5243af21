"""Stages driven by hand, as a script of commands: a script run again makes nothing new,
wherever its earlier outputs stand in the history; two writers of one command end with one
version; SIGTERM stops a command as Ctrl-C does. Exact versions, rows and hashes afterwards.
"""

import signal
import subprocess
import sys
import time
from pathlib import Path

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, TrialJournal, read_trial_table

PRESAMPLE = ["presample", "--seed", "0", "--n_presamples", "6"]
TINY_SCENES = ["--episodes", "1", "--n_obj", "2", "--max_attempts", "4"]
SN = ["--input_size", "32", "--pretrain_steps", "5", "--train_steps", "3", "--batch_pairs", "8"]
SCORE = ["score", "--seed", "0", *SN]


def cli(root: Path, *args: str) -> int:
    return main([*args, "--root", str(root)])


def collect(seed: int) -> list[str]:
    return ["collect", "--seed", str(seed), *TINY_SCENES]


def history(root: Path) -> list[tuple[str, str, str]]:
    """(ref, stage, content hash) of every version."""
    return [(v.ref, v.stage, v.content_hash) for v in RunStore(root).versions()]


def rows(root: Path) -> int:
    return len(read_trial_table(RunStore(root).latest("trials").path)["index"])


def run_script(root: Path, script: list[list[str]]) -> None:
    for command in script:
        assert cli(root, *command) == 0, command


def test_a_script_of_stages_run_again_makes_nothing_new(tmp_path: Path, capsys) -> None:
    """`presample; collect --seed 0; score`: the second time collect finds its output under
    score's, and score its own (the SN is not trained again on the same trials)."""
    root = tmp_path / "run"
    script = [PRESAMPLE, collect(0), SCORE]
    run_script(root, script)
    first, first_rows = history(root), rows(root)
    assert [ref for ref, _, _ in first] == ["presamples@v1", "sn@v1", "trials@v1", "trials@v2"]
    capsys.readouterr()
    run_script(root, script)
    assert history(root) == first and rows(root) == first_rows
    err = capsys.readouterr().err
    assert "collect: trials@v1 is this command's output already; nothing to do" in err
    assert "already made sn@v1; reusing it" in err and "already made trials@v2" in err


def test_a_longer_script_scores_new_trials_then_reruns_to_nothing_new(tmp_path: Path) -> None:
    """Two collects with a score after each, then a rescore: the second score has new trials
    to score (a new SN), and the whole script again adds no version and no row."""
    root = tmp_path / "run"
    script = [PRESAMPLE, collect(0), SCORE, collect(1), SCORE, ["rescore"]]
    run_script(root, script)
    first = history(root)
    assert [(ref, stage) for ref, stage, _ in first] == [
        ("presamples@v1", "presample"),
        ("sn@v1", "score-sn"),
        ("sn@v2", "score-sn"),
        ("trials@v1", "collect"),
        ("trials@v2", "score"),
        ("trials@v3", "collect"),
        ("trials@v4", "score"),
        ("trials@v5", "rescore"),
    ]
    store = RunStore(root)
    assert [i["name"] for i in store.get("sn", 2, "checkpoint").inputs] == [
        "presamples",
        "trials",
        "sn",
    ]
    first_rows = rows(root)
    assert first_rows == len(read_trial_table(store.get("trials", 3).path)["index"])
    run_script(root, script)
    assert history(root) == first and rows(root) == first_rows


def _wait_for(condition, child: subprocess.Popen, what: str) -> None:
    for _ in range(1200):  # bounded: at most ~120 s
        if condition():
            return
        assert child.poll() is None, child.stderr.read().decode()
        time.sleep(0.1)
    raise AssertionError(f"the child never {what}")


def _child(root: Path, *args: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "siamgrasp.cli", *args, "--root", str(root)]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def test_two_writers_of_one_score_end_with_one_version(tmp_path: Path, capsys) -> None:
    """The second waits for the first, then finds the latest trials are its own output."""
    root = tmp_path / "run"
    run_script(root, [PRESAMPLE, collect(0)])
    child = _child(root, *SCORE)
    holds = f"pid {child.pid}"
    _wait_for(lambda: (root / ".writer.lock").read_text().strip() == holds, child, "locked")
    capsys.readouterr()
    assert cli(root, *SCORE) == 0
    assert child.wait() == 0
    err = capsys.readouterr().err
    assert f"waiting for another siamgrasp command ({holds})" in err
    assert "already made trials@v2; reusing it" in err
    assert [ref for ref, _, _ in history(root)] == [
        "presamples@v1",
        "sn@v1",
        "trials@v1",
        "trials@v2",
    ]


def test_sigterm_stops_a_command_as_ctrl_c_does(tmp_path: Path, capsys) -> None:
    """One line, status 143, the staging directory removed, the journal kept: the same
    command again ends with the hash of an uninterrupted one."""
    args = ["collect", "--seed", "8", "--episodes", "3", "--n_obj", "3", "--max_attempts", "15"]
    root, clean = tmp_path / "stopped", tmp_path / "clean"
    child = _child(root, *args)

    def journaled() -> bool:
        journals = list((root / "journal").glob("*")) if (root / "journal").exists() else []
        return bool(journals) and len(TrialJournal(journals[0]).records()) >= 2

    _wait_for(journaled, child, "journaled two trials")
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=60) == 128 + signal.SIGTERM
    err = child.stderr.read().decode().strip().splitlines()
    assert err[-1] == "siamgrasp collect: terminated; re-run the same command to resume"
    assert "Traceback" not in "\n".join(err)
    assert not any((root / ".staging").iterdir())
    assert RunStore(root).latest("trials") is None
    assert cli(root, *args) == 0 and cli(clean, *args) == 0
    assert history(root)[-1][2] == history(clean)[-1][2]


def test_sigterm_outside_a_command_keeps_its_handler(tmp_path: Path) -> None:
    """The handler is installed only while a command runs."""
    before = signal.getsignal(signal.SIGTERM)
    assert cli(tmp_path / "run", *PRESAMPLE) == 0
    assert signal.getsignal(signal.SIGTERM) == before
