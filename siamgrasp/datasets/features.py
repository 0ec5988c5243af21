"""The LeRobot feature dictionaries of siamgrasp's datasets, and records <-> frames.

Trials: one episode per scene, one frame per grasp trial (fps = 1, so a frame's timestamp is
its trial's order in the scene). Pre-samples: one episode, one frame per pre-sample.

Dtype mapping (all checked to load through LeRobot 0.6.1):
- images: LeRobot `image` (lossless PNG bytes inside the data parquet), (H, W, 3) uint8 RGB;
- flags (`grasp.success`, `sim.strict`, `sim.known`, `presample.optimal`): `bool`;
- indices and labels: `int64`; every real number: `float32` (vectors and scalars alike).
  So a float read back equals `float(np.float32(x))` of the one written; `stored_trial`
  gives that rounded form of a record, to compare records with what a dataset holds.
- `sim.known` is False for a trial without simulator truth (a real robot, `sim=None`); its
  other `sim.` values are then 0 (and `sim.object_index` -1) so stats stay finite.
"""

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from siamgrasp.datasets.records import PresampleRecord, SimTruth, TrialRecord
from siamgrasp.errors import DatasetError

DEFAULT_IMAGE_SHAPE = (300, 300, 3)  # (H, W, C) of both cameras (300x300, WorldConfig)

# Columns LeRobot adds to every frame itself; a trial's scene is its episode.
EPISODE_INDEX = "episode_index"
LEROBOT_DEFAULT_KEYS = ("timestamp", "frame_index", EPISODE_INDEX, "index", "task_index")

TOP = "observation.images.top"
SIDE = "observation.images.side"
SCORE = "grasp.score"
LABEL = "grasp.label"
# The other columns' names, for the code that reads tables (one spelling each).
BOX = "grasp.box"
POSE = "grasp.pose"
SUCCESS = "grasp.success"
WIDTH = "grasp.width"
SOURCE = "grasp.source"
N_OBJECTS = "scene.n_objects"
TRIAL_INDEX = "scene.trial_index"
POSITION_ERROR = "sim.position_error_cm"
ANGLE_ERROR = "sim.angle_error_deg"
STRICT = "sim.strict"
OBJECT_INDEX = "sim.object_index"
OPTIMUM_POSE = "sim.optimum_pose"
HELD_POSITION_ERROR = "sim.held_position_error_cm"
HELD_ANGLE_ERROR = "sim.held_angle_error_deg"

_IMAGE_NAMES = ["height", "width", "channel"]
_POSE_NAMES = ("x", "y", "theta")
_BOX_NAMES = ("cx", "cy", "w", "h", "theta")  # pixels, rad (image)


def _image(shape: tuple[int, int, int]) -> dict[str, Any]:
    return {"dtype": "image", "shape": tuple(shape), "names": list(_IMAGE_NAMES)}


def _value(dtype: str, names: list[str] | None = None) -> dict[str, Any]:
    if names is None:
        return {"dtype": dtype, "shape": (1,), "names": None}
    return {"dtype": dtype, "shape": (len(names),), "names": list(names)}


@dataclass(frozen=True)
class Column:
    """One non-image column of a trials dataset: its feature and the record field it holds."""

    key: str  # the LeRobot feature name
    dtype: str  # "float32", "int64" or "bool"
    field: str  # the TrialRecord attribute, or "sim.<attribute>" of its SimTruth
    names: tuple[str, ...] | None = None  # a vector column's entry names (None: a scalar)
    filler: Any = None  # a sim column's value for a trial without simulator truth

    @property
    def in_sim(self) -> bool:
        return self.field.startswith("sim.")


