"""The measurements of issue 10 as one queue on N worker processes (one core each).

Jobs, most important first: the online rungs R11 / R5 of the ladder (which are the medium
compare's seed-0 runs: proposed with the pre-samples in D1, and the baseline), the other medium
seed runs of the centre design, the left / right designs, the offline rungs, then a random
policy of +-10 deg instead of +-45 deg (an ablation of d_rand's angle spread). Every job is a
resumable, deterministic run; afterwards `bench_ladder.py` and `siamgrasp compare` (reusing
every finished stage) write the records.

    .venv/bin/python benchmarks/issue10_queue.py --workers 2
"""

import argparse
import dataclasses
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from bench_ladder import LadderSettings, run_rung

from siamgrasp.pipeline.compare import design_config, run_name
from siamgrasp.pipeline.executors import run_job
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.run_config import MEDIUM

RESULTS = Path(__file__).parent / "results"


def compare_job(
    root: Path, optimum: str, method: str, seed: int, spread_deg: float | None = None
) -> dict:
    config = design_config(MEDIUM, "cylinder", optimum, method, sequential=True)
    if spread_deg is not None:  # the random policy's angle spread (d_rand), an ablation
        config = dataclasses.replace(config, policy=RandomPolicyConfig(angle_spread_deg=spread_deg))
    started = time.perf_counter()
    run_job(root / run_name("cylinder", optimum, method, seed), config, seed)
    return {"wall_s": round(time.perf_counter() - started, 1)}


def ladder_job(rung: str, runs: Path, online_root: Path) -> dict:
    started = time.perf_counter()
    run_rung(rung, runs / rung, LadderSettings(), online_root)
    return {"wall_s": round(time.perf_counter() - started, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    centre = RESULTS / "compare_medium" / "center"
    sides = RESULTS / "compare_medium" / "left_right"
    runs = RESULTS / "ladder_runs"
    jobs = [("ladder", r, runs, centre) for r in ("R11", "R5")]
    jobs += [("compare", centre, "center", m, s) for s in (1, 2) for m in ("proposed", "baseline")]
    jobs += [
        ("compare", sides, o, m, 0) for o in ("left", "right") for m in ("proposed", "baseline")
    ]
    jobs += [("ladder", r, runs, centre) for r in ("R0", "R1", "R2", "R3")]
    spread = RESULTS / "compare_medium" / "spread10"
    jobs += [("compare", spread, "center", m, 0, 10.0) for m in ("proposed", "baseline")]
    timings = {}
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        futures = {
            job: pool.submit(ladder_job if job[0] == "ladder" else compare_job, *job[1:])
            for job in jobs
        }
        for job, future in futures.items():
            timings[" ".join(str(p) for p in job)] = future.result()
            print(job, timings[" ".join(str(p) for p in job)], flush=True)
    (RESULTS / "issue10_queue_timings.json").write_text(json.dumps(timings, indent=2) + "\n")


if __name__ == "__main__":
    main()
