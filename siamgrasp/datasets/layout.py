"""Validated, read-only access to a LeRobot v3 dataset directory, through pyarrow alone.

`open_dataset` checks the whole structure before anything is read: `meta/info.json`, the
features against the expected ones, `meta/tasks.parquet`, every `meta/episodes` parquet
(contiguous episodes and frame ranges), and every data parquet (footer readable, exactly the
expected columns and types, rows matching the episodes, no unreferenced parquet that LeRobot
would also load). Any fault is a one-line `DatasetError` naming the file. Nothing is written
(no Arrow cache): the dataset directory may be read-only.
"""

import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from siamgrasp.datasets.features import LEROBOT_DEFAULT_KEYS
from siamgrasp.errors import DatasetError

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
DATA_DIR = "data"
CODEBASE_VERSION = "v3.0"

_EPISODE_COLUMNS = (
    "episode_index",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
)
_IMAGE_TYPE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
_ARROW_SCALARS = {
    "bool": pa.bool_(),
    "float32": pa.float32(),
    "float64": pa.float64(),
    "int64": pa.int64(),
    "int32": pa.int32(),
    "string": pa.string(),
}


def one_line(error: BaseException) -> str:
    """An exception's message squeezed onto one line (Arrow's span several)."""
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= 240 else text[:237] + "..."


@dataclass(frozen=True)
class DataFile:
    """One data parquet: its path and the global frame range [start, start + rows)."""

    path: Path
    start: int
    rows: int


@dataclass(frozen=True)
class DatasetView:
    """A validated dataset: metadata in memory, data files ordered by frame index."""

    root: Path
    info: dict[str, Any]
    features: dict[str, dict]  # all features, LeRobot's default columns included
    tasks: list[str]  # task strings by task_index
    episodes: dict[str, np.ndarray]  # _EPISODE_COLUMNS (+ "tasks": object array of lists)
    files: list[DataFile]

    @property
    def num_frames(self) -> int:
        return int(self.info["total_frames"])

    @property
    def num_episodes(self) -> int:
        return int(self.info["total_episodes"])

    def image_shape(self, key: str) -> tuple[int, ...]:
        return tuple(self.features[key]["shape"])

    def read_columns(self, names: list[str]) -> dict[str, np.ndarray]:
        """Non-image columns over all frames, in frame-index order (N, *shape) arrays."""
        parts: dict[str, list[np.ndarray]] = {name: [] for name in names}
        for data in self.files:
            table = _read_table(data.path, names)
            for name in names:
                parts[name].append(column_to_numpy(table.column(name), data.path, name))
        return {name: _concat(parts[name], self.features[name]) for name in names}

    def iter_image_bytes(self, key: str, rows: np.ndarray | None = None):
        """Yield (row, path, png_bytes) for the given global rows (all, in order, when None)."""
        for data in self.files:
            if rows is None:
                local = np.arange(data.rows)
            else:
                local = rows[(rows >= data.start) & (rows < data.start + data.rows)] - data.start
                if len(local) == 0:
                    continue
            column = _read_table(data.path, [key]).column(key).combine_chunks()
            blobs = column.field("bytes").take(pa.array(local)).to_pylist()
            for row, blob in zip(local, blobs, strict=True):
                yield int(row) + data.start, data.path, blob

    def read_images(self, key: str, rows: np.ndarray | None = None) -> np.ndarray:
        """Decoded images (N, H, W, 3) uint8 RGB of `rows` (global frame indices, any order)."""
        shape = self.image_shape(key)
        order = np.arange(self.num_frames) if rows is None else np.asarray(rows, dtype=np.int64)
        if order.ndim != 1 or (len(order) and (order.min() < 0 or order.max() >= self.num_frames)):
            raise DatasetError(
                f"image rows must be in [0, {self.num_frames}) for {self.root}, "
                f"got {order.tolist()}"
            )
        positions: dict[int, list[int]] = {}
        for i, row in enumerate(order.tolist()):
            positions.setdefault(row, []).append(i)
        out = np.empty((len(order), *shape), dtype=np.uint8)
        for row, path, blob in self.iter_image_bytes(key, np.unique(order)):
            image = decode_png(blob, key, shape, path, row)  # each frame decoded once
            for i in positions[row]:
                out[i] = image
        return out


