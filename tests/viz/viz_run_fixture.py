"""A small but real run directory for the viz tests, built through the dataset API.

Two collect versions (scenes 0 and 1, three trials each), one score version that rewrites S
and y, six pre-samples, an untrained SN checkpoint and a metrics.jsonl. Images are 64x64
drawings: camera 1 shows a bar on a table, camera 2 the bar drooping by the grasp offset.
"""

import json
import math
from pathlib import Path

import cv2
import numpy as np

from siamgrasp.datasets import RunStore, VersionInfo, with_scores, write_presamples, write_trials
from siamgrasp.datasets.records import (
    LABEL_DIFFERENT,
    LABEL_SAME,
    LABEL_UNSCORED,
    SOURCE_RANDOM,
    PresampleRecord,
    SimTruth,
    TrialRecord,
)
from siamgrasp.models.siamese import SiameseConfig, SiameseNet, save_siamese
from siamgrasp.models.teaching import TeachingSignal

SHAPE = (64, 64, 3)
TASK = "pick the cylinder at its center grasp"
# Per trial: (scene, success, offset along the object in metres, box).
TRIALS = [
    (0, True, 0.002, (20.0, 30.0, 12.0, 4.0, 0.0)),
    (0, False, 0.0, (40.0, 12.0, 10.0, 6.0, math.pi / 6)),
    (0, True, 0.03, (32.0, 32.0, 16.0, 4.0, -math.pi / 4)),
    (1, True, -0.03, (10.0, 50.0, 12.0, 4.0, math.pi / 3)),
    (1, True, -0.004, (30.0, 20.0, 8.0, 4.0, 0.5)),
    (1, False, 0.0, (50.0, 40.0, 12.0, 4.0, -1.2)),
]
# S and y that the score version writes (failures stay 0 / unscored).
SCORES = [0.91, 0.0, 0.35, 0.22, 0.84, 0.0]
LABELS = [LABEL_SAME, LABEL_UNSCORED, LABEL_DIFFERENT, LABEL_DIFFERENT, LABEL_SAME, LABEL_UNSCORED]
METRICS = [
    {"event": "train", "model": "sn", "iteration": 10, "loss": 0.8, "parts": {"same": 0.5}},
    {"event": "train", "model": "ssd", "iteration": 50, "loss": 3.0, "parts": {"L_pos": 1.0}},
    {"event": "train", "model": "ssd", "iteration": 100, "loss": 2.0, "parts": {"L_pos": 0.7}},
    {
        "event": "eval",
        "method": "baseline",
        "scene": 0,
        "ssd_iterations": 50,
        "trials": 100,
        "cond1": 0.40,
        "cond2": 0.80,
        "object": "cylinder",
        "seed": 0,
    },
    {
        "event": "eval",
        "method": "proposed",
        "scene": 0,
        "ssd_iterations": 50,
        "trials": 100,
        "cond1": 0.50,
        "cond2": 0.82,
        "object": "cylinder",
        "seed": 0,
    },
    {
        "event": "eval",
        "method": "baseline",
        "scene": 1,
        "ssd_iterations": 100,
        "trials": 100,
        "cond1": 0.845,
        "cond2": 0.97,
        "object": "cylinder",
        "seed": 0,
    },
    {
        "event": "eval",
        "method": "proposed",
        "scene": 1,
        "ssd_iterations": 100,
        "trials": 100,
        "cond1": 0.945,
        "cond2": 0.98,
        "object": "cylinder",
        "seed": 0,
    },
    {"event": "something_new", "value": 1},
]


def top_image(seed: int, box: tuple) -> np.ndarray:
    rng = np.random.default_rng(seed)
    image = np.full(SHAPE, 170, np.uint8) + rng.integers(0, 20, SHAPE, dtype=np.uint8)
    cx, cy, _, _, theta = box
    rect = ((cx, cy), (30.0, 6.0), math.degrees(theta + math.pi / 2))
    cv2.fillPoly(image, [np.round(cv2.boxPoints(rect)).astype(np.int32)], (140, 90, 40))
    return image


def side_image(offset_m: float) -> np.ndarray:
    """The bar as camera 2 sees it: tilted by 8 degrees per cm of offset."""
    image = np.full(SHAPE, 230, np.uint8)
    angle = math.radians(8.0 * 100.0 * offset_m)
    end = (32 + 24 * math.cos(angle), 20 + 24 * math.sin(angle))
    start = (32 - 24 * math.cos(angle), 20 - 24 * math.sin(angle))
    cv2.line(image, tuple(round(v) for v in start), tuple(round(v) for v in end), (150, 90, 40), 5)
    return image


def trial(k: int, scene: int, success: bool, offset: float, box: tuple) -> TrialRecord:
    blank = np.zeros(SHAPE, np.uint8)
    return TrialRecord(
        scene_index=scene,
        trial_index=k % 3,
        image_top=top_image(k, box),
        image_side=side_image(offset) if success else blank,
        box=box,
        pose=(0.01 * k, offset, 0.0),
        success=success,
        width=0.03 if success else 0.0,
        n_objects=3 - k % 3,
        source=SOURCE_RANDOM,
        sim=SimTruth(
            position_error_cm=abs(offset) * 100.0,
            angle_error_deg=2.0,
            strict=success and abs(offset) <= 0.01,
            object_index=0,
            optimum_pose=(0.01 * k, 0.0, 0.0),  # closing axis along x: the object lies along y
        ),
    )


