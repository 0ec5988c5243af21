"""Synthetic trials for the dataset tests and benchmark: camera-like images, varied records.

Images are drawn with OpenCV (a shaded table, a textured patch, a few coloured objects), so
their PNGs have realistic sizes; constant arrays would compress to almost nothing.
"""

import cv2
import numpy as np

from siamgrasp.datasets.records import (
    LABEL_DIFFERENT,
    LABEL_SAME,
    LABEL_UNSCORED,
    SOURCE_RANDOM,
    SOURCE_SSD,
    PresampleRecord,
    SimTruth,
    TrialRecord,
)


def synthetic_image(rng: np.random.Generator, shape=(300, 300, 3)) -> np.ndarray:
    """A (H, W, 3) uint8 RGB scene: gradient table, wood-like texture, 1-5 objects."""
    h, w, _ = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = rng.uniform(60, 200, size=3).astype(np.float32)
    tilt = rng.uniform(-0.25, 0.25, size=(2, 3)).astype(np.float32)
    image = base + yy[..., None] * tilt[0] + xx[..., None] * tilt[1]
    grain = np.sin(yy / rng.uniform(2.0, 6.0) + np.sin(xx / 17.0) * 3.0) * 6.0
    image += grain[..., None]
    image += rng.normal(0.0, 1.5, size=shape).astype(np.float32)  # sensor-like noise
    image = np.clip(image, 0, 255).astype(np.uint8)
    for _ in range(int(rng.integers(1, 6))):
        color = tuple(int(c) for c in rng.integers(0, 256, size=3))
        center = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        axes = (int(rng.integers(5, w // 4)), int(rng.integers(3, h // 8)))
        angle = float(rng.uniform(0, 180))
        cv2.ellipse(image, center, axes, angle, 0, 360, color, -1, lineType=cv2.LINE_AA)
        cv2.ellipse(image, center, axes, angle, 0, 360, (20, 20, 20), 1, lineType=cv2.LINE_AA)
    return image


def synthetic_trial(
    rng: np.random.Generator, scene: int, trial: int, shape=(300, 300, 3), with_sim=True
) -> TrialRecord:
    """One trial; about a third fail (blank image2, unscored)."""
    success = bool(rng.random() > 0.35)
    side = synthetic_image(rng, shape) if success else np.zeros(shape, np.uint8)
    label = int(rng.choice([LABEL_SAME, LABEL_DIFFERENT])) if success else LABEL_UNSCORED
    sim = None
    if with_sim:
        sim = SimTruth(
            position_error_cm=float(rng.uniform(0, 6)),
            angle_error_deg=float(rng.uniform(0, 90)),
            strict=bool(success and rng.random() > 0.5),
            object_index=int(rng.integers(-1, 5)),
            optimum_pose=tuple(float(v) for v in rng.uniform(-0.3, 0.3, size=3)),
        )
    return TrialRecord(
        scene_index=scene,
        trial_index=trial,
        image_top=synthetic_image(rng, shape),
        image_side=side,
        box=tuple(float(v) for v in rng.uniform(0, shape[0], size=5)),
        pose=tuple(float(v) for v in rng.uniform(-0.3, 0.3, size=3)),
        success=success,
        width=float(rng.uniform(0.0, 0.08)) if success else 0.0,
        n_objects=int(rng.integers(1, 6)),
        source=int(rng.choice([SOURCE_RANDOM, SOURCE_SSD])),
        score=float(rng.uniform(0, 1)) if success else 0.0,
        label=label,
        sim=sim,
    )


def synthetic_scenes(
    seed: int, sizes: list[int], first_scene: int = 0, shape=(300, 300, 3)
) -> list[list[TrialRecord]]:
    """Scenes of the given numbers of trials (deterministic in `seed`)."""
    rng = np.random.default_rng(seed)
    return [
        [
            synthetic_trial(rng, first_scene + s, t, shape, with_sim=(s + t) % 4 != 3)
            for t in range(n)
        ]
        for s, n in enumerate(sizes)
    ]


def synthetic_presamples(seed: int, n: int, shape=(300, 300, 3)) -> list[PresampleRecord]:
    rng = np.random.default_rng(seed)
    return [
        PresampleRecord(
            index=i,
            image_side=synthetic_image(rng, shape),
            pose=tuple(float(v) for v in rng.uniform(-0.3, 0.3, size=3)),
            optimal=i < n // 2,
            offset_cm=float(rng.uniform(-0.5, 0.5) if i < n // 2 else rng.uniform(2, 4)),
            extra={"droop_deg": float(rng.uniform(0, 40))} if i % 2 else {},
        )
        for i in range(n)
    ]