def decode_png(blob: bytes | None, key: str, shape: tuple[int, ...], path: Path, row: int):
    """PNG bytes -> (H, W, 3) uint8 RGB (read-only), checked against the feature's shape."""
    image = _DECODED.get(blob) if blob else None
    if image is None:
        image = _decode_checked(blob, key, shape, path, row)
        _DECODED.put(blob, image)
    if tuple(image.shape) != tuple(shape):
        raise DatasetError(
            f"{key} image of shape {tuple(image.shape)}, expected {tuple(shape)} in {path}"
        )
    return image


class _DecodedImages:
    """The images decoded in this process, by their PNG bytes, least recently used out first.

    The online loop reads the same frames stage after stage (each version carries its
    predecessors' frames; hashing a version decodes all of them), and decoding is most of
    reading them. Equal bytes decode to equal pixels, so a hit is the image a decode would
    give; the cached arrays are read-only.
    """

    def __init__(self, limit_bytes: int) -> None:
        self.limit_bytes = limit_bytes
        self.images: dict[bytes, np.ndarray] = {}  # insertion order = recency
        self.size = 0

    def get(self, blob: bytes) -> np.ndarray | None:
        image = self.images.pop(blob, None)
        if image is not None:
            self.images[blob] = image  # most recent again
        return image

    def put(self, blob: bytes, image: np.ndarray) -> None:
        image.setflags(write=False)
        self.images[blob] = image
        self.size += image.nbytes + len(blob)
        while self.size > self.limit_bytes:
            oldest = next(iter(self.images))
            self.size -= self.images.pop(oldest).nbytes + len(oldest)


# A paper-size run's images (~265 trials x 2 cameras at 300 px) fit several times over.
_DECODED = _DecodedImages(limit_bytes=512 * 2**20)


