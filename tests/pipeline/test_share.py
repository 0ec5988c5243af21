"""push / pull offline: a directory stands in for the Hub (the same code but the transport).

Each version becomes its own revision vNNNN with its card, data and provenance; a pulled
revision is a new version whose content hash is the source's, and a revision whose data
changed after publishing is refused with one line, leaving nothing behind."""

import json
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore
from siamgrasp.datasets.features import WIDTH

REPO = "someone/siamgrasp-trials"


def cli(*args: str | Path) -> int:
    return main([str(a) for a in args])


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A root with trials@v1 (one scene) and trials@v2 (two), both pushed to a remote dir."""
    base = tmp_path_factory.mktemp("share")
    root, remote = base / "run", base / "remote"
    for seed in (0, 1):  # the second call appends a scene: a second version
        argv = ["collect", "--root", root, "--episodes", "1", "--n_obj", "1", "--seed", seed]
        assert cli(*argv, "--max_attempts", "2") == 0
    assert cli("push", "--root", root, "--repo", REPO, "--remote", remote) == 0
    return root, remote


def test_each_version_is_its_own_revision_with_card_and_provenance(shared, capsys) -> None:
    root, remote = shared
    store = RunStore(root)
    for version in store.versions("trials"):
        revision = remote / REPO / f"v{version.version:04d}"
        assert (revision / "meta" / "info.json").is_file()
        assert sorted(p.name for p in (revision / "data").rglob("*.parquet"))
        assert version.content_hash in (revision / "README.md").read_text()
        record = json.loads((revision / "provenance.json").read_text())
        assert (record["version"], record["content_hash"]) == (
            version.version,
            version.content_hash,
        )
    # Pushing again uploads nothing: every revision is there.
    capsys.readouterr()
    assert cli("push", "--root", root, "--repo", REPO, "--remote", remote) == 0
    assert capsys.readouterr().out == ""


def test_a_revision_holding_another_version_is_never_overwritten(shared, tmp_path, capsys) -> None:
    _, remote = shared
    other = tmp_path / "other"  # another root whose trials@v1 is a different collection
    argv = ["collect", "--root", other, "--episodes", "1", "--n_obj", "1", "--seed", 7]
    assert cli(*argv, "--max_attempts", "2") == 0
    before = (remote / REPO / "v0001" / "provenance.json").read_text()
    capsys.readouterr()
    assert cli("push", "--root", other, "--repo", REPO, "--remote", remote) == 2
    assert "holds another trials version" in capsys.readouterr().err
    assert (remote / REPO / "v0001" / "provenance.json").read_text() == before


def test_a_pulled_revision_is_a_version_with_the_source_hash(shared, tmp_path: Path) -> None:
    root, remote = shared
    source = RunStore(root).get("trials", 2)
    assert cli("pull", "--root", tmp_path, "--repo", REPO, "--revision", "v0002",
               "--remote", remote) == 0  # fmt: skip
    pulled = RunStore(tmp_path).latest("trials")
    assert pulled.stage == "pull" and pulled.content_hash == source.content_hash
    assert pulled.config["source"]["version"] == 2 and pulled.config["revision"] == "v0002"
    assert LeRobotDataset("siamgrasp/trials", root=pulled.path).num_episodes == 2
    RunStore(tmp_path).verify(pulled)


def test_a_changed_revision_is_refused_and_nothing_is_left(shared, tmp_path, capsys) -> None:
    _, remote = shared
    changed = tmp_path / "remote"
    (changed / REPO).mkdir(parents=True)
    revision = changed / REPO / "v0001"
    shutil.copytree(remote / REPO / "v0001", revision)
    data = next((revision / "data").rglob("*.parquet"))
    table = pq.read_table(data)
    column = table.schema.get_field_index(WIDTH)
    field = table.schema.field(column)
    widths = table.column(WIDTH).to_pylist()
    widths[0] = [w + 0.01 for w in widths[0]] if isinstance(widths[0], list) else widths[0] + 0.01
    pq.write_table(table.set_column(column, field, pa.array(widths, type=field.type)), data)
    target = tmp_path / "run"
    capsys.readouterr()
    argv = ["pull", "--root", target, "--repo", REPO, "--revision", "v0001", "--remote", changed]
    assert cli(*argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "changed since it was published" in err[0]
    assert RunStore(target).versions() == []
    assert not (target / ".staging").exists() or not list((target / ".staging").iterdir())


def test_bad_requests_are_one_line_errors(shared, tmp_path, capsys, monkeypatch) -> None:
    root, remote = shared
    cases = [
        ["push", "--root", root, "--repo", "no-owner", "--remote", remote],
        ["push", "--root", root, "--repo", REPO, "--version", "trials@9", "--remote", remote],
        ["pull", "--root", tmp_path, "--repo", REPO, "--revision", "v0009", "--remote", remote],
        ["pull", "--root", tmp_path, "--repo", REPO, "--revision", "latest", "--remote", remote],
    ]
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    cases.append(["push", "--root", root, "--repo", REPO])  # the Hub, unreachable here
    for argv in cases:
        capsys.readouterr()
        assert cli(*argv) == 2, argv
        assert len(capsys.readouterr().err.strip().splitlines()) == 1, argv


def test_open_lerobot_opens_a_version_without_the_video_decoder_noise(shared) -> None:
    """LeRobot warns (a ~90-line traceback) when torchcodec finds no FFmpeg; our datasets
    hold no video, and `open_lerobot` opens a version without that noise."""
    import subprocess
    import sys

    root, _ = shared
    path = RunStore(root).get("trials", 1).path
    code = "import sys; from siamgrasp.datasets import open_lerobot; "
    code += "print(open_lerobot(sys.argv[1]).num_episodes)"
    argv = [sys.executable, "-c", code, str(path)]
    out = subprocess.run(argv, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1"
    assert "torchcodec" not in out.stderr and "Traceback" not in out.stderr
