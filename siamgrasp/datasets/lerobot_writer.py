"""Writing episodes through LeRobot 0.6.1 itself (`LeRobotDataset.create` / `.resume`).

Facts of LeRobot 0.6.1 this follows: parquet footers are written only at
`finalize()`, and `add_frame` after `finalize()` corrupts a file. So a dataset is always built
in a fresh directory, every episode of the call is saved, and `finalize()` runs before the
directory is handed back; a version is never appended to in place.

Appending to a base: LeRobot's `resume` opens a *new* data parquet and a new episodes parquet
for the first episode it saves (it never reopens a finished file). So the base's
`data/**.parquet` and `meta/episodes/**.parquet` are hard-linked into the new directory
unchanged, while `meta/info.json`, `meta/stats.json` and `meta/tasks.parquet` (which LeRobot
rewrites in place) are copied fresh. A check afterwards makes sure no linked file changed.

Frames go in through `save_episode(episode_data=...)` with the buffer `add_frame` would have
built (same `validate_frame` checks, same timestamps): only the staged PNGs differ, encoded by
OpenCV at PNG_COMPRESSION rather than by PIL at level 6, which is ~10x faster (see below).
"""

import contextlib
import json
import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow.parquet as pq

from siamgrasp.datasets._fs import copy_fresh, link_or_copy, prepare_empty_dir, tree_files
from siamgrasp.datasets.card import ROBOT_TYPE, VIDEO_BACKEND
from siamgrasp.datasets.layout import DATA_DIR, EPISODES_DIR
from siamgrasp.errors import DatasetError

FPS = 1  # one frame per trial: a frame's timestamp is its order in the scene (s)
_SHARED_PREFIXES = (DATA_DIR + "/", EPISODES_DIR + "/")
_NOT_LEROBOT = ("provenance.json",)  # the store's record, not part of the LeRobot dataset
# zlib level of the PNGs stored in the parquet. Lossless at any level; measured on 300x300
# camera-like images: level 1 encodes in ~8 ms at 130 KB, PIL's level 6 (add_frame's) in ~80 ms
# at 114 KB. Two images per trial make this the main cost of adding a trial.
PNG_COMPRESSION = 1
# How every trials dataset is created: its frame rate, the cell that made it, no videos.
_FORMAT = {
    "fps": FPS,
    "robot_type": ROBOT_TYPE,
    "use_videos": False,
    "video_backend": VIDEO_BACKEND,
}


