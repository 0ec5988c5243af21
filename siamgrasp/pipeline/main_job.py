"""The main job (README's `make run`): Algorithm 1's online loop, then images to look at."""

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from siamgrasp.datasets import read_side_images, read_top_images, read_trial_table
from siamgrasp.datasets.features import SUCCESS
from siamgrasp.pipeline.run import RunState, run
from siamgrasp.pipeline.run_config import RunConfig
from siamgrasp.viz import live_stream, log_run, write_recording, write_report


def main_job(
    root: Path,
    config: RunConfig,
    *,
    seed: int,
    n_images: int = 4,
    live: bool = False,
    redo: bool = False,
    log: Callable[[str], None] = print,
) -> RunState:
    """Run Algorithm 1, then write images, the Rerun recording and the report.

    `live`: also show the run in a spawned Rerun viewer, refreshed after every scene;
    `redo`: rebuild every stage instead of reusing its version.
    """
    on_scene = None
    if live:
        stream = live_stream()

        def on_scene(_state: RunState) -> None:
            log_run(stream, Path(root))

    state = run(root, config, seed=seed, log=log, on_scene=on_scene, redo=redo)
    images = Path(root) / "images"
    export_trial_images(state.trials.path, images, n_images)
    table = read_trial_table(state.trials.path)
    success = table[SUCCESS].astype(bool)
    recording = write_recording(Path(root), Path(root) / "run.rrd")
    report = write_report(Path(root))
    log(
        f"{len(success)} trials, {int(success.sum())} successful; images in {images}; "
        f"Rerun recording {recording} (open it with `rerun {recording}`); report {report}"
    )
    return state


def export_trial_images(dataset: Path, out_dir: Path, n_images: int) -> list[Path]:
    """Camera-1 and camera-2 PNGs of the first successful trials (then of failures)."""
    table = read_trial_table(dataset)
    order = np.argsort(~table[SUCCESS].astype(bool), kind="stable")[:n_images]
    tops = read_top_images(dataset, order)
    sides = read_side_images(dataset, order)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for row, top, side in zip(order, tops, sides, strict=True):
        for camera, image in (("camera1", top), ("camera2", side)):
            path = out_dir / f"trial{int(row):04d}_{camera}.png"
            cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            written.append(path)
    return written
