"""Bad input: each is a one-line DatasetError naming the file, and no version changes."""

import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from synthetic_trials import synthetic_scenes

from siamgrasp.datasets import (
    RunStore,
    content_hash,
    read_presamples,
    read_side_images,
    read_trial_table,
    read_trials,
    with_scores,
    write_presamples,
    write_trials,
)
from siamgrasp.datasets.records import PresampleRecord, TrialRecord
from siamgrasp.errors import DatasetError

SHAPE = (40, 56, 3)
TASK = "pick the ladle at its handle"
DATA = "data/chunk-000/file-000.parquet"


@pytest.fixture
def published(tmp_path: Path) -> tuple[RunStore, Path]:
    """A store holding trials@v1 and a writable copy of it to break."""
    store = RunStore(tmp_path / "run")
    with store.stage_dir("dataset", "trials") as tmp:
        write_trials(tmp, synthetic_scenes(2, [2, 3], shape=SHAPE), image_shape=SHAPE, task=TASK)
        version = store.publish(tmp, "dataset", "trials", {"stage": "collect", "seed": 2})
    broken = tmp_path / "broken"
    shutil.copytree(version.path, broken)
    for path in broken.rglob("*"):
        if path.is_file():
            path.chmod(0o644)
    return store, broken


def fails_naming(path: Path, call, *args, **kwargs) -> str:
    with pytest.raises(DatasetError) as error:
        call(*args, **kwargs)
    message = str(error.value)
    assert str(path) in message, message
    assert "\n" not in message
    return message


def snapshot(store: RunStore) -> list[tuple[dict, str]]:
    return [(v.to_json(), content_hash(v.path)) for v in store.versions()]


def try_append(store: RunStore, base: Path) -> None:
    """A stage appending one scene to `base`: must fail and leave nothing behind."""
    with store.stage_dir("dataset", "trials") as tmp:
        scenes = synthetic_scenes(9, [1], first_scene=2, shape=SHAPE)
        write_trials(tmp, scenes, base=base, image_shape=SHAPE, task=TASK)
        store.publish(tmp, "dataset", "trials", {"stage": "collect", "seed": 9})


def check_refused_everywhere(store: RunStore, broken: Path, named: Path) -> str:
    before = snapshot(store)
    message = fails_naming(named, read_trials, broken)
    fails_naming(named, read_trial_table, broken)
    fails_naming(named, content_hash, broken)
    fails_naming(named, try_append, store, broken)
    fails_naming(named, with_scores, broken, broken.parent / "rescored", np.zeros(5), np.zeros(5))
    assert not (broken.parent / "rescored").exists()
    assert snapshot(store) == before
    assert not list((store.root / ".staging").iterdir())
    return message


def test_truncated_parquet(published) -> None:
    store, broken = published
    data = broken / DATA
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    message = check_refused_everywhere(store, broken, data)
    assert "cannot read parquet file" in message


def test_truncated_episode_metadata(published) -> None:
    store, broken = published
    episodes = broken / "meta/episodes/chunk-000/file-000.parquet"
    episodes.write_bytes(episodes.read_bytes()[:100])
    check_refused_everywhere(store, broken, episodes)


def test_foreign_parquet_in_place_of_the_data(published) -> None:
    store, broken = published
    data = broken / DATA
    pq.write_table(pa.table({"x": [1, 2, 3, 4, 5], "index": [0, 1, 2, 3, 4]}), data)
    message = check_refused_everywhere(store, broken, data)
    assert "foreign parquet" in message and "'x'" in message


def test_stray_parquet_next_to_the_data(published) -> None:
    store, broken = published
    stray = broken / "data/chunk-000/file-007.parquet"
    shutil.copyfile(broken / DATA, stray)  # LeRobot would load it too: duplicated frames
    message = check_refused_everywhere(store, broken, stray)
    assert "not in the episode metadata" in message


def test_features_mismatch_in_info_json(published) -> None:
    store, broken = published
    info_path = broken / "meta/info.json"
    info = json.loads(info_path.read_text())
    del info["features"]["grasp.score"]
    info["features"]["grasp.sore"] = {"dtype": "float32", "shape": [1], "names": None}
    info_path.write_text(json.dumps(info))
    message = check_refused_everywhere(store, broken, info_path)
    assert "grasp.score" in message and "grasp.sore" in message