def lerobot_dataset_class() -> Any:
    """LeRobotDataset, imported on first use (torch and friends take seconds to import)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset


def open_lerobot(path: Path, repo_id: str = "siamgrasp/trials", **kwargs: Any) -> Any:
    """A published version opened as a `LeRobotDataset` (root=path, offline), with
    VIDEO_BACKEND named; `kwargs` go to LeRobotDataset (delta_timestamps...)."""
    kwargs.setdefault("video_backend", VIDEO_BACKEND)
    return lerobot_dataset_class()(repo_id, root=Path(path), **kwargs)


@contextlib.contextmanager
def _no_progress_bars() -> Iterator[None]:
    """Hide `datasets`' progress bars (LeRobot's own guard re-enables them when it exits)."""
    from datasets.utils import logging as datasets_logging

    was_enabled = datasets_logging.is_progress_bar_enabled()
    datasets_logging.disable_progress_bar()
    try:
        yield
    finally:
        if was_enabled:
            datasets_logging.enable_progress_bar()


def _quiet() -> None:
    from datasets.utils import logging as datasets_logging

    datasets_logging.disable_progress_bar()


def _write_png(image: np.ndarray, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), bgr, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION]):
        raise DatasetError(f"could not write the staged image {path}")


def _episode_buffer(
    dataset: Any, frames: Sequence[dict[str, Any]], task: str, staging: Path
) -> dict[str, Any]:
    """The episode buffer `add_frame` would build, for `save_episode(episode_data=...)`.

    Same frames, same checks (`validate_frame`), same timestamps; the one difference is that
    the staged PNGs are encoded by OpenCV at PNG_COMPRESSION instead of by PIL at level 6.
    """
    from lerobot.datasets.feature_utils import validate_frame

    features = dataset.meta.features
    episode_index = dataset.meta.total_episodes
    buffer: dict[str, Any] = {key: [] for key in features}
    buffer.update(
        size=len(frames),
        task=[task] * len(frames),
        episode_index=episode_index,
        frame_index=list(range(len(frames))),
        timestamp=[i / dataset.meta.fps for i in range(len(frames))],
    )
    for i, frame in enumerate(frames):
        validate_frame({**frame, "task": task}, features)
        for key, value in frame.items():
            if features[key]["dtype"] == "image":
                path = staging / key / f"episode-{episode_index:06d}" / f"frame-{i:06d}.png"
                _write_png(value, path)
                buffer[key].append(str(path))
            else:
                buffer[key].append(value)
    return buffer


def clone_for_append(base: Path, out_dir: Path) -> dict[Path, tuple[int, int, int]]:
    """Populate `out_dir` from `base` for `resume`: shared files linked, rewritten ones copied.

    Returns {linked file: (inode, size, mtime_ns)} to check afterwards.
    """
    out_dir.mkdir(parents=True)
    linked: dict[Path, tuple[int, int, int]] = {}
    for src in tree_files(base):
        rel = src.relative_to(base).as_posix()
        if rel in _NOT_LEROBOT:
            continue
        dst = out_dir / rel
        if rel.startswith(_SHARED_PREFIXES):
            link_or_copy(src, dst)
            st = dst.stat()
            linked[dst] = (st.st_ino, st.st_size, st.st_mtime_ns)
        else:
            copy_fresh(src, dst)
    return linked


def _check_links_intact(linked: dict[Path, tuple[int, int, int]]) -> None:
    for path, (ino, size, mtime) in linked.items():
        st = path.stat()
        if (st.st_ino, st.st_size, st.st_mtime_ns) != (ino, size, mtime):
            raise DatasetError(f"LeRobot modified a file shared with the base version: {path}")


def write_episodes(
    out_dir: Path,
    features: dict[str, dict],
    episodes: Sequence[Sequence[dict[str, Any]]],
    *,
    task: str,
    repo_id: str,
    base: Path | None = None,
) -> None:
    """Build a complete, finalized LeRobot dataset at `out_dir`: base's episodes, then these.

    `episodes`: frames (feature name -> value, without `task`) per episode; none may be empty.
    `out_dir` must not exist or be an empty directory.
    """
    if base is None and not episodes:
        raise DatasetError(f"no episodes to write to {out_dir}")
    prepare_empty_dir(out_dir)
    try:
        with _no_progress_bars():
            dataset, linked = _open_for_writing(out_dir, features, repo_id, base)
            try:
                for frames in episodes:
                    buffer = _episode_buffer(dataset, frames, task, out_dir / "images")
                    _quiet()
                    dataset.save_episode(episode_data=buffer)
                    shutil.rmtree(out_dir / "images")
            finally:
                dataset.finalize()
        _remove_empty_staging_images(out_dir)
        _check_links_intact(linked)
        for path in sorted((out_dir / DATA_DIR).rglob("*.parquet")):
            if path not in linked:
                drop_fingerprint(path)
    except BaseException:
        shutil.rmtree(out_dir, ignore_errors=True)  # nothing half-written stays behind
        raise


def _open_for_writing(
    out_dir: Path, features: dict[str, dict], repo_id: str, base: Path | None
) -> tuple[Any, dict[Path, tuple[int, int, int]]]:
    """A new LeRobot dataset at `out_dir`, or base's episodes cloned there to append to (with
    the files it hard-links, which must stay untouched)."""
    dataset_class = lerobot_dataset_class()
    if base is None:
        dataset = dataset_class.create(repo_id, features=features, root=out_dir, **_FORMAT)
        return dataset, {}
    linked = clone_for_append(Path(base), out_dir)
    resumed = dataset_class.resume(repo_id, root=out_dir, video_backend=VIDEO_BACKEND)
    return resumed, linked


def _remove_empty_staging_images(out_dir: Path) -> None:
    """LeRobot stages PNGs under images/ and deletes them per episode; drop the empty dirs."""
    images = out_dir / "images"
    if images.is_dir():
        leftovers = [p for p in images.rglob("*") if p.is_file()]
        if leftovers:
            raise DatasetError(f"LeRobot left staged images behind in {images}")
        shutil.rmtree(images)


def drop_fingerprint(path: Path) -> None:
    """Rewrite a data parquet LeRobot wrote without the `datasets` fingerprint in its schema
    metadata, so identical runs give identical bytes.

    LeRobot builds each episode's table with `datasets` (`Dataset.from_dict`, then a `map`
    that embeds the images), and `datasets` stores that table's fingerprint in the file. The
    fingerprint hashes the staged PNGs' absolute paths, which lie in a randomly named staging
    directory. Nothing reads it back (`datasets` makes its own when it loads a file), so it
    is dropped; row groups, compression and dictionary encoding stay as LeRobot wrote them.
    """
    source = pq.ParquetFile(path)
    schema = source.schema_arrow
    metadata = dict(schema.metadata or {})
    info = json.loads(metadata.get(b"huggingface", b"{}"))
    if "fingerprint" not in info:
        return
    del info["fingerprint"]
    metadata[b"huggingface"] = json.dumps(info).encode()
    fresh = path.with_name(path.name + ".tmp")
    with pq.ParquetWriter(
        fresh, schema.with_metadata(metadata), compression="snappy", use_dictionary=True
    ) as writer:
        for group in range(source.num_row_groups):
            writer.write_table(source.read_row_group(group))
    source.close()
    fresh.replace(path)  # a new file: never a write through a link
