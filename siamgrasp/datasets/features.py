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
from typing import Any

import numpy as np

from siamgrasp.datasets.records import PresampleRecord, SimTruth, TrialRecord

DEFAULT_IMAGE_SHAPE = (300, 300, 3)  # (H, W, C) of both cameras (DESIGN: 300x300)

# Columns LeRobot adds to every frame itself.
LEROBOT_DEFAULT_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")

TOP = "observation.images.top"
SIDE = "observation.images.side"
SCORE = "grasp.score"
LABEL = "grasp.label"

_IMAGE_NAMES = ["height", "width", "channel"]
_POSE_NAMES = ["x", "y", "theta"]


def _image(shape: tuple[int, int, int]) -> dict[str, Any]:
    return {"dtype": "image", "shape": tuple(shape), "names": list(_IMAGE_NAMES)}


def _value(dtype: str, names: list[str] | None = None) -> dict[str, Any]:
    if names is None:
        return {"dtype": dtype, "shape": (1,), "names": None}
    return {"dtype": dtype, "shape": (len(names),), "names": list(names)}


def trial_features(image_shape: tuple[int, int, int] = DEFAULT_IMAGE_SHAPE) -> dict[str, dict]:
    """The LeRobot `features` dict of a trials dataset (without LeRobot's default columns)."""
    check_image_shape(image_shape)
    return {
        TOP: _image(image_shape),  # image1: camera 1 before the grasp
        SIDE: _image(image_shape),  # image2: camera 2 after the lift; zeros on failure
        "grasp.box": _value("float32", ["cx", "cy", "w", "h", "theta"]),  # pixels, rad
        "grasp.pose": _value("float32", _POSE_NAMES),  # table frame, metres and radians
        "grasp.success": _value("bool"),
        "grasp.width": _value("float32"),  # finger opening after the lift (m)
        SCORE: _value("float32"),  # S, Eq. 6
        LABEL: _value("int64"),  # y: LABEL_UNSCORED / LABEL_SAME / LABEL_DIFFERENT
        "grasp.source": _value("int64"),  # SOURCE_RANDOM / SOURCE_SSD
        "scene.n_objects": _value("int64"),  # K
        "scene.trial_index": _value("int64"),
        "sim.known": _value("bool"),  # False: no simulator truth (the sim.* below are fillers)
        "sim.position_error_cm": _value("float32"),
        "sim.angle_error_deg": _value("float32"),
        "sim.strict": _value("bool"),  # condition (1)
        "sim.object_index": _value("int64"),
        "sim.optimum_pose": _value("float32", _POSE_NAMES),
        "sim.held_position_error_cm": _value("float32"),  # -1: nothing held
        "sim.held_angle_error_deg": _value("float32"),  # -1: nothing held
    }


# The name the issue uses; the same function.
TRIAL_FEATURES = trial_features


def presample_features(image_shape: tuple[int, int, int] = DEFAULT_IMAGE_SHAPE) -> dict[str, dict]:
    """The LeRobot `features` dict of a pre-samples dataset."""
    check_image_shape(image_shape)
    return {
        SIDE: _image(image_shape),
        "grasp.pose": _value("float32", _POSE_NAMES),
        "presample.index": _value("int64"),
        "presample.optimal": _value("bool"),
        "presample.offset_cm": _value("float32"),
        "presample.extra": _value("string"),  # PresampleRecord.extra as JSON (sorted keys)
    }


def check_image_shape(image_shape: tuple[int, ...]) -> None:
    from siamgrasp.errors import DatasetError

    shape = tuple(image_shape)
    if len(shape) != 3 or shape[2] != 3 or min(shape) <= 0:
        raise DatasetError(f"image shape must be (H, W, 3) with H, W > 0, got {shape}")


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
    sim = record.sim
    return {
        TOP: np.ascontiguousarray(record.image_top),
        SIDE: np.ascontiguousarray(record.image_side),
        "grasp.box": np.asarray(record.box, dtype=np.float32),
        "grasp.pose": np.asarray(record.pose, dtype=np.float32),
        "grasp.success": _flag(record.success),
        "grasp.width": _f32(record.width),
        SCORE: _f32(record.score),
        LABEL: _i64(record.label),
        "grasp.source": _i64(record.source),
        "scene.n_objects": _i64(record.n_objects),
        "scene.trial_index": _i64(record.trial_index),
        "sim.known": _flag(sim is not None),
        "sim.position_error_cm": _f32(sim.position_error_cm if sim else 0.0),
        "sim.angle_error_deg": _f32(sim.angle_error_deg if sim else 0.0),
        "sim.strict": _flag(sim.strict if sim else False),
        "sim.object_index": _i64(sim.object_index if sim else -1),
        "sim.optimum_pose": np.asarray(sim.optimum_pose if sim else (0.0, 0.0, 0.0), np.float32),
        "sim.held_position_error_cm": _f32(sim.held_position_error_cm if sim else -1.0),
        "sim.held_angle_error_deg": _f32(sim.held_angle_error_deg if sim else -1.0),
    }