def test_feature_dtype_mismatch_in_info_json(published) -> None:
    store, broken = published
    info_path = broken / "meta/info.json"
    info = json.loads(info_path.read_text())
    info["features"]["grasp.label"]["dtype"] = "float32"
    info_path.write_text(json.dumps(info))
    fails_naming(info_path, read_trials, broken)
    fails_naming(info_path, try_append, store, broken)


def test_a_presamples_reader_refuses_a_trials_dataset(published) -> None:
    _, broken = published
    message = fails_naming(broken / "meta/info.json", read_presamples, broken)
    assert "features do not match" in message


def test_not_a_dataset(tmp_path: Path) -> None:
    fails_naming(tmp_path / "nothing", read_trials, tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    fails_naming(tmp_path / "empty" / "meta" / "info.json", read_trials, tmp_path / "empty")


def test_wrong_image_size_against_the_expected_shape(published) -> None:
    store, _ = published
    version = store.latest("trials")
    message = fails_naming(
        version.path / "meta/info.json", read_trials, version.path, image_shape=(300, 300, 3)
    )
    assert message.startswith(
        "observation.images.top image of shape (40, 56, 3), expected (300, 300, 3) in "
    )
    with pytest.raises(DatasetError, match=r"image of shape \(40, 56, 3\), expected \(300, 300"):
        try_append_with_shape(store, version.path, (300, 300, 3))
    assert [v.version for v in store.versions()] == [1]


def try_append_with_shape(store: RunStore, base: Path, shape) -> None:
    with store.stage_dir("dataset", "trials") as tmp:
        scenes = synthetic_scenes(9, [1], first_scene=2, shape=shape)
        write_trials(tmp, scenes, base=base, image_shape=shape, task=TASK)


def test_wrong_image_size_inside_the_parquet(published) -> None:
    store, broken = published
    data = broken / DATA
    table = pq.read_table(data)
    small = cv2.imencode(".png", np.full((64, 64, 3), 90, np.uint8))[1].tobytes()
    images = table.column("observation.images.side").to_pylist()
    images[3] = {"bytes": small, "path": images[3]["path"]}
    position = table.schema.get_field_index("observation.images.side")
    field = table.schema.field(position)
    table = table.set_column(position, field, pa.array(images, type=field.type))
    pq.write_table(table, data)
    message = fails_naming(data, read_trials, broken)
    assert message == (
        f"observation.images.side image of shape (64, 64, 3), expected (40, 56, 3) in {data}"
    )
    fails_naming(data, read_side_images, broken, [3])
    fails_naming(data, content_hash, broken)
    read_side_images(broken, [0, 1, 2, 4])  # the other frames are fine
    assert [v.version for v in store.versions()] == [1]


def test_writing_a_record_with_the_wrong_image_size(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "run")
    scenes = synthetic_scenes(4, [2], shape=SHAPE)
    record = scenes[0][1]
    scenes[0][1] = TrialRecord(**{**record.__dict__, "image_top": np.zeros((30, 56, 3), np.uint8)})
    expected = r"image_top uint8 image of shape \(30, 56, 3\)"
    with pytest.raises(DatasetError, match=expected), store.stage_dir("dataset", "trials") as tmp:
        write_trials(tmp, scenes, image_shape=SHAPE, task=TASK)
    assert store.versions() == [] and not list((store.root / ".staging").iterdir())


def test_rescoring_with_the_wrong_number_of_scores(published) -> None:
    store, _ = published
    version = store.latest("trials")
    with pytest.raises(DatasetError, match="need 5 scores"):
        with_scores(version.path, version.path.parent / "x", np.zeros(4), np.zeros(4))


def test_presamples_record_image1_for_all_or_none(tmp_path: Path) -> None:
    """D1's pre-samples (Algorithm 1, line 1) need camera 1 on every one; a mix is refused."""
    image = np.zeros(SHAPE, dtype=np.uint8)
    plain = PresampleRecord(0, image, (0.0, 0.0, 0.0), True, 0.0)
    shown = dataclasses.replace(plain, index=1, image_top=image, box=(1.0, 2.0, 3.0, 4.0, 0.0))
    out = tmp_path / "presamples"
    message = fails_naming(out, write_presamples, out, [plain, shown], image_shape=SHAPE, task=TASK)
    assert "image1 and box" in message
    assert not out.exists() or not any(out.iterdir())
    write_presamples(
        out, [shown, dataclasses.replace(shown, index=2)], image_shape=SHAPE, task=TASK
    )
    back = read_presamples(out)
    assert [r.box for r in back] == [shown.box] * 2 and back[0].image_top.shape == SHAPE
