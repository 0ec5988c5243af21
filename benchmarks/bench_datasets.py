"""Benchmark of siamgrasp.datasets on one core: adding trials, finalizing scenes, opening,
rescoring 1,000 trials (with_scores) against rewriting them from records.

    .venv/bin/python -m benchmarks.bench_datasets [--trials 1000] [--out FILE]

Writes JSON (default benchmarks/results/bench_datasets.json): machine, settings, figures.
Images are 300x300 synthetic camera-like scenes (tests/datasets/synthetic_trials.py), not
constant arrays, whose PNGs would be unrealistically small.
"""

import argparse
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

# A private datasets cache, before `datasets` is imported (it reads it then): opening a
# dataset copies it there, and a warm cache of earlier runs would time nothing. main()
# removes it; --help never creates it.
os.environ["HF_DATASETS_CACHE"] = str(Path(tempfile.gettempdir()) / f"bench-datasets-{os.getpid()}")

import numpy as np

from benchmarks.common import RESULTS, from_tests
from siamgrasp.datasets import (
    RunStore,
    TrialJournal,
    content_hash,
    read_trial_table,
    read_trials,
    trial_features,
    with_scores,
    write_trials,
)
from siamgrasp.datasets.features import trial_frame
from siamgrasp.datasets.lerobot_writer import _episode_buffer, lerobot_dataset_class

synthetic_scenes = from_tests("datasets/synthetic_trials").synthetic_scenes
CACHE = Path(os.environ["HF_DATASETS_CACHE"])
SHAPE = (300, 300, 3)
TASK = "pick the cylinder at its center grasp"


def pin_to_one_core() -> int:
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    import torch

    torch.set_num_threads(1)
    return core


def timed(fn, *args, **kwargs) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn(*args, **kwargs)
    return time.perf_counter() - start, result


def machine() -> dict:
    cpu = "unknown"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    import lerobot
    import pyarrow

    return {
        "cpu": cpu,
        "cores_visible": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "lerobot": getattr(lerobot, "__version__", "?"),
        "pyarrow": pyarrow.__version__,
    }


def dir_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def bench_add_and_finalize(work: Path, scenes: list, n_scenes: int) -> dict:
    """Per trial: journal append (fsync) + staging it for the dataset (write_trials' path:
    validate, PNG-encode both images); per scene: LeRobot save_episode + finalize. LeRobot's
    own add_frame (PIL PNG level 6) is timed on the same trials as a reference."""
    dataset_class = lerobot_dataset_class()
    from datasets.utils.logging import disable_progress_bar

    disable_progress_bar()
    journal = TrialJournal(work / "journal" / "bench.journal")
    append_s, stage_s, add_frame_s, finalize_s = [], [], [], []
    for i, scene in enumerate(scenes[:n_scenes]):
        features = trial_features(SHAPE)
        dataset = dataset_class.create(
            "siamgrasp/trials", fps=1, features=features, root=work / f"s{i}", use_videos=False
        )
        frames = []
        for record in scene:
            append_s.append(timed(journal.append, record)[0])
            seconds, frame = timed(trial_frame, record)
            stage_s.append(seconds + timed(_episode_buffer, dataset, [frame], TASK, work / "x")[0])
            shutil.rmtree(work / "x")
            frames.append(frame)
        buffer = _episode_buffer(dataset, frames, TASK, work / f"s{i}" / "images")
        start = time.perf_counter()
        dataset.save_episode(episode_data=buffer)
        dataset.finalize()
        finalize_s.append(time.perf_counter() - start)

        reference = dataset_class.create(
            "siamgrasp/trials", fps=1, features=features, root=work / f"r{i}", use_videos=False
        )
        for frame in frames:
            add_frame_s.append(timed(reference.add_frame, {**frame, "task": TASK})[0])
        reference.save_episode()
        reference.finalize()
    return {
        "journal_append_s_median": statistics.median(append_s),
        "stage_trial_for_dataset_s_median": statistics.median(stage_s),
        "add_one_trial_s_median (journal + stage)": statistics.median(
            a + b for a, b in zip(append_s, stage_s, strict=True)
        ),
        "reference_lerobot_add_frame_s_median (PIL PNG level 6)": statistics.median(add_frame_s),
        "finalize_scene_s_median (save_episode + finalize)": statistics.median(finalize_s),
        "trials_per_scene": len(scenes[0]),
        "journal_bytes_per_trial": round(journal.path.stat().st_size / len(append_s)),
        "trials_timed": len(append_s),
    }


