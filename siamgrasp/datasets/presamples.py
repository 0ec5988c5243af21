"""Pre-samples datasets (Algorithm 1, line 1): one episode, one frame per pre-sample."""

from collections.abc import Sequence
from pathlib import Path

from siamgrasp.datasets import lerobot_writer
from siamgrasp.datasets.features import (
    DEFAULT_IMAGE_SHAPE,
    SIDE,
    TOP,
    check_record_images,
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
    with_image1 = records[0].image_top is not None
    names = ("image_side", "image_top") if with_image1 else ("image_side",)
    for record in records:
        if {record.image_top is not None, record.box is not None} != {with_image1}:
            raise DatasetError(
                f"pre-sample {record.index}: image1 and box must be recorded for every "
                f"pre-sample or for none ({out_dir})"
            )
        check_record_images(record, names, image_shape, f"pre-sample {record.index} ({out_dir})")
    frames = [presample_frame(record) for record in records]
    features = presample_features(image_shape, with_image1)
    lerobot_writer.write_episodes(out_dir, features, [frames], task=task, repo_id=repo_id)


def open_presamples(path: Path, image_shape: tuple[int, int, int] | None = None) -> DatasetView:
    path = Path(path)
    features = load_info(path)["features"]
    if image_shape is None:
        feature = features.get(SIDE)
        if feature is None or feature.get("dtype") != "image":
            raise DatasetError(f"features do not match a pre-samples dataset (no {SIDE}) in {path}")
        image_shape = tuple(feature["shape"])
    return open_dataset(path, presample_features(image_shape, TOP in features))


def read_presamples(
    path: Path, image_shape: tuple[int, int, int] | None = None
) -> list[PresampleRecord]:
    """All pre-samples, in frame order (validated like trials)."""
    view = open_presamples(path, image_shape)
    with_image1 = TOP in view.features
    keys = [
        k for k in presample_features(view.image_shape(SIDE), with_image1) if k not in (SIDE, TOP)
    ]
    table = view.read_columns(keys)
    sides = view.read_images(SIDE)
    tops = view.read_images(TOP) if with_image1 else [None] * view.num_frames
    return [presample_from_row(table, i, sides[i], tops[i]) for i in range(view.num_frames)]