# The trial schema, declared once: the features, frames, rows and rounding below derive from
# it (image1 / image2 are the two image features; `sim.known` says whether `sim` exists).
TRIAL_COLUMNS = (
    Column(BOX, "float32", "box", _BOX_NAMES),
    Column(POSE, "float32", "pose", _POSE_NAMES),  # table frame, metres and radians
    Column(SUCCESS, "bool", "success"),
    Column(WIDTH, "float32", "width"),  # finger opening after the lift (m)
    Column(SCORE, "float32", "score"),  # S, Eq. 6
    Column(LABEL, "int64", "label"),  # y: LABEL_UNSCORED / LABEL_SAME / LABEL_DIFFERENT
    Column(SOURCE, "int64", "source"),  # SOURCE_RANDOM / SOURCE_SSD
    Column(N_OBJECTS, "int64", "n_objects"),  # K
    Column(TRIAL_INDEX, "int64", "trial_index"),
    Column(POSITION_ERROR, "float32", "sim.position_error_cm", filler=0.0),
    Column(ANGLE_ERROR, "float32", "sim.angle_error_deg", filler=0.0),
    Column(STRICT, "bool", "sim.strict", filler=False),  # condition (1)
    Column(OBJECT_INDEX, "int64", "sim.object_index", filler=-1),
    Column(OPTIMUM_POSE, "float32", "sim.optimum_pose", _POSE_NAMES, (0.0, 0.0, 0.0)),
    Column(HELD_POSITION_ERROR, "float32", "sim.held_position_error_cm", filler=-1.0),
    Column(HELD_ANGLE_ERROR, "float32", "sim.held_angle_error_deg", filler=-1.0),
)
SIM_KNOWN = "sim.known"  # False: no simulator truth (the sim.* columns hold their fillers)
_IMAGES = ((TOP, "image_top"), (SIDE, "image_side"))  # image1, image2 (zeros on failure)


def trial_features(image_shape: tuple[int, int, int] = DEFAULT_IMAGE_SHAPE) -> dict[str, dict]:
    """The LeRobot `features` dict of a trials dataset (without LeRobot's default columns)."""
    check_image_shape(image_shape)
    features = {key: _image(image_shape) for key, _ in _IMAGES}
    for column in TRIAL_COLUMNS:
        if column.in_sim and SIM_KNOWN not in features:
            features[SIM_KNOWN] = _value("bool")
        features[column.key] = _value(column.dtype, column.names)
    return features


# The name the issue uses; the same function.
TRIAL_FEATURES = trial_features


def presample_features(
    image_shape: tuple[int, int, int] = DEFAULT_IMAGE_SHAPE, with_image1: bool = False
) -> dict[str, dict]:
    """The LeRobot `features` dict of a pre-samples dataset; `with_image1` adds camera 1's
    image and the grasp box (a pre-sample recorded for D1). Without them the columns and
    content hashes are those of every pre-samples dataset made before they existed."""
    check_image_shape(image_shape)
    features = {
        SIDE: _image(image_shape),
        "grasp.pose": _value("float32", _POSE_NAMES),
        "presample.index": _value("int64"),
        "presample.optimal": _value("bool"),
        "presample.offset_cm": _value("float32"),
        "presample.extra": _value("string"),  # PresampleRecord.extra as JSON (sorted keys)
    }
    if with_image1:
        features |= {TOP: _image(image_shape), BOX: _value("float32", _BOX_NAMES)}
    return features


def check_image_shape(image_shape: tuple[int, ...]) -> None:
    shape = tuple(image_shape)
    if len(shape) != 3 or shape[2] != 3 or min(shape) <= 0:
        raise DatasetError(f"image shape must be (H, W, 3) with H, W > 0, got {shape}")


def check_record_images(
    record: object, names: Sequence[str], image_shape: tuple[int, ...], where: str
) -> None:
    """Each image attribute `names` of a record to be written is uint8 of `image_shape`."""
    for name in names:
        image = np.asarray(getattr(record, name))
        if image.dtype != np.uint8 or image.shape != tuple(image_shape):
            raise DatasetError(
                f"{name} {image.dtype} image of shape {image.shape}, "
                f"expected uint8 of shape {tuple(image_shape)} for {where}"
            )


def image_keys(features: dict[str, dict]) -> list[str]:
    return [key for key, ft in features.items() if ft["dtype"] == "image"]


def _f32(value: float) -> np.ndarray:
    return np.array([value], dtype=np.float32)


def _i64(value: int) -> np.ndarray:
    return np.array([value], dtype=np.int64)


def _flag(value: bool) -> np.ndarray:
    return np.array([bool(value)], dtype=bool)


def trial_frame(record: TrialRecord) -> dict[str, np.ndarray]:
    """The LeRobot frame (feature name -> value) of one trial; `task` is added by the writer."""
    frame = {key: np.ascontiguousarray(getattr(record, field)) for key, field in _IMAGES}
    frame[SIM_KNOWN] = _flag(record.sim is not None)
    for column in TRIAL_COLUMNS:
        value = _field_value(record, column)
        if column.names is None:
            frame[column.key] = np.array([value], dtype=_DTYPES[column.dtype][0])
        else:
            frame[column.key] = np.asarray(value, dtype=_DTYPES[column.dtype][0])
    return frame


