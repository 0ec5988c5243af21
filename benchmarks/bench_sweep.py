"""Throughput of a sweep of short runs: 1 and 2 workers, local processes and Ray.

The same sweep (the `tiny` preset at --scenes scenes, cylinder centre, both methods, --seeds
seeds) runs in a fresh root per (executor, workers); each records runs per minute, and the
2-worker rate over the 1-worker rate is the speedup. The summaries must be equal (the figures
do not depend on the executor). Ray starts a local instance of `workers` CPUs, or joins
--ray-address (a cluster whose nodes all see --work: a shared filesystem).

    .venv/bin/python -m benchmarks.bench_sweep [--seeds 3] [--ray-address ray://head:10001]
"""

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from benchmarks.common import machine_record
from siamgrasp.pipeline.compare import compare
from siamgrasp.pipeline.run_config import preset


def sweep(root: Path, args: argparse.Namespace, executor: str, workers: int) -> dict:
    started = time.perf_counter()
    summary = compare(
        root,
        preset("tiny", n_env=args.scenes),
        designs=[("cylinder", "center")],
        seeds=range(args.seeds),
        workers=workers,
        executor=executor,
        ray_address=args.ray_address if executor == "ray" else None,
        log=lambda _line: None,
    )
    wall = time.perf_counter() - started
    runs = 2 * args.seeds
    return {
        "wall_s": round(wall, 1),
        "runs": runs,
        "runs_per_min": round(60 * runs / wall, 2),
    }, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--executors", default="local,ray")
    parser.add_argument("--ray-address", default=None)
    parser.add_argument("--work", type=Path, default=None, help="sweep roots (default: temp)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_sweep.json"))
    args = parser.parse_args()
    record = {
        "machine": machine_record(),
        "settings": {
            "preset": "tiny",
            "scenes": args.scenes,
            "seeds": args.seeds,
            "ray_address": args.ray_address,
        },
        "sweeps": {},
    }
    summaries = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        work = args.work or Path(tmp)
        for executor in args.executors.split(","):
            for workers in (1, 2):
                figures, summary = sweep(work / f"{executor}{workers}", args, executor, workers)
                record["sweeps"][f"{executor}, {workers} worker(s)"] = figures
                summaries.append(summary)
                print(executor, workers, figures, flush=True)
            one = record["sweeps"][f"{executor}, 1 worker(s)"]["runs_per_min"]
            two = record["sweeps"][f"{executor}, 2 worker(s)"]["runs_per_min"]
            record["sweeps"][f"{executor} speedup, 2 over 1"] = round(two / one, 3)
    record["same_summaries"] = all(s == summaries[0] for s in summaries)
    record["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
