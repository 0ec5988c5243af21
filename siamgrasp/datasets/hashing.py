"""Content hashes: a sha256 of what a version *holds*, not of how its files encode it.

A dataset's hash covers, in a fixed order: the format (codebase version, fps, every feature's
dtype / shape / names), the task strings, the episode structure (index, length, frame range,
tasks of each episode), then every column sorted by name, over all frames in frame-index
order: numeric values as little-endian bytes of their dtype, strings length-prefixed UTF-8,
images as their decoded RGB pixel bytes. Parquet metadata, compression, row groups, the PNG
encoder and how frames are split into files (one per scene or one in all) do not enter;
`meta/stats.json` (derived from the values) does not either.
"""

import hashlib
import json
import struct
from pathlib import Path

import numpy as np

from siamgrasp.datasets._fs import tree_files
from siamgrasp.datasets.layout import DatasetView, decode_png, open_dataset

_CANONICAL_DTYPES = {"bool": "|b1", "float32": "<f4", "float64": "<f8", "int64": "<i8"}


def _json(value: object) -> bytes:
    return json.dumps(value, sort_keys=True, separators=(",", ":")).encode()


def _update_strings(h: "hashlib._Hash", values: list[str]) -> None:
    for value in values:
        data = value.encode("utf-8")
        h.update(struct.pack("<Q", len(data)))
        h.update(data)


def _format_record(view: DatasetView) -> dict:
    features = {
        key: {"dtype": ft["dtype"], "shape": list(ft["shape"]), "names": ft.get("names")}
        for key, ft in view.features.items()
    }
    return {
        "codebase_version": view.info["codebase_version"],
        "fps": view.info["fps"],
        "features": features,
        "tasks": view.tasks,
    }


def _hash_column(h: "hashlib._Hash", view: DatasetView, key: str) -> None:
    feature = view.features[key]
    h.update(_json({"column": key}))
    if feature["dtype"] == "image":
        shape = tuple(feature["shape"])
        for row, path, blob in view.iter_image_bytes(key):
            h.update(decode_png(blob, key, shape, path, row).tobytes())
        return
    values = view.read_columns([key])[key]
    if feature["dtype"] == "string":
        _update_strings(h, [str(v) for v in values])
    else:
        h.update(np.ascontiguousarray(values.astype(_CANONICAL_DTYPES[feature["dtype"]])).data)


def dataset_hash(view: DatasetView) -> str:
    h = hashlib.sha256()
    h.update(_json(_format_record(view)))
    for name in ("episode_index", "length", "dataset_from_index", "dataset_to_index"):
        h.update(view.episodes[name].astype("<i8").tobytes())
    h.update(_json([list(t) for t in view.episodes["tasks"]]))
    for key in sorted(view.features):
        _hash_column(h, view, key)
    return "sha256:" + h.hexdigest()


def content_hash(path: Path) -> str:
    """The content hash of the LeRobot dataset at `path` (validated first; DatasetError)."""
    return dataset_hash(open_dataset(Path(path)))


def files_hash(root: Path, exclude: tuple[str, ...] = ("provenance.json",)) -> str:
    """A checkpoint's content hash: sha256 over its files' relative paths and bytes."""
    h = hashlib.sha256()
    for path in tree_files(root):
        rel = path.relative_to(root).as_posix()
        if rel in exclude:
            continue
        _update_strings(h, [rel])
        h.update(struct.pack("<Q", path.stat().st_size))
        with path.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return "sha256:" + h.hexdigest()