def presamples() -> list[PresampleRecord]:
    offsets = [0.0, 0.002, -0.002, 0.03, -0.03, 0.04]
    return [
        PresampleRecord(i, side_image(o), (0.0, o, 0.0), abs(o) < 0.01, 100.0 * o)
        for i, o in enumerate(offsets)
    ]


def _publish_trials(store: RunStore, scenes, base, provenance: dict, name="trials") -> VersionInfo:
    with store.stage_dir("dataset", name) as tmp:
        write_trials(tmp, scenes, base=base.path if base else None, image_shape=SHAPE, task=TASK)
        return store.publish(tmp, "dataset", name, provenance)


def _publish_presamples(store: RunStore) -> VersionInfo:
    with store.stage_dir("dataset", "presamples") as tmp:
        write_presamples(tmp, presamples(), image_shape=SHAPE, task=TASK)
        return store.publish(tmp, "dataset", "presamples", {"stage": "presample", "seed": 7})


def _publish_sn(store: RunStore, presample_version: VersionInfo) -> VersionInfo:
    cfg = SiameseConfig(input_size=32, fc_dims=(32, 10))
    with store.stage_dir("checkpoint", "sn") as tmp:
        save_siamese(tmp, SiameseNet(cfg, seed=3), cfg, TeachingSignal())
        provenance = {"stage": "score", "inputs": [presample_version], "seed": 3}
        return store.publish(tmp, "checkpoint", "sn", provenance)


def build_run(root: Path) -> dict[str, VersionInfo]:
    """The run directory; returns its versions by role."""
    store = RunStore(root)
    records = [trial(k, *row) for k, row in enumerate(TRIALS)]
    scene0 = [r for r in records if r.scene_index == 0]
    scene1 = [r for r in records if r.scene_index == 1]
    v1 = _publish_trials(store, [scene0], None, {"stage": "collect", "seed": 11})
    v2 = _publish_trials(store, [scene1], v1, {"stage": "collect", "inputs": [v1], "seed": 12})
    pre = _publish_presamples(store)
    sn = _publish_sn(store, pre)
    with store.stage_dir("dataset", "trials") as tmp:
        with_scores(v2.path, tmp, np.array(SCORES), np.array(LABELS))
        provenance = {"stage": "score", "inputs": [v2, pre, sn], "seed": 13}
        v3 = store.publish(tmp, "dataset", "trials", provenance)
    lines = [json.dumps(event) for event in METRICS]
    (Path(root) / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    return {"v1": v1, "v2": v2, "v3": v3, "presamples": pre, "sn": sn}


WORLD = {"world": {"object": "cylinder", "optimum": "left"}}  # as collect's config holds it


def _publish_ssd(store: RunStore, cfg, inputs: list, iterations: int) -> VersionInfo:
    from siamgrasp.models.ssd import build_ssd, save_ssd

    config = {"iterations": iterations, "baseline": False}
    with store.stage_dir("checkpoint", "ssd") as tmp:
        save_ssd(tmp, build_ssd(cfg, seed=5), cfg)
        provenance = {"stage": "train-ssd", "inputs": inputs, "config": config, "seed": 5}
        return store.publish(tmp, "checkpoint", "ssd", provenance)


def build_ssd_run(root: Path) -> dict[str, VersionInfo]:
    """trials@v1 (random) -> ssd@v1 (50 it.) -> ssd@v2 (+30 it.) -> trials@v2 (proposed by
    ssd@v2) and eval@v1 of ssd@v2, logged in metrics.jsonl as the evaluate stage logs it.

    The SSD is tiny and untrained; conf_threshold 0 makes every image yield candidates.
    """
    from siamgrasp.models.ssd import SSDConfig

    store = RunStore(root)
    cfg = SSDConfig.of(input_size=64, width=8, conf_threshold=0.0, max_candidates=3)
    records = [trial(k, *row) for k, row in enumerate(TRIALS)]
    scene0 = [r for r in records if r.scene_index == 0]
    scene1 = [r for r in records if r.scene_index == 1]
    v1 = _publish_trials(store, [scene0], None, {"stage": "collect", "config": WORLD, "seed": 21})
    ssd1 = _publish_ssd(store, cfg, [v1], 50)
    ssd2 = _publish_ssd(store, cfg, [v1, ssd1], 30)
    provenance = {"stage": "collect", "inputs": [v1, ssd2], "config": WORLD, "seed": 22}
    v2 = _publish_trials(store, [scene1], v1, provenance)
    provenance = {"stage": "evaluate", "inputs": [ssd2], "seed": 41}
    evaluation = _publish_trials(store, [scene0], None, provenance, name="eval")
    event = {
        "event": "eval",
        "ssd": ssd2.ref,
        "eval": evaluation.ref,
        "trials": 3,
        "cond1": 0.6,
        "cond2": 0.9,
    }
    (Path(root) / "metrics.jsonl").write_text(json.dumps(event) + "\n")
    return {"v1": v1, "v2": v2, "ssd1": ssd1, "ssd2": ssd2, "eval": evaluation}


def build_bare_run(root: Path) -> VersionInfo:
    """Only one collect version: no pre-samples, no SN, no metrics.jsonl."""
    scene0 = [trial(k, *row) for k, row in enumerate(TRIALS) if row[0] == 0]
    return _publish_trials(RunStore(root), [scene0], None, {"stage": "collect", "seed": 31})
