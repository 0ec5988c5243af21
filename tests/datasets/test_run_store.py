"""RunStore: atomic publish, version numbers, immutability, provenance, lookup."""

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from synthetic_trials import synthetic_scenes

from siamgrasp import __version__
from siamgrasp.datasets import RunStore, content_hash, files_hash, provenance_key, write_trials
from siamgrasp.errors import DatasetError

SHAPE = (40, 56, 3)
TASK = "pick the pen at its center grasp"


def publish_trials(store: RunStore, seed: int, base=None, stage: str = "collect", key=None):
    scenes = synthetic_scenes(seed=seed, sizes=[2], shape=SHAPE)
    provenance = {
        "stage": stage,
        "inputs": [base] if base is not None else [],
        "config": {"episodes": 1, "seed_offset": [seed]},
        "seed": seed,
    }
    if key is not None:
        provenance["provenance_key"] = key
    with store.stage_dir("dataset", "trials") as tmp:
        write_trials(tmp, scenes, base=base.path if base else None, image_shape=SHAPE, task=TASK)
        return store.publish(tmp, "dataset", "trials", provenance)


@pytest.fixture
def store(tmp_path: Path) -> RunStore:
    return RunStore(tmp_path / "run")


def staging_entries(store: RunStore) -> list[Path]:
    staging = store.root / ".staging"
    return list(staging.iterdir()) if staging.exists() else []


def test_an_empty_store_has_no_versions(store: RunStore) -> None:
    assert store.versions() == [] and store.latest("trials") is None


def test_publish_numbers_versions_and_records_provenance(store: RunStore) -> None:
    first = publish_trials(store, seed=1)
    second = publish_trials(store, seed=2, base=first)
    third = publish_trials(store, seed=3, base=second, stage="score")
    assert [v.version for v in store.versions("trials")] == [1, 2, 3]
    assert first.path == store.root / "datasets" / "trials" / "v0001"
    assert store.latest("trials") == third
    assert second.inputs == [{"name": "trials", "version": 1, "content_hash": first.content_hash}]
    assert third.stage == "score" and third.seed == 3 and third.package_version == __version__
    assert third.config == {"episodes": 1, "seed_offset": [3]}
    assert second.content_hash == content_hash(second.path)
    assert second.provenance_key == provenance_key("collect", [first], second.config, 2)
    record = json.loads((second.path / "provenance.json").read_text())
    assert record["content_hash"] == second.content_hash and record["name"] == "trials"
    assert staging_entries(store) == []


def test_published_files_are_read_only(store: RunStore) -> None:
    version = publish_trials(store, seed=1)
    files = [p for p in version.path.rglob("*") if p.is_file()]
    assert len(files) >= 6
    for path in files:
        assert not path.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH), path


def test_an_exception_while_staging_leaves_no_version_and_no_temp_dir(store: RunStore) -> None:
    publish_trials(store, seed=1)
    scenes = synthetic_scenes(5, [1], shape=SHAPE)
    with pytest.raises(RuntimeError, match="stage failed"), store.stage_dir("dataset", "x") as tmp:
        write_trials(tmp, scenes, image_shape=SHAPE, task=TASK)
        assert (tmp / "meta" / "info.json").exists()
        raise RuntimeError("stage failed")
    assert [v.version for v in store.versions()] == [1]
    assert staging_entries(store) == []


def test_publish_after_the_block_and_checkpoints(store: RunStore) -> None:
    with store.stage_dir("checkpoint", "ssd") as tmp:
        (tmp / "weights.safetensors").write_bytes(b"\x00\x01weights")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "config.json").write_text("{}")
    version = store.publish(tmp, "checkpoint", "ssd", {"stage": "train_ssd", "seed": 0})
    assert version.path == store.root / "checkpoints" / "ssd" / "v0001"
    assert version.kind == "checkpoint" and version.content_hash == files_hash(version.path)
    assert store.latest("ssd", kind="checkpoint") == version
    assert store.latest("ssd") is None  # datasets and checkpoints are separate namespaces
    assert (version.path / "sub" / "config.json").read_text() == "{}"


def test_resolve_references(store: RunStore) -> None:
    publish_trials(store, seed=1)
    second = publish_trials(store, seed=2)
    assert store.resolve("trials") == second
    assert store.resolve("trials@2") == second and store.resolve("trials@v0002") == second
    assert store.resolve("trials@v1").version == 1
    with pytest.raises(DatasetError) as missing:
        store.resolve("trials@3")
    message = str(missing.value)
    assert message == f"no version 3 of dataset 'trials' in {store.root}"
    with pytest.raises(DatasetError, match="no dataset 'presamples'"):
        store.resolve("presamples")
    with pytest.raises(DatasetError, match="bad version reference"):
        store.resolve("trials@latest")


