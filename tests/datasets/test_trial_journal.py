"""TrialJournal: exact round trip, torn tails, corruption, and a real SIGKILL mid-append."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from synthetic_trials import synthetic_trial

from siamgrasp.datasets import TrialJournal, trials_equal
from siamgrasp.errors import DatasetError

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def trial(i: int, shape=(48, 64, 3)):
    """Trial number i, the same in every process (seeded by i)."""
    return synthetic_trial(
        np.random.default_rng(i), scene=i // 4, trial=i % 4, shape=shape, with_sim=i % 3 != 0
    )


def test_records_come_back_exactly(tmp_path: Path) -> None:
    journal = TrialJournal(tmp_path / "new" / "dir" / "collect.journal")
    assert journal.records() == []
    originals = [trial(i) for i in range(6)]
    for record in originals:
        journal.append(record)
    back = journal.records()
    assert len(back) == 6
    assert all(trials_equal(a, b) for a, b in zip(back, originals, strict=True))
    assert back[0].sim is None and back[1].sim == originals[1].sim  # floats exact (no float32)
    assert TrialJournal(journal.path).records()[5].box == originals[5].box


def test_a_torn_last_record_is_ignored_then_truncated(tmp_path: Path) -> None:
    journal = TrialJournal(tmp_path / "j")
    for i in range(3):
        journal.append(trial(i))
    complete = journal.path.stat().st_size
    with journal.path.open("ab") as f:  # what a kill in the middle of a write leaves
        f.write(b'9f86d081884c7d659a2feaa0c55ad015 {"scene_index": 0, "imag')
    assert len(journal.records()) == 3
    journal.append(trial(3))
    assert len(journal.records()) == 4
    assert journal.path.read_bytes().count(b"\n") == 5  # header + 4 records, no torn bytes
    assert journal.path.stat().st_size > complete


def test_corruption_before_the_end_is_an_error(tmp_path: Path) -> None:
    journal = TrialJournal(tmp_path / "j")
    for i in range(3):
        journal.append(trial(i))
    data = bytearray(journal.path.read_bytes())
    second_line = data.index(b"\n") + 1
    data[second_line + 100] ^= 0x01  # one flipped bit in the first record
    journal.path.write_bytes(bytes(data))
    with pytest.raises(DatasetError) as error:
        journal.records()
    assert str(error.value) == f"corrupt record on line 2 of trial journal {journal.path}"


def test_a_foreign_file_is_not_a_journal(tmp_path: Path) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("hello\nworld\n")
    with pytest.raises(DatasetError, match=r"notes\.txt"):
        TrialJournal(path).records()


def test_clear_and_remove(tmp_path: Path) -> None:
    journal = TrialJournal(tmp_path / "j")
    journal.append(trial(0))
    journal.clear()
    assert journal.records() == [] and journal.exists()
    journal.append(trial(1))
    assert len(journal.records()) == 1
    journal.remove()
    assert not journal.exists() and journal.records() == []
    journal.remove()  # removing twice is fine


CHILD = """
import sys
import numpy as np
from synthetic_trials import synthetic_trial
from siamgrasp.datasets import TrialJournal
journal = TrialJournal(sys.argv[1])
for i in range(100000):
    record = synthetic_trial(np.random.default_rng(i), scene=i // 4, trial=i % 4,
                             shape=(300, 300, 3), with_sim=i % 3 != 0)
    journal.append(record)
    print(i, flush=True)
"""


def test_sigkill_in_the_middle_of_appends_loses_no_returned_record(tmp_path: Path) -> None:
    path = tmp_path / "journal" / "collect.journal"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(HERE)])}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    returned = []
    try:
        while len(returned) < 12:  # bounded: the child appends ~12 records in a few seconds
            line = child.stdout.readline()
            assert line, child.stderr.read()
            returned.append(int(line))
    finally:
        child.send_signal(signal.SIGKILL)  # lands anywhere: mid-encode, mid-write, mid-fsync
        child.wait()
    returned += [int(line) for line in child.stdout.read().split()]
    assert child.returncode == -signal.SIGKILL

    records = TrialJournal(path).records()
    keys = [(r.scene_index, r.trial_index) for r in records]
    assert len(keys) == len(set(keys))
    assert len(records) >= len(returned)  # a record may be on disk before append returned
    for i, record in enumerate(records):
        assert trials_equal(record, trial(i, shape=(300, 300, 3))), i  # bit-exact, in order
    assert set(returned) <= set(range(len(records)))

    journal = TrialJournal(path)
    journal.append(trial(len(records), shape=(300, 300, 3)))  # drops any torn tail first
    assert len(journal.records()) == len(records) + 1
