"""Checking versions against the digests stored with them: each file a version holds, changed,
removed or added, is named; an edited record is named; a version appended to a base (its
parquet files hard-linked) is checked without reading shared bytes twice."""

import json
from pathlib import Path

import pytest
from synthetic_trials import synthetic_scenes

from siamgrasp.datasets import RunStore, write_trials
from siamgrasp.datasets.verify import (
    DigestCache,
    check_versions,
    listing_problems,
    select,
    stored_versions,
    version_problems,
)
from siamgrasp.errors import DatasetError

SHAPE = (40, 56, 3)


def publish_trials(store: RunStore, seed: int, base=None):
    scenes = synthetic_scenes(seed=seed, sizes=[2], shape=SHAPE)
    provenance = {"stage": "collect", "inputs": [base] if base else [], "config": {}, "seed": seed}
    with store.stage_dir("dataset", "trials") as tmp:
        write_trials(tmp, scenes, base=base.path if base else None, image_shape=SHAPE, task="t")
        return store.publish(tmp, "dataset", "trials", provenance)


def publish_checkpoint(store: RunStore):
    with store.stage_dir("checkpoint", "ssd") as tmp:
        (tmp / "weights.bin").write_bytes(bytes(range(256)) * 4)
        (tmp / "config.json").write_text('{"width": 3}\n')
        return store.publish(tmp, "checkpoint", "ssd", {"stage": "train-ssd", "seed": 0})


@pytest.fixture
def store(tmp_path: Path) -> RunStore:
    store = RunStore(tmp_path / "run")
    publish_checkpoint(store)
    publish_trials(store, 1, base=publish_trials(store, 0))
    return store


def writable(path: Path) -> Path:
    path.chmod(0o644)  # published files are read-only
    return path


def flip_a_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    writable(path).write_bytes(bytes(data))


def test_versions_as_published_have_no_problems(store: RunStore) -> None:
    checked = check_versions(stored_versions(store.root))
    assert [(c.ref, c.kind, c.problems) for c in checked] == [
        ("ssd@v1", "checkpoint", []),
        ("trials@v1", "dataset", []),
        ("trials@v2", "dataset", []),
    ]
    record = json.loads((store.get("trials", 2).path / "provenance.json").read_text())
    assert "provenance.json" not in record["file_digests"] and "README.md" in record["file_digests"]


@pytest.mark.parametrize(
    "rel",
    [
        "data/chunk-000/file-001.parquet",  # the new scene's rows
        "meta/episodes/chunk-000/file-001.parquet",
        "meta/info.json",
        "meta/stats.json",
        "meta/tasks.parquet",
        "README.md",
    ],
)
def test_each_changed_file_of_a_dataset_is_named(store: RunStore, rel: str) -> None:
    version = store.get("trials", 2)
    flip_a_byte(version.path / rel)
    assert version_problems(version.path, "dataset") == [f"{rel} changed"]
    assert listing_problems(version.path) == []  # bytes: only `verify` reads them


def test_a_changed_shared_file_is_named_in_every_version_holding_it(store: RunStore) -> None:
    first = store.get("trials", 1)
    flip_a_byte(first.path / "data/chunk-000/file-000.parquet")  # hard-linked into v2
    cache = DigestCache()
    for version in (1, 2):
        path = store.get("trials", version).path
        assert version_problems(path, "dataset", cache) == [
            "data/chunk-000/file-000.parquet changed"
        ]
    assert len(cache.digests) == 6 + 6  # v2 shares two of v1's six files: read once


def test_removed_added_and_edited_are_named_and_listed(store: RunStore) -> None:
    version = store.get("trials", 2)
    (version.path / "meta/stats.json").unlink()
    (version.path / "data/chunk-000/file-009.parquet").write_bytes(b"PAR1")
    expected = ["data/chunk-000/file-009.parquet added", "meta/stats.json missing"]
    assert version_problems(version.path, "dataset") == expected
    assert listing_problems(version.path) == expected
    record_path = writable(version.path / "provenance.json")
    record = json.loads(record_path.read_text())
    record["seed"] = 5
    record_path.write_text(json.dumps(record))
    assert listing_problems(version.path) == ["provenance.json edited", *expected]
    record_path.write_text("{not json")
    assert version_problems(version.path, "dataset") == ["provenance.json unreadable"]


def test_a_changed_checkpoint_file_is_named(store: RunStore) -> None:
    version = store.get("ssd", 1, kind="checkpoint")
    flip_a_byte(version.path / "weights.bin")
    (checked,) = check_versions(select(stored_versions(store.root), ["ssd@1"], store.root))
    assert (
        checked.line() == "ssd@v1 (checkpoint) changed since it was published: weights.bin changed"
    )


def test_a_record_whose_values_no_longer_hash_to_it_is_named(store: RunStore) -> None:
    """Digests of the files re-recorded to match changed bytes (a forged record): the
    content hash over the decoded values still tells."""
    version = store.get("trials", 1)
    record_path = writable(version.path / "provenance.json")
    record = json.loads(record_path.read_text())
    record["content_hash"] = "sha256:" + "0" * 64
    del record["record_hash"]
    record_path.write_text(json.dumps(record))
    (problem,) = version_problems(version.path, "dataset")
    assert problem.startswith("its values hash to sha256:") and ("0" * 64) in problem
    assert version_problems(version.path, "dataset", values=False) == []


def test_selecting_versions(store: RunStore) -> None:
    stored = stored_versions(store.root)
    assert [s.ref for s in select(stored, ["trials@v2", "ssd@1"], store.root)] == [
        "trials@v2",
        "ssd@v1",
    ]
    for bad in ("trials@9", "trials", "@2"):
        with pytest.raises(DatasetError):
            select(stored, [bad], store.root)
