"""Trials datasets: write (new or appended to a base), read back validated, rescore.

A trials dataset has one episode per scene and one frame per grasp trial; see `features.py`
for the features and their dtypes. Every function here validates what it reads and raises a
one-line `DatasetError` naming the file for a truncated or foreign parquet, features that do
not match, or images of the wrong size.
"""

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from siamgrasp.datasets import lerobot_writer
from siamgrasp.datasets.features import (
    DEFAULT_IMAGE_SHAPE,
    LABEL,
    LEROBOT_DEFAULT_KEYS,
    SCORE,
    SIDE,
    TOP,
    check_record_images,
    trial_features,
    trial_frame,
    trial_from_row,
)
from siamgrasp.datasets.layout import DatasetView, open_dataset
from siamgrasp.datasets.records import LABEL_DIFFERENT, LABEL_SAME, LABEL_UNSCORED, TrialRecord
from siamgrasp.errors import DatasetError

TRIALS_REPO_ID = "siamgrasp/trials"


def open_trials(path: Path, image_shape: tuple[int, int, int] | None = None) -> DatasetView:
    """Validate a trials dataset; `image_shape` None takes the shape from its info.json."""
    from siamgrasp.datasets.layout import load_info

    path = Path(path)
    if image_shape is None:
        info = load_info(path)
        feature = info["features"].get(TOP)
        if feature is None or feature.get("dtype") != "image":
            raise DatasetError(f"features do not match a trials dataset (no {TOP}) in {path}")
        image_shape = tuple(feature["shape"])
    return open_dataset(path, trial_features(image_shape))


def _check_trial(record: TrialRecord, image_shape: tuple[int, ...], out_dir: Path) -> None:
    where = f"trial {record.scene_index}/{record.trial_index} (writing {out_dir})"
    check_record_images(record, ("image_top", "image_side"), image_shape, where)
    if len(record.box) != 5 or len(record.pose) != 3:
        raise DatasetError(f"box needs 5 values and pose 3 for {where}")
    if record.label not in (LABEL_UNSCORED, LABEL_SAME, LABEL_DIFFERENT):
        raise DatasetError(f"label {record.label!r} is not a LABEL_* value for {where}")


def write_trials(
    out_dir: Path,
    scenes: Sequence[Sequence[TrialRecord]],
    *,
    base: Path | None = None,
    image_shape: tuple[int, int, int] = DEFAULT_IMAGE_SHAPE,
    task: str,
    repo_id: str = TRIALS_REPO_ID,
) -> None:
    """Build a complete trials dataset at `out_dir`: base's episodes, then one per scene.

    `out_dir` must not exist or be empty. A scene with no trial is skipped (LeRobot cannot
    hold an empty episode); episodes are numbered in order, so a record read back has
    `scene_index` = its episode index. `base`'s data and episode files are shared by hard
    links (the new scenes go to new parquet files); `base` is validated first and never
    modified. Calling this once per scene, each time on the previous result, is fine.
    With no base and no non-empty scene there is nothing to write: DatasetError. On any
    error `out_dir` is removed again.
    """
    out_dir = Path(out_dir)
    features = trial_features(image_shape)
    if base is not None:
        open_dataset(Path(base), features)  # a bad base fails before anything is written
    episodes = []
    for scene in scenes:
        if not scene:
            continue
        if len({r.scene_index for r in scene}) != 1:
            raise DatasetError(f"one scene holds trials of several scene indices ({out_dir})")
        for record in scene:
            _check_trial(record, image_shape, out_dir)
        episodes.append([trial_frame(record) for record in scene])
    lerobot_writer.write_episodes(
        out_dir, features, episodes, task=task, repo_id=repo_id, base=base
    )


def _table_keys(view: DatasetView) -> list[str]:
    values = [k for k, ft in view.features.items() if ft["dtype"] not in ("image", "video")]
    return sorted(set(values) | set(LEROBOT_DEFAULT_KEYS))


def read_trial_table(path: Path, image_shape: tuple[int, int, int] | None = None):
    """Every non-image column of a trials dataset: {name: (N,) or (N, k) array}, frame order.

    Includes LeRobot's `episode_index`, `frame_index`, `index`, `timestamp`, `task_index`.
    Bools come back as bool arrays, integers as int64, reals as float32.
    """
    view = open_trials(path, image_shape)
    return view.read_columns(_table_keys(view))


def read_top_images(path: Path, indices=None, image_shape=None) -> np.ndarray:
    """Camera-1 images (N, H, W, 3) uint8 of frames `indices` (global frame indices; all)."""
    return open_trials(path, image_shape).read_images(TOP, _rows(indices))


def read_side_images(path: Path, indices=None, image_shape=None) -> np.ndarray:
    """Camera-2 images (N, H, W, 3) uint8 of frames `indices` (zeros for failed trials)."""
    return open_trials(path, image_shape).read_images(SIDE, _rows(indices))


def _rows(indices) -> np.ndarray | None:
    return None if indices is None else np.asarray(indices, dtype=np.int64).reshape(-1)


def read_trials(path: Path, image_shape: tuple[int, int, int] | None = None) -> list[TrialRecord]:
    """All trials of a dataset as records, in frame order (validated; see module doc)."""
    view = open_trials(path, image_shape)
    table = view.read_columns(_table_keys(view))
    tops = view.read_images(TOP)
    sides = view.read_images(SIDE)
    return [trial_from_row(table, i, tops[i], sides[i]) for i in range(view.num_frames)]


def with_scores(src: Path, out_dir: Path, score: np.ndarray, label: np.ndarray) -> None:
    """A new dataset at `out_dir`: `src` with `grasp.score` = score and `grasp.label` = label.

    `score`, `label`: (N,) in frame-index order. Images are not re-encoded (their PNG bytes
    are copied by a pyarrow column swap); per-episode stats and meta/stats.json are updated;
    files that do not change are hard-linked.
    """
    from siamgrasp.datasets.rescore import rewrite_scores

    view = open_trials(src)
    score = np.asarray(score, dtype=np.float64).reshape(-1)
    label = np.asarray(label).reshape(-1)
    n = view.num_frames
    if score.shape != (n,) or label.shape != (n,):
        raise DatasetError(
            f"need {n} scores and labels for {src}, got {score.shape[0]} and {label.shape[0]}"
        )
    if not np.all(np.isfinite(score)):
        raise DatasetError(f"scores for {src} must be finite")
    if not np.all(np.isin(label, (LABEL_UNSCORED, LABEL_SAME, LABEL_DIFFERENT))):
        raise DatasetError(f"labels for {src} must be LABEL_* values (-1, 0, 1)")
    values = {SCORE: score.astype(np.float32), LABEL: label.astype(np.int64)}
    rewrite_scores(view, Path(out_dir), values)