def _floats(row: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in row)


def trial_from_row(table: dict[str, np.ndarray], i: int, top: np.ndarray, side: np.ndarray):
    """Row `i` of a trials table (as read back) as a TrialRecord."""
    sim = None
    if bool(table["sim.known"][i]):
        sim = SimTruth(
            position_error_cm=float(table["sim.position_error_cm"][i]),
            angle_error_deg=float(table["sim.angle_error_deg"][i]),
            strict=bool(table["sim.strict"][i]),
            object_index=int(table["sim.object_index"][i]),
            optimum_pose=_floats(table["sim.optimum_pose"][i]),
            held_position_error_cm=float(table["sim.held_position_error_cm"][i]),
            held_angle_error_deg=float(table["sim.held_angle_error_deg"][i]),
        )
    return TrialRecord(
        scene_index=int(table["episode_index"][i]),
        trial_index=int(table["scene.trial_index"][i]),
        image_top=top,
        image_side=side,
        box=_floats(table["grasp.box"][i]),
        pose=_floats(table["grasp.pose"][i]),
        success=bool(table["grasp.success"][i]),
        width=float(table["grasp.width"][i]),
        n_objects=int(table["scene.n_objects"][i]),
        source=int(table["grasp.source"][i]),
        score=float(table[SCORE][i]),
        label=int(table[LABEL][i]),
        sim=sim,
    )


def presample_frame(record: PresampleRecord) -> dict[str, Any]:
    extra = {str(k): float(v) for k, v in record.extra.items()}
    return {
        SIDE: np.ascontiguousarray(record.image_side),
        "grasp.pose": np.asarray(record.pose, dtype=np.float32),
        "presample.index": _i64(record.index),
        "presample.optimal": _flag(record.optimal),
        "presample.offset_cm": _f32(record.offset_cm),
        "presample.extra": json.dumps(extra, sort_keys=True),
    }


def presample_from_row(table: dict[str, np.ndarray], i: int, side: np.ndarray) -> PresampleRecord:
    return PresampleRecord(
        index=int(table["presample.index"][i]),
        image_side=side,
        pose=_floats(table["grasp.pose"][i]),
        optimal=bool(table["presample.optimal"][i]),
        offset_cm=float(table["presample.offset_cm"][i]),
        extra={k: float(v) for k, v in json.loads(str(table["presample.extra"][i])).items()},
    )


def _r32(value: float) -> float:
    return float(np.float32(value))


def stored_trial(record: TrialRecord, scene_index: int | None = None) -> TrialRecord:
    """`record` as a trials dataset gives it back: floats rounded to float32.

    `scene_index` (when given) replaces the record's, as the dataset numbers episodes itself.
    """
    sim = record.sim
    if sim is not None:
        sim = SimTruth(
            position_error_cm=_r32(sim.position_error_cm),
            angle_error_deg=_r32(sim.angle_error_deg),
            strict=bool(sim.strict),
            object_index=int(sim.object_index),
            optimum_pose=tuple(_r32(v) for v in sim.optimum_pose),
            held_position_error_cm=_r32(sim.held_position_error_cm),
            held_angle_error_deg=_r32(sim.held_angle_error_deg),
        )
    return TrialRecord(
        scene_index=record.scene_index if scene_index is None else scene_index,
        trial_index=int(record.trial_index),
        image_top=record.image_top,
        image_side=record.image_side,
        box=tuple(_r32(v) for v in record.box),
        pose=tuple(_r32(v) for v in record.pose),
        success=bool(record.success),
        width=_r32(record.width),
        n_objects=int(record.n_objects),
        source=int(record.source),
        score=_r32(record.score),
        label=int(record.label),
        sim=sim,
    )


def trials_equal(a: TrialRecord, b: TrialRecord) -> bool:
    """Field-by-field equality, images compared by value (dataclass `==` cannot do arrays)."""
    images_equal = all(
        x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y)
        for x, y in ((a.image_top, b.image_top), (a.image_side, b.image_side))
    )
    rest = [f for f in a.__dataclass_fields__ if f not in ("image_top", "image_side")]
    return images_equal and all(getattr(a, f) == getattr(b, f) for f in rest)