def trial_from_row(table: dict[str, np.ndarray], i: int, top: np.ndarray, side: np.ndarray):
    """Row `i` of a trials table (as read back) as a TrialRecord."""
    fields: dict[str, Any] = {}
    sim: dict[str, Any] = {}
    for column in TRIAL_COLUMNS:
        value = _python(table[column.key][i], column)
        if column.in_sim:
            sim[column.field.removeprefix("sim.")] = value
        else:
            fields[column.field] = value
    known = bool(table[SIM_KNOWN][i])
    return TrialRecord(
        scene_index=int(table[EPISODE_INDEX][i]),
        image_top=top,
        image_side=side,
        sim=SimTruth(**sim) if known else None,
        **fields,
    )


# A column dtype: how a frame stores its values, and the Python type a record field holds.
_DTYPES = {"float32": (np.float32, float), "int64": (np.int64, int), "bool": (bool, bool)}


def _field_value(record: TrialRecord, column: Column) -> Any:
    if not column.in_sim:
        return getattr(record, column.field)
    if record.sim is None:
        return column.filler
    return getattr(record.sim, column.field.removeprefix("sim."))


def _python(value: Any, column: Column) -> Any:
    """A stored value as the record field holds it (floats, ints, bools; tuples of floats)."""
    if column.names is not None:
        return _floats(value)
    return _DTYPES[column.dtype][1](value)


def _floats(row: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in row)


# The pre-sample's design group is stored in `presample.extra` under this key, and only when
# it is not 0: a one-group cell's pre-samples keep the columns and content hashes they had
# before groups existed, and reading an older dataset gives group 0.
PRESAMPLE_GROUP_KEY = "group"


def presample_frame(record: PresampleRecord) -> dict[str, Any]:
    extra = {str(k): float(v) for k, v in record.extra.items()}
    if PRESAMPLE_GROUP_KEY in extra:
        raise DatasetError(
            f"pre-sample {record.index}: extra may not use the key '{PRESAMPLE_GROUP_KEY}'"
        )
    if record.group != 0:
        extra[PRESAMPLE_GROUP_KEY] = float(record.group)
    frame = {
        SIDE: np.ascontiguousarray(record.image_side),
        "grasp.pose": np.asarray(record.pose, dtype=np.float32),
        "presample.index": _i64(record.index),
        "presample.optimal": _flag(record.optimal),
        "presample.offset_cm": _f32(record.offset_cm),
        "presample.extra": json.dumps(extra, sort_keys=True),
    }
    if record.image_top is not None:
        frame[TOP] = np.ascontiguousarray(record.image_top)
        frame[BOX] = np.asarray(record.box, dtype=np.float32)
    return frame


def presample_from_row(
    table: dict[str, np.ndarray], i: int, side: np.ndarray, top: np.ndarray | None = None
) -> PresampleRecord:
    extra = {k: float(v) for k, v in json.loads(str(table["presample.extra"][i])).items()}
    group = extra.pop(PRESAMPLE_GROUP_KEY, 0.0)
    if not (group.is_integer() and group >= 0):
        raise DatasetError(f"pre-sample row {i}: design group {group} is not an index")
    return PresampleRecord(
        index=int(table["presample.index"][i]),
        image_side=side,
        pose=_floats(table["grasp.pose"][i]),
        optimal=bool(table["presample.optimal"][i]),
        offset_cm=float(table["presample.offset_cm"][i]),
        extra=extra,
        group=int(group),
        image_top=top,
        box=_floats(table[BOX][i]) if top is not None else None,
    )


def stored_trial(record: TrialRecord, scene_index: int | None = None) -> TrialRecord:
    """`record` as a trials dataset gives it back (floats rounded to float32): its frame read
    as a one-row table. `scene_index` (when given) replaces the record's, as the dataset
    numbers episodes itself."""
    frame = trial_frame(record)
    row = {key: value[None] if value.shape != (1,) else value for key, value in frame.items()}
    row[EPISODE_INDEX] = np.array([record.scene_index if scene_index is None else scene_index])
    return trial_from_row(row, 0, record.image_top, record.image_side)


def trials_equal(a: TrialRecord, b: TrialRecord) -> bool:
    """Field-by-field equality, images compared by value (dataclass `==` cannot do arrays)."""
    images_equal = all(
        x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y)
        for x, y in ((a.image_top, b.image_top), (a.image_side, b.image_side))
    )
    rest = [f for f in a.__dataclass_fields__ if f not in ("image_top", "image_side")]
    return images_equal and all(getattr(a, f) == getattr(b, f) for f in rest)
