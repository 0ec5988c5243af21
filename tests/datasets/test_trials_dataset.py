"""Trials datasets: LeRobot round trip, appending to a base, content hashes, rescoring."""

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from synthetic_trials import synthetic_presamples, synthetic_scenes

from siamgrasp.datasets import (
    content_hash,
    read_presamples,
    read_side_images,
    read_top_images,
    read_trial_table,
    read_trials,
    stored_trial,
    trials_equal,
    with_scores,
    write_presamples,
    write_trials,
)
from siamgrasp.datasets.records import LABEL_DIFFERENT, LABEL_SAME, TrialRecord

SHAPE = (60, 80, 3)  # small and not square, so a swapped H/W cannot pass
TASK = "pick the cylinder at its center grasp"
REPO_ID = "siamgrasp/trials"


@pytest.fixture
def offline_hub(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """No hub, a private cache. (`datasets` reads HF_DATASETS_CACHE when first imported, so
    the suite-wide temporary cache of tests/conftest.py is the one that takes effect.)"""
    cache = tmp_path / "hf-datasets-cache"
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_CACHE", str(cache))
    return cache


@pytest.fixture(scope="module")
def scenes() -> list[list[TrialRecord]]:
    return synthetic_scenes(seed=7, sizes=[3, 1, 4], shape=SHAPE)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, scenes) -> Path:
    out = tmp_path_factory.mktemp("trials") / "v1"
    write_trials(out, scenes, image_shape=SHAPE, task=TASK)
    return out


def flat(scenes: list[list[TrialRecord]]) -> list[TrialRecord]:
    return [record for scene in scenes for record in scene]


