"""The main job (README's `make run`): pre-samples, a short collection, and images to look at.

Later stages (SN scoring, SSD training, the online loop of Algorithm 1) extend this job.
"""

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from siamgrasp.datasets import RunStore, read_side_images, read_top_images, read_trial_table
from siamgrasp.pipeline.collect import TRIALS, CollectConfig, collect
from siamgrasp.pipeline.presample import PresampleConfig, presample
from siamgrasp.sim import WorldConfig


def main_job(
    root: Path,
    *,
    seed: int,
    world: WorldConfig,
    episodes: int,
    n_obj: int,
    redo: bool = False,
    n_images: int = 4,
    log: Callable[[str], None] = print,
) -> list[Path]:
    store = RunStore(root)
    presample(store, seed=seed, config=PresampleConfig(world=world), redo=redo, log=log)
    config = CollectConfig(n_obj=n_obj, world=world)
    result = collect(
        store,
        episodes=episodes,
        seed=seed,
        config=config,
        base=store.latest(TRIALS),
        redo=redo,
        log=log,
    )
    written = export_trial_images(result.version.path, Path(root) / "images", n_images)
    table = read_trial_table(result.version.path)
    success = table["grasp.success"].astype(bool)
    strict = table["sim.strict"].astype(bool)
    log(
        f"{len(success)} trials, {int(success.sum())} successful, {int(strict.sum())} at the "
        f"optimum (condition 1); images in {Path(root) / 'images'}"
    )
    return written


def export_trial_images(dataset: Path, out_dir: Path, n_images: int) -> list[Path]:
    """Camera-1 and camera-2 PNGs of the first successful trials (then of failures)."""
    table = read_trial_table(dataset)
    order = np.argsort(~table["grasp.success"].astype(bool), kind="stable")[:n_images]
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