def bench_scene_append(store: RunStore, base, scenes: list, repeats: int) -> dict:
    """write_trials(one scene, base=<1,000-trial version>) + publish, as collect would."""
    write_s, publish_s = [], []
    for scene in scenes[:repeats]:
        with store.stage_dir("dataset", "trials") as tmp:
            write_s.append(
                timed(write_trials, tmp, [scene], base=base.path, image_shape=SHAPE, task=TASK)[0]
            )
            seconds, _ = timed(
                store.publish,
                tmp,
                "dataset",
                "trials",
                {"stage": "bench", "inputs": [base], "seed": 0},
            )
            publish_s.append(seconds)
    return {
        "append_scene_to_base_s_median": statistics.median(write_s),
        "publish_s_median (hash of all decoded values + fsync)": statistics.median(publish_s),
        "repeats": repeats,
    }


def bench_open(path: Path) -> dict:
    dataset_class = lerobot_dataset_class()
    cold, dataset = timed(dataset_class, "siamgrasp/trials", root=path)
    warm, _ = timed(dataset_class, "siamgrasp/trials", root=path)
    frame_s, _ = timed(lambda: [dataset[i] for i in range(0, len(dataset), 10)])
    table_s, table = timed(read_trial_table, path)
    return {
        "lerobot_open_cold_s (Arrow copy into HF_DATASETS_CACHE)": cold,
        "lerobot_open_warm_s": warm,
        "lerobot_getitem_s_per_frame": frame_s / len(range(0, len(dataset), 10)),
        "read_trial_table_s": table_s,
        "read_trials_s (all records, images decoded)": timed(read_trials, path)[0],
        "content_hash_s": timed(content_hash, path)[0],
        "frames": len(table["index"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000, help="trials in the big dataset")
    parser.add_argument("--per-scene", type=int, default=5, help="trials per scene (episode)")
    parser.add_argument("--timed-scenes", type=int, default=6, help="scenes for add/finalize")
    parser.add_argument("--out", type=Path, default=RESULTS / "bench_datasets.json")
    args = parser.parse_args()
    core = pin_to_one_core()
    work = Path(tempfile.mkdtemp(prefix="bench-datasets-"))
    try:
        n_scenes = args.trials // args.per_scene
        scenes = synthetic_scenes(seed=0, sizes=[args.per_scene] * n_scenes, shape=SHAPE)
        extra = synthetic_scenes(1, [args.per_scene] * 3, first_scene=n_scenes, shape=SHAPE)
        results: dict = {
            "add_and_finalize": bench_add_and_finalize(work, scenes, args.timed_scenes)
        }

        store = RunStore(work / "run")
        with store.stage_dir("dataset", "trials") as tmp:
            rewrite_s, _ = timed(write_trials, tmp, scenes, image_shape=SHAPE, task=TASK)
            base = store.publish(tmp, "dataset", "trials", {"stage": "bench", "seed": 0})
        results["open_1000"] = bench_open(base.path)
        results["append_scene"] = bench_scene_append(store, base, extra, repeats=3)

        rng = np.random.default_rng(0)
        score = rng.uniform(0, 1, args.trials).astype(np.float32)
        label = rng.integers(0, 2, args.trials)
        with store.stage_dir("dataset", "trials") as tmp:
            rescore_s, _ = timed(with_scores, base.path, tmp, score, label)
            rescored = store.publish(tmp, "dataset", "trials", {"stage": "rescore", "seed": 0})
        results["new_version_all_S_changed"] = {
            "with_scores_s": rescore_s,
            "baseline_rewrite_from_records_s": rewrite_s,
            "speedup": rewrite_s / rescore_s,
            "dataset_mb": dir_bytes(base.path) / 1e6,
            "new_bytes_written_mb (not hard-linked)": sum(
                p.stat().st_size
                for p in rescored.path.rglob("*")
                if p.is_file() and p.stat().st_nlink == 1
            )
            / 1e6,
            "png_bytes_per_image": round(dir_bytes(base.path / "data") / (2 * args.trials)),
        }
        report = {
            "benchmark": "bench_datasets",
            "machine": {**machine(), "pinned_core": core},
            "settings": {
                "trials": args.trials,
                "trials_per_scene": args.per_scene,
                "image_shape": list(SHAPE),
                "OMP_NUM_THREADS": os.environ["OMP_NUM_THREADS"],
                "torch_threads": 1,
                "work_dir_fs": str(work),
            },
            "results": results,
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")
        print(json.dumps(report, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(CACHE, ignore_errors=True)


if __name__ == "__main__":
    main()