def file_digests(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def lerobot_dataset(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(REPO_ID, root=root)


def as_uint8(chw) -> np.ndarray:
    """LeRobot's (C, H, W) float image in [0, 1] -> (H, W, C) uint8."""
    return (chw.permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8)


def test_the_synthetic_trials_cover_failures_and_missing_sim_truth(scenes) -> None:
    records = flat(scenes)
    assert any(r.success for r in records) and any(not r.success for r in records)
    assert any(r.sim is None for r in records) and any(r.sim is not None for r in records)
    assert len({r.image_top.tobytes() for r in records}) == len(records)  # varied images


def test_lerobot_opens_it_offline_with_exact_images_and_values(
    written: Path, scenes, offline_hub: Path
) -> None:
    before = file_digests(written)
    dataset = lerobot_dataset(written)
    records = flat(scenes)
    assert (dataset.num_episodes, dataset.num_frames, dataset.fps) == (3, 8, 1)
    assert [len(scene) for scene in scenes] == [3, 1, 4]
    frame_index = [0, 1, 2, 0, 0, 1, 2, 3]
    for i, record in enumerate(records):
        frame = dataset[i]
        assert np.array_equal(as_uint8(frame["observation.images.top"]), record.image_top)
        assert np.array_equal(as_uint8(frame["observation.images.side"]), record.image_side)
        assert np.array_equal(frame["grasp.box"].numpy(), np.float32(record.box))
        assert np.array_equal(frame["grasp.pose"].numpy(), np.float32(record.pose))
        assert bool(frame["grasp.success"]) == record.success
        assert float(frame["grasp.score"]) == float(np.float32(record.score))
        assert int(frame["grasp.label"]) == record.label
        assert int(frame["scene.n_objects"]) == record.n_objects
        assert bool(frame["sim.known"]) == (record.sim is not None)
        assert int(frame["episode_index"]) == record.scene_index
        assert int(frame["frame_index"]) == frame_index[i]
        assert frame["task"] == TASK
    assert file_digests(written) == before  # opening wrote nothing into the dataset


def test_read_trials_gives_back_the_stored_records(written: Path, scenes) -> None:
    records = read_trials(written)
    expected = [stored_trial(r) for r in flat(scenes)]
    assert len(records) == len(expected)
    assert all(trials_equal(a, b) for a, b in zip(records, expected, strict=True))
    failed = [r for r in records if not r.success]
    assert failed and all(not r.image_side.any() for r in failed)  # blank image2 kept


def test_trial_table_and_image_readers(written: Path, scenes) -> None:
    records = flat(scenes)
    table = read_trial_table(written)
    assert "observation.images.top" not in table
    assert table["grasp.box"].shape == (8, 5) and table["grasp.box"].dtype == np.float32
    assert table["grasp.success"].dtype == bool
    assert table["episode_index"].tolist() == [0, 0, 0, 1, 2, 2, 2, 2]
    assert table["index"].tolist() == list(range(8))
    assert table["grasp.score"].tolist() == [float(np.float32(r.score)) for r in records]
    order = [5, 0, 5, 7]
    sides = read_side_images(written, order)
    tops = read_top_images(written, np.array(order))
    assert sides.shape == (4, *SHAPE) and sides.dtype == np.uint8
    for got_top, got_side, i in zip(tops, sides, order, strict=True):
        assert np.array_equal(got_top, records[i].image_top)
        assert np.array_equal(got_side, records[i].image_side)
    assert read_top_images(written).shape == (8, *SHAPE)


def test_appending_scenes_to_a_base_shares_its_files_and_leaves_it_untouched(
    written: Path, scenes, tmp_path: Path, offline_hub: Path
) -> None:
    base_files = file_digests(written)
    base_hash = content_hash(written)
    new = synthetic_scenes(seed=8, sizes=[2, 3], first_scene=3, shape=SHAPE)
    out = tmp_path / "v2"
    write_trials(out, new, base=written, image_shape=SHAPE, task=TASK)

    records = read_trials(out)
    expected = [stored_trial(r) for r in flat(scenes) + flat(new)]
    assert all(trials_equal(a, b) for a, b in zip(records, expected, strict=True))
    assert [r.scene_index for r in records] == [0, 0, 0, 1, 2, 2, 2, 2, 3, 3, 4, 4, 4]
    assert lerobot_dataset(out).num_episodes == 5

    assert file_digests(written) == base_files and content_hash(written) == base_hash
    for rel in ("data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet"):
        shared, original = (out / rel).stat(), (written / rel).stat()
        assert shared.st_ino == original.st_ino and shared.st_nlink >= 2
    for rel in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet"):
        assert (out / rel).stat().st_ino != (written / rel).stat().st_ino  # rewritten fresh
    assert (out / "data/chunk-000/file-001.parquet").stat().st_nlink == 1
    assert json.loads((out / "meta/info.json").read_text())["total_frames"] == 13


def test_content_hash_depends_on_values_only(written: Path, scenes, tmp_path: Path) -> None:
    again = tmp_path / "again"
    write_trials(again, scenes, image_shape=SHAPE, task=TASK)
    assert content_hash(again) == content_hash(written)

    one_by_one = None  # the same scenes appended one per call: other files, same content
    for i, scene in enumerate(scenes):
        out = tmp_path / f"step{i}"
        write_trials(out, [scene], base=one_by_one, image_shape=SHAPE, task=TASK)
        one_by_one = out
    assert len(list(one_by_one.glob("data/*/*.parquet"))) == 3
    assert content_hash(one_by_one) == content_hash(written)

    changed = [list(scene) for scene in scenes]
    first = changed[0][0]
    changed[0][0] = TrialRecord(**{**first.__dict__, "score": first.score + 0.25})
    other = tmp_path / "other"
    write_trials(other, changed, image_shape=SHAPE, task=TASK)
    assert content_hash(other) != content_hash(written)


def test_with_scores_swaps_only_s_and_y(
    written: Path, scenes, tmp_path: Path, offline_hub: Path
) -> None:
    n = 8
    score = np.linspace(0.05, 0.95, n).astype(np.float32)
    label = np.array([LABEL_SAME, LABEL_DIFFERENT] * 4)
    out = tmp_path / "rescored"
    with_scores(written, out, score, label)

    before, after = read_trial_table(written), read_trial_table(out)
    assert np.array_equal(after["grasp.score"], score)
    assert after["grasp.label"].tolist() == label.tolist()
    for key in set(before) - {"grasp.score", "grasp.label"}:
        assert np.array_equal(before[key], after[key]), key
    src_file = "data/chunk-000/file-000.parquet"
    for key in ("observation.images.top", "observation.images.side"):
        old = pq.read_table(written / src_file, columns=[key]).column(key).to_pylist()
        new = pq.read_table(out / src_file, columns=[key]).column(key).to_pylist()
        assert old == new  # PNG bytes copied, not re-encoded
    for rel in ("meta/info.json", "meta/tasks.parquet"):
        assert (out / rel).stat().st_ino == (written / rel).stat().st_ino  # hard-linked

    stats = json.loads((out / "meta/stats.json").read_text())
    assert stats["grasp.score"]["min"] == pytest.approx([0.05]) and stats["grasp.score"][
        "max"
    ] == pytest.approx([0.95])
    assert stats["grasp.score"]["mean"] == pytest.approx([0.5], abs=1e-6)
    assert stats["grasp.label"]["mean"] == pytest.approx([0.5])
    episodes = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pydict()
    assert [m[0] for m in episodes["stats/grasp.score/max"]] == pytest.approx(
        [score[2], score[3], score[7]]
    )
    dataset = lerobot_dataset(out)
    assert float(dataset[7]["grasp.score"]) == pytest.approx(0.95)
    assert dataset.meta.stats["grasp.score"]["max"] == pytest.approx([0.95])

    rewritten = tmp_path / "rewritten"  # the same values written from records
    records = [
        TrialRecord(**{**r.__dict__, "score": float(s), "label": int(y)})
        for r, s, y in zip(flat(scenes), score, label, strict=True)
    ]
    sizes = [len(s) for s in scenes]
    regrouped = [records[sum(sizes[:i]) : sum(sizes[: i + 1])] for i in range(len(sizes))]
    write_trials(rewritten, regrouped, image_shape=SHAPE, task=TASK)
    assert content_hash(out) == content_hash(rewritten)


def test_presamples_round_trip(tmp_path: Path, offline_hub: Path) -> None:
    records = synthetic_presamples(seed=3, n=6, shape=SHAPE)
    out = tmp_path / "presamples"
    write_presamples(out, records, image_shape=SHAPE, task="pre-samples at the center")
    back = read_presamples(out)
    assert [r.index for r in back] == list(range(6))
    assert [r.optimal for r in back] == [True] * 3 + [False] * 3
    for got, want in zip(back, records, strict=True):
        assert np.array_equal(got.image_side, want.image_side)
        assert got.offset_cm == float(np.float32(want.offset_cm))
        assert got.pose == tuple(float(np.float32(v)) for v in want.pose)
        assert got.extra == want.extra  # kept as JSON: exact
    dataset = lerobot_dataset(out)
    assert dataset.num_episodes == 1 and dataset.num_frames == 6
    assert bool(dataset[4]["presample.optimal"]) is False


def test_environment_has_no_network_needs() -> None:
    assert os.environ.get("HF_HUB_OFFLINE") == "1"
