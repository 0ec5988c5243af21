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
    return digest_files(root, exclude)[0]


def file_digest(path: Path) -> str:
    """ "sha256:..." of one file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()


def digest_files(
    root: Path, exclude: tuple[str, ...] = ("provenance.json",)
) -> tuple[str, dict[str, str]]:
    """`files_hash` of `root` and each file's own sha256 ({relative path: "sha256:..."}),
    from one read of every byte. The per-file digests let a check name the files that
    changed; the files hash is what older records hold."""
    h = hashlib.sha256()
    digests: dict[str, str] = {}
    for path in tree_files(root):
        rel = path.relative_to(root).as_posix()
        if rel in exclude:
            continue
        _update_strings(h, [rel])
        h.update(struct.pack("<Q", path.stat().st_size))
        own = hashlib.sha256()
        with path.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
                own.update(block)
        digests[rel] = "sha256:" + own.hexdigest()
    return "sha256:" + h.hexdigest(), digests
