"""A full disk, a read-only root and every file type of a version tampered with, through the
real CLI: one line and exit 2 each, nothing published or left half-written, and (the disk
freed) the re-run ends with the hash of a clean run: no trial lost.

The full disk and the read-only root are tmpfs mounts, made where this process may mount
(root, or CAP_SYS_ADMIN); elsewhere those tests are skipped and say why.
"""

import contextlib
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore

PRESAMPLE = ["presample", "--seed", "0", "--n_presamples", "6"]
COLLECT = ["collect", "--seed", "0", "--episodes", "2", "--n_obj", "2", "--max_attempts", "4"]
SN = ["--seed", "0", "--input_size", "32", "--pretrain_steps", "5", "--train_steps", "3"]
SCORE = ["score", *SN, "--batch_pairs", "8"]
TRAIN_SSD = ["train-ssd", "--iterations", "1", "--ssd.train.batch_size", "4"]
EVALUATE_SSD1 = ["evaluate", "--ssd", "ssd@1", "--trials_per_setup", "1", "--max_objects", "1"]


def cli(root: Path, *args: str) -> int:
    return main([*args, "--root", str(root)])


def refs(root: Path) -> list[str]:
    return [f"{v.ref}:{v.content_hash}" for v in RunStore(root).versions()]


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "Traceback" not in "\n".join(err)
    return err[-1]


@contextlib.contextmanager
def tmpfs(path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of `size` mounted at `path` for the block; skips the test where mounting is
    not allowed."""
    path.mkdir()
    mounted = _mount(["-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)])
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.strip() or 'not allowed'})")
    try:
        yield path
    finally:
        _mount(["-o", "remount,rw", str(path)])
        subprocess.run(["umount", "-l", str(path)], check=False)


def _mount(args: list[str]) -> subprocess.CompletedProcess:
    if shutil.which("mount") is None:
        return subprocess.CompletedProcess(args, 1, "", "no mount command")
    return subprocess.run(["mount", *args], capture_output=True, text=True, check=False)


def _used_kib(path: Path) -> int:
    return shutil.disk_usage(path).used // 1024


def test_a_full_disk_is_one_line_and_the_rerun_loses_no_trial(tmp_path: Path, capsys) -> None:
    clean = tmp_path / "clean"
    assert cli(clean, *PRESAMPLE) == 0 and cli(clean, *COLLECT) == 0
    with tmpfs(tmp_path / "disk", "64m") as disk:
        root = disk / "run"
        assert cli(root, *PRESAMPLE) == 0
        # Room for ~48 KB more: less than the two scenes' images.
        assert _mount(["-o", f"remount,size={_used_kib(disk) + 48}k", str(disk)]).returncode == 0
        before = refs(root)
        capsys.readouterr()
        assert cli(root, *COLLECT) == 2
        error = one_line_error(capsys)
        assert "no space left" in error and str(root) in error
        assert refs(root) == before  # nothing published ...
        assert not any((root / ".staging").iterdir())  # ... nor left half-written
        assert _mount(["-o", "remount,size=64m", str(disk)]).returncode == 0
        assert cli(root, *COLLECT) == 0  # the disk freed: the same command again
        assert refs(root)[-1].split(":", 1)[1] == refs(clean)[-1].split(":", 1)[1]


def test_a_read_only_root_is_one_line_and_changes_nothing(tmp_path: Path, capsys) -> None:
    with tmpfs(tmp_path / "disk", "64m") as disk:
        root = disk / "run"
        assert cli(root, *PRESAMPLE) == 0 and cli(root, *COLLECT) == 0
        before = refs(root)
        assert _mount(["-o", "remount,ro", str(disk)]).returncode == 0
        capsys.readouterr()
        assert cli(root, *SCORE) == 2
        assert "Read-only file system" in one_line_error(capsys)
        assert refs(root) == before
        assert main(["versions", "--root", str(root)]) == 0  # readers still read it
        assert len(capsys.readouterr().out.splitlines()) == len(before)


@pytest.fixture(scope="module")
def finished_stages(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """presamples@v1, trials@v1 (collect), sn@v1 and trials@v2 (score), ssd@v1."""
    root = tmp_path_factory.mktemp("tampered") / "run"
    for command in (PRESAMPLE, COLLECT, SCORE, TRAIN_SSD):
        assert cli(root, *command) == 0
    return root


# Each version, and the command that reads it (and must refuse it once changed).
READERS = {
    ("presamples", 1, "dataset"): ["rescore"],
    ("trials", 2, "dataset"): ["rescore"],
    ("sn", 1, "checkpoint"): ["rescore"],
    ("ssd", 1, "checkpoint"): EVALUATE_SSD1,
}


def _files(root: Path) -> list[tuple[tuple, Path]]:
    store = RunStore(root)
    found = []
    for name, version, kind in READERS:
        path = store.get(name, version, kind).path
        found += [((name, version, kind), f) for f in sorted(path.rglob("*")) if f.is_file()]
    return found


@contextlib.contextmanager
def flipped_byte(path: Path) -> Iterator[None]:
    """One byte of `path` changed in place (its hard links too), then put back."""
    data = path.read_bytes()
    mode = path.stat().st_mode
    at = len(data) // 2
    path.chmod(0o644)
    try:
        with path.open("r+b") as handle:
            handle.seek(at)
            handle.write(bytes([data[at] ^ 0x01]))
        yield
    finally:
        path.write_bytes(data)
        path.chmod(mode)


def test_every_file_type_of_a_version_is_refused_once_changed(finished_stages: Path, capsys):
    root = finished_stages
    files = _files(root)
    suffixes = {f.suffix for _, f in files}
    assert {".parquet", ".json", ".md", ".safetensors"} <= suffixes
    before = refs(root)
    for (name, version, kind), path in files:
        with flipped_byte(path):
            capsys.readouterr()
            assert cli(root, *READERS[(name, version, kind)]) == 2, path
            error = one_line_error(capsys)
            assert f"{name}@v{version}" in error or path.name in error, (path, error)
        assert refs(root) == before, path  # nothing built on it
        assert not any((root / ".staging").iterdir())
    assert cli(root, "rescore") == 0  # every byte put back: the versions read again