def test_find_by_provenance_key(store: RunStore) -> None:
    made = publish_trials(store, seed=1, key="key-one")
    publish_trials(store, seed=2, key="key-two")
    assert store.find("trials", "key-one") == made
    assert store.find("trials", "key-three") is None
    assert store.find("presamples", "key-one") is None


def test_versions_json_fields(store: RunStore) -> None:
    first = publish_trials(store, seed=1)
    publish_trials(store, seed=2, base=first)
    listed = [v.to_json() for v in store.versions()]
    for entry in listed:
        assert {"name", "version", "path", "stage", "inputs", "content_hash"} <= set(entry)
        assert json.loads(json.dumps(entry)) == entry
    assert [(e["name"], e["version"]) for e in listed] == [("trials", 1), ("trials", 2)]
    assert listed[1]["inputs"][0]["content_hash"] == listed[0]["content_hash"]
    assert listed[0]["path"] == str(first.path)


def test_a_staging_dir_left_by_a_killed_process_is_cleaned(store: RunStore) -> None:
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    leftover = store.root / ".staging" / f"dataset-trials-{int(dead.stdout)}-abc123"
    (leftover / "data").mkdir(parents=True)
    mine = store.root / ".staging" / f"dataset-trials-{os.getpid()}-live"
    mine.mkdir()
    publish_trials(store, seed=1)
    assert not leftover.exists() and mine.exists()
    assert [v.version for v in store.versions()] == [1]


def test_a_corrupt_provenance_record_is_a_one_line_error(store: RunStore) -> None:
    version = publish_trials(store, seed=1)
    record = version.path / "provenance.json"
    record.chmod(0o644)
    record.write_text("{not json")
    with pytest.raises(DatasetError) as error:
        store.versions()
    assert str(record) in str(error.value) and "\n" not in str(error.value)


def _edit(path: Path, change) -> None:
    path.chmod(0o644)
    path.write_bytes(change(path.read_bytes()))


def test_verify_passes_a_version_as_published(store: RunStore) -> None:
    version = publish_trials(store, seed=1)
    store.verify(version)
    record = json.loads((version.path / "provenance.json").read_text())
    assert record["files_hash"] == files_hash(version.path)


def test_verify_finds_an_edited_provenance_record(store: RunStore) -> None:
    version = publish_trials(store, seed=1)
    record = version.path / "provenance.json"
    fake = "sha256:" + "0" * 64
    _edit(record, lambda text: text.replace(version.content_hash.encode(), fake.encode()))
    with pytest.raises(DatasetError, match="edited after it was published"):
        store.verify(store.latest("trials"))


def test_verify_finds_changed_data(store: RunStore) -> None:
    version = publish_trials(store, seed=1)
    data = sorted((version.path / "data").rglob("*.parquet"))[0]
    _edit(data, lambda blob: blob[:-1] + bytes([blob[-1] ^ 1]))
    with pytest.raises(DatasetError, match="files changed after it was published"):
        store.verify(version)


def test_verify_checks_an_older_record_by_its_content_hash(store: RunStore) -> None:
    # Records published before files_hash / record_hash existed: the content hash decides.
    version = publish_trials(store, seed=1)
    record = version.path / "provenance.json"
    old = json.loads(record.read_text())
    del old["files_hash"], old["record_hash"]
    _edit(record, lambda _: json.dumps(old).encode())
    store.verify(version)
    old["content_hash"] = "sha256:" + "1" * 64
    _edit(record, lambda _: json.dumps(old).encode())
    with pytest.raises(DatasetError, match="files changed"):
        store.verify(store.latest("trials"))


def test_a_dataset_version_carries_a_hub_card_and_its_robot_type(store: RunStore) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    version = publish_trials(store, seed=1)
    card = (version.path / "README.md").read_text()
    assert card.startswith("---") and "LeRobot" in card and "task_categories" in card
    assert version.content_hash in card and "`collect` stage" in card
    info = json.loads((version.path / "meta" / "info.json").read_text())
    assert info["robot_type"] == "siamgrasp_mujoco_cell"
    assert LeRobotDataset("siamgrasp/trials", root=version.path).num_episodes == 1
