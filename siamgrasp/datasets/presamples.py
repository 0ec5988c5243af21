"""Pre-samples datasets (Algorithm 1, line 1): one episode, one frame per pre-sample."""

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from siamgrasp.datasets import lerobot_writer
from siamgrasp.datasets.features import (
    DEFAULT_IMAGE_SHAPE,
    SIDE,
    presample_features,
    presample_frame,
    presample_from_row,
)
from siamgrasp.datasets.layout import DatasetView, load_info, open_dataset
from siamgrasp.datasets.records import PresampleRecord
from siamgrasp.errors import DatasetError

PRESAMPLES_REPO_ID = "siamgrasp/presamples"


def write_presamples(
    out_dir: Path,
    records: Sequence[PresampleRecord],
    *,
    image_shape: tuple[int, int, int] = DEFAULT_IMAGE_SHAPE,
    task: str,
    repo_id: str = PRESAMPLES_REPO_ID,
) -> None:
    """Write the pre-samples as one episode at `out_dir` (absent or empty)."""
    out_dir = Path(out_dir)
    if not records:
        raise DatasetError(f"no pre-samples to write to {out_dir}")
    for record in records:
        image = np.asarray(record.image_side)
        if image.dtype != np.uint8 or image.shape != tuple(image_shape):
            raise DatasetError(
                f"pre-sample {record.index}: image_side {image.dtype} image of shape "
                f"{image.shape}, expected uint8 of shape {tuple(image_shape)} ({out_dir})"
            )
    frames = [presample_frame(record) for record in records]
    lerobot_writer.write_episodes(
        out_dir, presample_features(image_shape), [frames], task=task, repo_id=repo_id
    )


def open_presamples(path: Path, image_shape: tuple[int, int, int] | None = None) -> DatasetView:
    path = Path(path)
    if image_shape is None:
        feature = load_info(path)["features"].get(SIDE)
        if feature is None or feature.get("dtype") != "image":
            raise DatasetError(f"features do not match a pre-samples dataset (no {SIDE}) in {path}")
        image_shape = tuple(feature["shape"])
    return open_dataset(path, presample_features(image_shape))


def read_presamples(
    path: Path, image_shape: tuple[int, int, int] | None = None
) -> list[PresampleRecord]:
    """All pre-samples, in frame order (validated like trials)."""
    view = open_presamples(path, image_shape)
    keys = [k for k in presample_features(view.image_shape(SIDE)) if k != SIDE]
    table = view.read_columns(keys)
    sides = view.read_images(SIDE)
    return [presample_from_row(table, i, sides[i]) for i in range(view.num_frames)]
