"""`versions` and `verify` on a run root, and the small command-line refusals around
versions: each is one line and exit 2, creating nothing; a listing piped into a reader that
stops early ends quietly; a full disk's error names the root."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_verify import flip_a_byte, publish_checkpoint, publish_trials, writable

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore


def cli(*args: str | Path) -> int:
    return main([str(a) for a in args])


@pytest.fixture
def root(tmp_path: Path) -> Path:
    store = RunStore(tmp_path / "run")
    publish_checkpoint(store)
    publish_trials(store, 1, base=publish_trials(store, 0))
    return store.root


def test_versions_json_gives_rows_and_flags_a_changed_version(root, capsys) -> None:
    capsys.readouterr()
    assert cli("versions", "--root", root, "--json") == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    sizes = [(r["name"], r["version"], r["rows"], r["episodes"], r["problems"]) for r in rows]
    assert sizes == [("ssd", 1, None, None, []), ("trials", 1, 2, 1, []), ("trials", 2, 4, 2, [])]
    assert rows[2]["content_hash"] == RunStore(root).get("trials", 2).content_hash
    version = RunStore(root).get("trials", 2).path
    (version / "meta/stats.json").unlink()
    writable(version / "provenance.json").write_text("{")
    assert cli("versions", "--root", root) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "CHANGED" not in lines[1] and "2 rows" in lines[1]
    assert lines[2].startswith("trials@v2  dataset  changed: provenance.json unreadable")


def test_verify_names_each_changed_file_and_exits_2(root, capsys) -> None:
    version = RunStore(root).get("trials", 2).path
    for rel in ("data/chunk-000/file-001.parquet", "meta/info.json"):
        flip_a_byte(version / rel)
    capsys.readouterr()
    assert cli("verify", "--root", root) == 2
    out, err = capsys.readouterr()
    assert out.splitlines() == [
        "ssd@v1 (checkpoint): as published",
        "trials@v1 (dataset): as published",
    ]
    assert err.splitlines() == [
        "siamgrasp verify: error: trials@v2 (dataset) changed since it was published: "
        "data/chunk-000/file-001.parquet changed, meta/info.json changed"
    ]
    assert cli("verify", "--root", root, "--version", "trials@1", "--version", "ssd@v1") == 0
    assert cli("verify", "--root", root, "--version", "trials@7") == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_a_listing_into_a_reader_that_stopped_ends_quietly(root) -> None:
    """`versions | head -1`: the pipe's reader gone before the listing is written."""
    read, write = os.pipe()
    os.close(read)
    argv = [sys.executable, "-m", "siamgrasp", "versions", "--root", str(root)]
    done = subprocess.run(argv, stdout=write, stderr=subprocess.PIPE, text=True)
    os.close(write)
    assert (done.returncode, done.stderr) == (0, "")


def test_a_dataset_version_given_for_a_checkpoint_says_so(root, capsys) -> None:
    capsys.readouterr()
    assert cli("collect", "--root", root, "--episodes", "1", "--ssd", "trials@1") == 2
    assert capsys.readouterr().err.splitlines() == [
        "siamgrasp collect: error: trials@1 names a trials version (a dataset), "
        "where a checkpoint is expected"
    ]


def test_a_refused_collect_creates_no_root(tmp_path, capsys) -> None:
    capsys.readouterr()
    assert cli("collect", "--root", tmp_path / "new", "--episodes", "0") == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
    assert not (tmp_path / "new").exists()


def test_a_bad_config_file_is_one_line(tmp_path, capsys) -> None:
    (tmp_path / "broken.yaml").write_text("n_obj: [1\n")
    (tmp_path / "list.yaml").write_text("- 1\n")
    expected = {
        "missing.yaml": "No such file or directory",
        "broken.yaml": "not YAML (line 2)",
        "list.yaml": "not a config",
    }
    for name, why in expected.items():
        capsys.readouterr()
        argv = ["collect", "--root", tmp_path / "run", "--episodes", "1"]
        assert cli(*argv, "--config_path", tmp_path / name) == 2
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith(f"siamgrasp collect: error: --config_path {tmp_path / name}: {why}")
    assert not (tmp_path / "run").exists()


@pytest.fixture
def small_disk(tmp_path: Path):
    """A 64 KiB tmpfs (where this machine lets the tests mount one)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


def test_a_full_disk_names_the_root(root, small_disk, tmp_path, capsys) -> None:
    remote = tmp_path / "remote"
    assert cli("push", "--root", root, "--repo", "me/trials", "--remote", remote) == 0
    target = small_disk / "run"
    capsys.readouterr()
    argv = ["pull", "--root", target, "--repo", "me/trials", "--remote", remote]
    assert cli(*argv, "--revision", "trials-v0002") == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"siamgrasp pull: error: pull: no space left on the device of {target}")
    assert f"{target}/.staging/" in line  # the file being written
    assert "siamgrasp-pull-" not in line  # the temporary download is no concern of the user's
    assert RunStore(target).versions() == []