def _decode_checked(blob: bytes | None, key: str, shape: tuple[int, ...], path: Path, row: int):
    image = None
    if blob:
        image = cv2.imdecode(np.frombuffer(blob, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{key} of frame {row} is not a decodable image in {path}")
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        kind = f"{image.dtype} image of shape {tuple(image.shape)}"
        raise DatasetError(f"{key} {kind}, expected uint8 of shape {tuple(shape)} in {path}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def column_to_numpy(column: pa.ChunkedArray, path: Path, name: str) -> np.ndarray:
    array = column.combine_chunks()
    if pa.types.is_fixed_size_list(array.type):
        width = array.type.list_size
        return array.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
    if pa.types.is_string(array.type) or pa.types.is_large_string(array.type):
        return np.array(array.to_pylist(), dtype=object)
    if array.null_count:
        raise DatasetError(f"column {name} has missing values in {path}")
    return array.to_numpy(zero_copy_only=False)


def _concat(parts: list[np.ndarray], feature: dict) -> np.ndarray:
    if parts:
        return np.concatenate(parts)
    shape = tuple(feature["shape"])
    return np.empty((0,) if shape == (1,) else (0, *shape))


def _read_table(path: Path, columns: list[str]) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as error:
        raise DatasetError(f"cannot read parquet file {path}: {one_line(error)}") from error


def _parquet_file(path: Path) -> pq.ParquetFile:
    if not path.is_file():
        raise DatasetError(f"missing parquet file {path}")
    try:
        return pq.ParquetFile(path)
    except (OSError, pa.ArrowException) as error:
        raise DatasetError(f"cannot read parquet file {path}: {one_line(error)}") from error


def arrow_type(feature: dict) -> pa.DataType:
    """The Arrow type LeRobot 0.6.1 writes for a feature."""
    if feature["dtype"] == "image":
        return _IMAGE_TYPE
    scalar = _ARROW_SCALARS.get(feature["dtype"])
    if scalar is None:
        raise DatasetError(f"unsupported feature dtype {feature['dtype']!r}")
    shape = tuple(feature["shape"])
    if shape == (1,):
        return scalar
    if len(shape) == 1:
        return pa.list_(scalar, shape[0])
    raise DatasetError(f"unsupported feature shape {shape}")


def load_info(root: Path) -> dict[str, Any]:
    path = root / INFO_PATH
    if not root.is_dir():
        raise DatasetError(f"no dataset directory at {root}")
    if not path.is_file():
        raise DatasetError(f"not a LeRobot dataset: missing {path}")
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise DatasetError(f"unreadable {path}: {one_line(error)}") from error
    needed = ("codebase_version", "fps", "features", "total_episodes", "total_frames", "data_path")
    if not isinstance(info, dict) or any(k not in info for k in needed):
        raise DatasetError(f"not a LeRobot v3 info file (missing keys): {path}")
    if info["codebase_version"] != CODEBASE_VERSION:
        raise DatasetError(
            f"dataset version {info['codebase_version']!r}, expected {CODEBASE_VERSION!r} in {path}"
        )
    for key, feature in info["features"].items():
        if not isinstance(feature, dict) or "dtype" not in feature or "shape" not in feature:
            raise DatasetError(f"malformed feature {key!r} in {path}")
        feature["shape"] = tuple(feature["shape"])
    return info


def check_features(info: dict[str, Any], expected: dict[str, dict], path: Path) -> None:
    """The dataset's features must be exactly `expected` (+ LeRobot's defaults): dtype, shape."""
    actual = {k: v for k, v in info["features"].items() if k not in LEROBOT_DEFAULT_KEYS}
    missing = sorted(set(expected) - set(actual))
    extra = sorted(set(actual) - set(expected))
    if missing or extra:
        raise DatasetError(
            f"features do not match (missing {missing}, unexpected {extra}) in {path}"
        )
    for key, want in expected.items():
        have = actual[key]
        if have["dtype"] != want["dtype"]:
            raise DatasetError(
                f"feature {key} has dtype {have['dtype']!r}, expected {want['dtype']!r} in {path}"
            )
        if tuple(have["shape"]) != tuple(want["shape"]):
            what = "image" if want["dtype"] == "image" else "feature"
            raise DatasetError(
                f"{key} {what} of shape {tuple(have['shape'])}, "
                f"expected {tuple(want['shape'])} in {path}"
            )
    for key in LEROBOT_DEFAULT_KEYS:
        if key not in info["features"]:
            raise DatasetError(f"features lack LeRobot's {key!r} column in {path}")


def _load_tasks(root: Path) -> list[str]:
    path = root / TASKS_PATH
    table = _read_table(path, None) if path.exists() else None
    if table is None:
        raise DatasetError(f"missing {path}")
    if "task" not in table.column_names or "task_index" not in table.column_names:
        raise DatasetError(f"not a LeRobot tasks file (needs task, task_index): {path}")
    names = table.column("task").to_pylist()
    indices = table.column("task_index").to_pylist()
    if sorted(indices) != list(range(len(indices))):
        raise DatasetError(f"task indices are not 0..{len(indices) - 1} in {path}")
    tasks = [""] * len(names)
    for name, index in zip(names, indices, strict=True):
        tasks[index] = name
    return tasks


def _load_episodes(root: Path, info: dict[str, Any]) -> dict[str, np.ndarray]:
    paths = sorted((root / EPISODES_DIR).glob("*/*.parquet"))
    if not paths:
        raise DatasetError(f"no episode metadata under {root / EPISODES_DIR}")
    parts: dict[str, list] = {name: [] for name in (*_EPISODE_COLUMNS, "tasks")}
    for path in paths:
        schema = _parquet_file(path).schema_arrow
        missing = [c for c in (*_EPISODE_COLUMNS, "tasks") if c not in schema.names]
        if missing:
            raise DatasetError(f"not a LeRobot episodes file (missing {missing}): {path}")
        table = _read_table(path, [*_EPISODE_COLUMNS, "tasks"])
        for name in _EPISODE_COLUMNS:
            parts[name].append(column_to_numpy(table.column(name), path, name).astype(np.int64))
        parts["tasks"].extend(table.column("tasks").to_pylist())
    episodes = {name: np.concatenate(parts[name]) for name in _EPISODE_COLUMNS}
    order = np.argsort(episodes["episode_index"], kind="stable")
    episodes = {name: values[order] for name, values in episodes.items()}
    episodes["tasks"] = np.array([parts["tasks"][i] for i in order] + [None], dtype=object)[:-1]
    _check_episodes(episodes, info, root / EPISODES_DIR)
    return episodes


def _check_episodes(episodes: dict[str, np.ndarray], info: dict[str, Any], where: Path) -> None:
    n = len(episodes["episode_index"])
    if n != info["total_episodes"] or not np.array_equal(episodes["episode_index"], np.arange(n)):
        raise DatasetError(
            f"episodes are not 0..{info['total_episodes'] - 1} "
            f"(info.json says {info['total_episodes']}) in {where}"
        )
    start, stop, length = (
        episodes["dataset_from_index"],
        episodes["dataset_to_index"],
        episodes["length"],
    )
    expected_start = np.concatenate(([0], np.cumsum(length)[:-1])) if n else start
    if (
        np.any(length <= 0)
        or not np.array_equal(stop - start, length)
        or not np.array_equal(start, expected_start)
        or int(length.sum()) != info["total_frames"]
    ):
        raise DatasetError(
            f"episode frame ranges are not contiguous or do not add up to "
            f"{info['total_frames']} frames in {where}"
        )


def _check_data_file(
    path: Path, features: dict[str, dict], episode_rows: list[tuple[int, int, int]]
) -> DataFile:
    """`episode_rows`: (episode_index, start, length) of the episodes this file must hold."""
    schema = _parquet_file(path).schema_arrow
    expected = {k: arrow_type(f) for k, f in features.items() if f["dtype"] != "video"}
    if set(schema.names) != set(expected):
        missing = sorted(set(expected) - set(schema.names))
        extra = sorted(set(schema.names) - set(expected))
        info = path.parents[2] / INFO_PATH
        raise DatasetError(
            f"foreign parquet file {path}: its columns do not match the features of {info} "
            f"(missing {missing}, unexpected {extra})"
        )
    for name, want in expected.items():
        have = schema.field(name).type
        if not have.equals(want):
            raise DatasetError(f"column {name} has type {have}, expected {want} in {path}")
    table = _read_table(path, ["index", "episode_index"])
    index = column_to_numpy(table.column("index"), path, "index")
    episode = column_to_numpy(table.column("episode_index"), path, "episode_index")
    start = episode_rows[0][1]
    rows = sum(n for _, _, n in episode_rows)
    want_episode = np.concatenate([np.full(n, e) for e, _, n in episode_rows])
    if not np.array_equal(index, np.arange(start, start + rows)) or not np.array_equal(
        episode, want_episode
    ):
        raise DatasetError(f"rows do not match the episode metadata in {path}")
    return DataFile(path=path, start=start, rows=rows)


def _data_files(root: Path, info: dict, episodes: dict[str, np.ndarray]) -> list[DataFile]:
    groups: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for e in range(len(episodes["episode_index"])):
        key = (int(episodes["data/chunk_index"][e]), int(episodes["data/file_index"][e]))
        groups.setdefault(key, []).append(
            (e, int(episodes["dataset_from_index"][e]), int(episodes["length"][e]))
        )
    files = []
    for (chunk, file), rows in groups.items():
        rel = info["data_path"].format(chunk_index=chunk, file_index=file)
        files.append(_check_data_file(root / rel, info["features"], rows))
    files.sort(key=lambda f: f.start)
    for before, after in itertools.pairwise(files):
        if before.start + before.rows != after.start:
            raise DatasetError(f"data files overlap or leave a gap at {after.path}")
    referenced = {f.path for f in files}
    for path in sorted((root / DATA_DIR).glob("*/*.parquet")):
        if path not in referenced:  # LeRobot loads every data/*/*.parquet: none may be stray
            raise DatasetError(f"foreign parquet file (not in the episode metadata): {path}")
    return files


def open_dataset(root: Path, expected: dict[str, dict] | None = None) -> DatasetView:
    """Validate the dataset at `root` (features == `expected` when given) and return a view."""
    root = Path(root)
    info = load_info(root)
    if expected is not None:
        check_features(info, expected, root / INFO_PATH)
    for key, feature in info["features"].items():
        arrow_type(feature)  # only dtypes siamgrasp writes
        if feature["dtype"] == "video":
            raise DatasetError(f"video feature {key} (siamgrasp keeps images lossless) in {root}")
    tasks = _load_tasks(root)
    episodes = _load_episodes(root, info)
    files = _data_files(root, info, episodes)
    return DatasetView(root, info, info["features"], tasks, episodes, files)
