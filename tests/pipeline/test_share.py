"""push / pull, offline: through a directory remote, and through a local stand-in for the
Hub's HTTP API (hub_standin.py) that huggingface_hub and LeRobot talk to as they would to
the Hub, so LeRobot's own revision resolution is what opens the pushed versions.

Each version becomes its own tag `trials-vNNNN` with its card, data and provenance, and the
tag `v3.0` follows the latest; a push stopped midway is finished by the next; a pulled
revision is a new version whose content hash is the source's, and a revision whose bytes
changed after publishing is refused with one line, before anything is decoded."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hub_standin import HubStandin

from siamgrasp.cli import main
from siamgrasp.datasets import RunStore, content_hash
from siamgrasp.datasets.card import DATASET_LICENSE
from siamgrasp.datasets.features import WIDTH
from siamgrasp.datasets.revisions import LATEST, is_lerobot_version

REPO = "someone/siamgrasp-trials"


def cli(*args: str | Path) -> int:
    return main([str(a) for a in args])


def collect(root: Path, seed: int) -> None:
    argv = ["collect", "--root", root, "--episodes", "1", "--n_obj", "1", "--seed", seed]
    assert cli(*argv, "--max_attempts", "2") == 0


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A root with trials@v1 (one scene) and trials@v2 (two), both pushed to a remote dir."""
    base = tmp_path_factory.mktemp("share")
    root, remote = base / "run", base / "remote"
    for seed in (0, 1):  # the second call appends a scene: a second version
        collect(root, seed)
    assert cli("push", "--root", root, "--repo", REPO, "--remote", remote) == 0
    return root, remote


def test_each_version_is_its_own_revision_with_card_and_provenance(shared, capsys) -> None:
    root, remote = shared
    store = RunStore(root)
    for version in store.versions("trials"):
        revision = remote / REPO / f"trials-v{version.version:04d}"
        assert (revision / "meta" / "info.json").is_file()
        assert sorted(p.name for p in (revision / "data").rglob("*.parquet"))
        card = (revision / "README.md").read_text()
        assert version.content_hash in card and f"license: {DATASET_LICENSE}" in card
        assert f"**License:** {DATASET_LICENSE}" in card and "seed None" not in card
        record = json.loads((revision / "provenance.json").read_text())
        assert (record["version"], record["content_hash"]) == (
            version.version,
            version.content_hash,
        )
    assert (remote / REPO / LATEST).resolve() == (remote / REPO / "trials-v0002").resolve()
    # Pushing again uploads nothing: every revision is there.
    capsys.readouterr()
    assert cli("push", "--root", root, "--repo", REPO, "--remote", remote) == 0
    assert capsys.readouterr().out == ""


def test_identical_collections_give_identical_bytes(shared, tmp_path) -> None:
    """Every file of a version (parquet included: no random fingerprint) is the same bytes
    when the same command runs again in another root."""
    root, _ = shared
    collect(tmp_path / "again", 0)
    first = json.loads((RunStore(root).get("trials", 1).path / "provenance.json").read_text())
    again = RunStore(tmp_path / "again").get("trials", 1)
    record = json.loads((again.path / "provenance.json").read_text())
    assert record["content_hash"] == first["content_hash"]
    assert record["file_digests"] == first["file_digests"]
    assert any(name.endswith(".parquet") for name in record["file_digests"])


def test_a_revision_holding_another_version_is_never_overwritten(shared, tmp_path, capsys) -> None:
    _, remote = shared
    other = tmp_path / "other"  # another root whose trials@v1 is a different collection
    collect(other, 7)
    before = (remote / REPO / "trials-v0001" / "provenance.json").read_text()
    capsys.readouterr()
    assert cli("push", "--root", other, "--repo", REPO, "--remote", remote) == 2
    assert "holds another trials version" in capsys.readouterr().err
    assert (remote / REPO / "trials-v0001" / "provenance.json").read_text() == before


def test_a_pulled_revision_is_a_version_with_the_source_hash(shared, tmp_path: Path) -> None:
    root, remote = shared
    source = RunStore(root).get("trials", 2)
    for revision in ("trials-v0002", LATEST):
        into = tmp_path / revision
        assert cli("pull", "--root", into, "--repo", REPO, "--revision", revision,
                   "--remote", remote) == 0  # fmt: skip
        pulled = RunStore(into).latest("trials")
        assert pulled.stage == "pull" and pulled.content_hash == source.content_hash
        assert pulled.config["source"]["version"] == 2 and pulled.config["revision"] == revision
        assert not list(pulled.path.glob(".*"))
        card = (pulled.path / "README.md").read_text()  # its own: stage pull, no seed
        assert "`pull` stage" in card and "no random draws" in card and "seed None" not in card
        RunStore(into).verify(pulled)
    assert _lerobot_episodes(RunStore(tmp_path / LATEST).latest("trials").path) == "2"


