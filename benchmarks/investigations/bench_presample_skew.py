"""How S sees a skew at the end designs when sub-optimal pre-samples are turned, on a run.

A finished proposed run pays a 10 deg grasp at an end design nearly as the design
(bench_end_bias.py's `sn_by_skew`): its pre-samples show the SN places 2-8 cm off as "not
this", never a turned grasp. This replays the SN's half of such a run with pre-samples made
in the run's own world at each `PresampleConfig.suboptimal_skew_share`: a fresh SN, updated
scene by scene on the run's own trials exactly as the loop updates it (`train_sn` on each
collect stage's version, the run's seed and SN settings). Per share it records the teaching
signal's calibrated count threshold, S of the run's successful trials by angle error among
those within 1 cm (what the SSD would be taught), and `sn_by_skew` (S at the design and 1 cm
either side, by skew, on fresh grasps). The SSD is not retrained: this measures S on the
loop's own trial distribution, not the loop's answer to it.

    .venv/bin/python -m benchmarks.investigations.bench_presample_skew --base runs/paper_soft \
        [--designs left,right] [--shares 0,0.5] [--out ...json]
"""

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import band_means, machine_record
from benchmarks.investigations.bench_end_bias import probe_sn, recorded_world
from siamgrasp.datasets import RunStore, read_side_images, read_trial_table
from siamgrasp.datasets.features import ANGLE_ERROR, POSITION_ERROR, SUCCESS
from siamgrasp.models.grasp_score import ScoreConfig
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.sn_training import score_images
from siamgrasp.pipeline.presample import presample
from siamgrasp.pipeline.run_config import preset
from siamgrasp.pipeline.score import load_presample_set, train_sn
from siamgrasp.pipeline.threads import pin_process_threads
from siamgrasp.robot import STRICT_POSITION_CM
from siamgrasp.sim import PickingWorld

PRESET = "paper"  # the runs this replays were made at it
NORM = "clip"  # Eq. 6's norm those runs used


def replay_sn(source: RunStore, work: Path, world, share: float, seed: int) -> RunStore:
    """Pre-samples at `share` in `world`, then the SN updated per scene on `source`'s trials."""
    config = preset(PRESET)
    store = RunStore(work)
    quiet = lambda _line: None  # noqa: E731
    presamples = dataclasses.replace(config.presample, suboptimal_skew_share=share)
    pre = presample(store, seed=seed, config=presamples, world=world, log=quiet).version
    sn = None
    for trials in source.versions("trials"):
        if trials.stage == "collect":  # the version each scene's SN update was handed
            sn = train_sn(
                store,
                seed=seed,
                config=config.sn,
                trials=trials,
                presamples=pre,
                previous=sn,
                redo=False,
                log=quiet,
            ).version
    return store


def s_of_run_trials(store: RunStore, trials_path: Path) -> dict:
    """Mean S (the replayed SN's, NORM) of the run's successful trials within 1 cm, by angle."""
    net, config, _ = load_siamese(store.latest("sn", kind="checkpoint").path)
    pre = load_presample_set(store.latest("presamples"))
    table = read_trial_table(trials_path)
    near = np.flatnonzero(
        table[SUCCESS].astype(bool) & (table[POSITION_ERROR] < STRICT_POSITION_CM)
    )
    sides = read_side_images(trials_path, near)
    scores, _ = score_images(
        net, sides, pre.optimum_images, config, ScoreConfig(norm=NORM), pre.optimum_groups
    )
    angle = table[ANGLE_ERROR][near]
    return band_means(scores, angle, np.ones(len(near), dtype=bool))


def measure(root: Path, share: float, seed: int, work: Path) -> dict:
    source = RunStore(root)
    world_config = recorded_world(root)
    started = time.perf_counter()
    store = replay_sn(source, work, world_config, share, seed)
    _, _, teaching = load_siamese(store.latest("sn", kind="checkpoint").path)
    final_trials = source.versions("trials")[-1].path
    return {
        "teaching": teaching.to_dict(),
        "run_trials_within_1cm_S_by_angle": s_of_run_trials(store, final_trials),
        "sn_by_skew": probe_sn(PickingWorld(world_config), work, NORM),
        "seconds": round(time.perf_counter() - started, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True)
    parser.add_argument("--designs", default="left,right")
    parser.add_argument("--shares", default="0,0.5")
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (its root's seedN)")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/bench_presample_skew.json")
    )
    args = parser.parse_args()
    pin_process_threads()
    settings = {"base": str(args.base), "preset": PRESET, "norm": NORM, "seed": args.seed}
    # Each (design, share) is written as it is measured, into the record of the same settings
    # already at `out`: one row costs minutes, so a record can be gathered over several calls.
    record = json.loads(args.out.read_text()) if args.out.exists() else {}
    if record.get("settings") != settings:
        record = {"settings": settings, "machines": [], "designs": {}}
    machine = machine_record()
    record["machines"].append(machine)
    for design in args.designs.split(","):
        root = args.base / f"cylinder-{design}" / "proposed" / f"seed{args.seed}"
        rows = record["designs"].setdefault(design, {})
        for share in (float(s) for s in args.shares.split(",")):
            with tempfile.TemporaryDirectory(prefix="bench-presample-skew-") as work:
                rows[f"share_{share:g}"] = measure(root, share, args.seed, Path(work))
            machine["load_average_at_end"] = os.getloadavg()
            args.out.write_text(json.dumps(record, indent=2) + "\n")
            print(design, share, json.dumps(rows[f"share_{share:g}"]), flush=True)


if __name__ == "__main__":
    main()