def _changed_copy(remote: Path, tmp_path: Path, change) -> Path:
    """A copy of the remote whose trials-v0001 had `change(data parquet)` done to it."""
    changed = tmp_path / "remote"
    (changed / REPO).mkdir(parents=True)
    revision = changed / REPO / "trials-v0001"
    shutil.copytree(remote / REPO / "trials-v0001", revision)
    data = next((revision / "data").rglob("*.parquet"))
    data.chmod(0o644)
    change(data)
    return changed


def _rewrite_a_width(data: Path) -> None:
    table = pq.read_table(data)
    column = table.schema.get_field_index(WIDTH)
    field = table.schema.field(column)
    widths = table.column(WIDTH).to_pylist()
    widths[0] = [w + 0.01 for w in widths[0]] if isinstance(widths[0], list) else widths[0] + 0.01
    pq.write_table(table.set_column(column, field, pa.array(widths, type=field.type)), data)


def _flip_an_image_byte(data: Path) -> None:
    """One byte in the middle of the file (inside a PNG): what decoding would choke on."""
    blob = bytearray(data.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    data.write_bytes(bytes(blob))


@pytest.mark.parametrize("change", [_rewrite_a_width, _flip_an_image_byte])
def test_a_changed_revision_is_refused_before_decoding(shared, tmp_path, capfd, change) -> None:
    _, remote = shared
    changed = _changed_copy(remote, tmp_path, change)
    target = tmp_path / "run"
    capfd.readouterr()
    argv = ["pull", "--root", target, "--repo", REPO, "--revision", "trials-v0001"]
    assert cli(*argv, "--remote", changed) == 2
    err = capfd.readouterr().err  # file descriptor 2: libpng would write there
    assert err.count("\n") == 1, err
    assert f"{REPO}@trials-v0001 changed since it was published" in err
    assert "data/chunk-000/file-000.parquet changed" in err
    assert "libpng" not in err and "siamgrasp-pull-" not in err and "/tmp" not in err
    assert RunStore(target).versions() == []
    assert not (target / ".staging").exists() or not list((target / ".staging").iterdir())


def test_bad_requests_are_one_line_errors(shared, tmp_path, capsys, monkeypatch) -> None:
    root, remote = shared
    pull = ["pull", "--root", tmp_path, "--repo", REPO, "--remote", remote, "--revision"]
    cases = [
        ["push", "--root", root, "--repo", "no-owner", "--remote", remote],
        ["push", "--root", root, "--repo", REPO, "--version", "trials@9", "--remote", remote],
        [*pull, "trials-v0009"],  # no such version
        [*pull, "v0001"],  # not a version's tag
        [*pull, "latest"],
    ]
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    cases.append(["push", "--root", root, "--repo", REPO])  # the Hub, unreachable here
    for argv in cases:
        capsys.readouterr()
        assert cli(*argv) == 2, argv
        assert len(capsys.readouterr().err.strip().splitlines()) == 1, argv


def _lerobot_episodes(path: Path, how: str = "LeRobotDataset") -> str:
    """Episodes of the version at `path` opened in a fresh interpreter (stderr must be
    quiet: no torchcodec traceback), as LeRobot's user or through `open_lerobot`."""
    if how == "LeRobotDataset":
        code = "from lerobot.datasets.lerobot_dataset import LeRobotDataset as L; "
        code += "d = L('siamgrasp/trials', root=sys.argv[1], video_backend='pyav'); "
    else:
        code = "from siamgrasp.datasets import open_lerobot; d = open_lerobot(sys.argv[1]); "
    code = "import sys; " + code + "print(d.num_episodes, d[0]['observation.images.top'].shape)"
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    assert out.returncode == 0 and out.stderr == "", out.stderr[-2000:]
    return out.stdout.split()[0]


def test_a_version_opens_in_lerobot_without_the_video_decoder_noise(shared) -> None:
    """LeRobot imports torchcodec to pick a video decoder unless one is named (a ~100-line
    traceback where FFmpeg is missing); our datasets hold no video and name PyAV."""
    root, _ = shared
    path = RunStore(root).get("trials", 1).path
    assert _lerobot_episodes(path, "open_lerobot") == "1"
    assert _lerobot_episodes(path) == "1"


# ---- through the Hub's API (a local stand-in) ---------------------------------------------


@pytest.fixture
def hub(monkeypatch, tmp_path) -> HubStandin:
    """huggingface_hub (and LeRobot through it) pointed at a fresh stand-in, online, with
    caches under tmp_path."""
    from huggingface_hub import constants
    from lerobot.datasets import dataset_metadata

    standin = HubStandin()
    endpoint = standin.start()
    template = endpoint + "/{repo_id}/resolve/{revision}/{filename}"
    monkeypatch.setattr(constants, "ENDPOINT", endpoint)
    monkeypatch.setattr(constants, "HUGGINGFACE_CO_URL_TEMPLATE", template)
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", False)
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hub-cache"))
    monkeypatch.setattr(dataset_metadata, "HF_LEROBOT_HOME", tmp_path / "lerobot")
    monkeypatch.setattr(dataset_metadata, "HF_LEROBOT_HUB_CACHE", tmp_path / "lerobot" / "hub")
    yield standin
    standin.stop()


def _refs(hub: HubStandin) -> tuple[set[str], dict[str, str]]:
    repo = hub.repos[REPO]
    return set(repo.branches), dict(repo.tags)


def test_lerobot_opens_each_pushed_version_by_its_revision_and_the_latest(shared, hub) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.datasets.utils import get_safe_version

    root, _ = shared
    assert cli("push", "--root", root, "--repo", REPO) == 0
    branches, tags = _refs(hub)
    assert branches == {"main"} and set(tags) == {"trials-v0001", "trials-v0002", LATEST}
    assert tags[LATEST] == tags["trials-v0002"]
    # LeRobot's own resolution: version tags read as names, `v3.0` as its codebase version.
    assert [t for t in tags if is_lerobot_version(t)] == [LATEST]
    assert get_safe_version(REPO, LATEST) == LATEST
    store = RunStore(root)
    for revision, version in ((None, 2), ("trials-v0001", 1), ("trials-v0002", 2)):
        dataset = LeRobotDataset(REPO, revision=revision, video_backend="pyav")
        assert dataset.num_episodes == version  # one scene per collect
        assert content_hash(Path(dataset.root)) == store.get("trials", version).content_hash
        assert dataset[0]["observation.images.top"].shape[0] == 3


def test_a_pushed_version_pulls_back_from_the_hub(shared, hub, tmp_path) -> None:
    root, _ = shared
    assert cli("push", "--root", root, "--repo", REPO) == 0
    for revision in ("trials-v0001", LATEST):
        into = tmp_path / revision
        assert cli("pull", "--root", into, "--repo", REPO, "--revision", revision) == 0
        pulled = RunStore(into).latest("trials")
        expected = RunStore(root).get("trials", 1 if revision == "trials-v0001" else 2)
        assert pulled.content_hash == expected.content_hash
        assert not list(pulled.path.glob(".*"))  # no .gitattributes, no .cache of the download
    assert cli("pull", "--root", tmp_path / "x", "--repo", REPO, "--revision", "trials-v0009") == 2


@pytest.mark.parametrize("stop_at", ["commit", "tag"])
def test_an_interrupted_push_leaves_no_revision_and_the_next_push_finishes_it(
    shared, hub, capsys, stop_at
) -> None:
    """Stopped before its upload landed, or after it and before its tag: no tag (so nothing
    LeRobot or pull would see), one upload branch; pushing again finishes the version,
    uploading no file twice."""
    root, _ = shared
    hub.refuse(stop_at)
    capsys.readouterr()
    assert cli("push", "--root", root, "--repo", REPO) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    branches, tags = _refs(hub)
    assert branches == {"main", "upload-trials-v0001"} and tags == {}
    landed = hub.count("commit")
    assert cli("push", "--root", root, "--repo", REPO) == 0
    branches, tags = _refs(hub)
    assert branches == {"main"} and set(tags) == {"trials-v0001", "trials-v0002", LATEST}
    # The second push committed v0002 and, only where the first stopped before it, v0001.
    assert hub.count("commit") - landed == (2 if stop_at == "commit" else 1)
    files = hub.repos[REPO].commits[tags["trials-v0001"]]
    digests = json.loads(files["provenance.json"])["file_digests"]
    assert set(files) == {*digests, "provenance.json", ".gitattributes"}


def test_a_push_stopped_before_the_latest_tag_moved_is_finished_by_the_next(shared, hub) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, _ = shared
    assert cli("push", "--root", root, "--repo", REPO, "--version", "trials@1") == 0
    assert _refs(hub)[1][LATEST] == _refs(hub)[1]["trials-v0001"]
    # trials-v0002 is tagged and the old `v3.0` deleted; making it again is refused.
    hub.refuse("tag", skip=1)
    assert cli("push", "--root", root, "--repo", REPO) == 2
    assert set(_refs(hub)[1]) == {"trials-v0001", "trials-v0002"}
    assert cli("push", "--root", root, "--repo", REPO) == 0  # uploads nothing, moves `v3.0`
    _, tags = _refs(hub)
    assert tags[LATEST] == tags["trials-v0002"]
    assert LeRobotDataset(REPO, video_backend="pyav").num_episodes == 2
