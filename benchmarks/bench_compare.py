"""The paper's claims at the `medium` preset: proposed vs baseline (Table II, Fig. 4).

Runs `siamgrasp.pipeline.compare.compare` with the medium preset (20 scenes of 5 cylinders,
2,000 SSD iterations, the 100-trial evaluation) and writes, under --out: compare.json (final
figures per run with Wilson intervals, mean and 95% t interval over seeds), table2.md,
fig4_compare.png, compare_events.jsonl and bench_compare.json (machine, settings, wall time).
Finished runs are reused, so a second call only aggregates. The paper preset itself is
`siamgrasp compare --preset paper --objects cylinder,pen,scissors,ladle,rice_paddle --seeds 5`.

    .venv/bin/python -m benchmarks.bench_compare [--optima center] [--seeds 3] [--workers 2]
"""

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

from benchmarks.common import machine_record
from siamgrasp.pipeline.compare import compare, parse_designs
from siamgrasp.pipeline.run_config import MEDIUM


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/compare_medium/center")
    )
    parser.add_argument("--objects", default="cylinder")
    parser.add_argument("--optima", default="center")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    machine = machine_record()
    started = time.perf_counter()
    summary = compare(
        args.out,
        MEDIUM,
        designs=parse_designs(args.objects, args.optima),
        seeds=range(args.seeds),
        workers=args.workers,
    )
    record = {
        "machine": machine | {"load_average_at_end": os.getloadavg()},
        "settings": dataclasses.asdict(MEDIUM) | {"seeds": args.seeds, "workers": args.workers},
        "wall_s": round(time.perf_counter() - started, 1),
        "summary": summary,
    }
    (args.out / "bench_compare.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    print((args.out / "table2.md").read_text())


if __name__ == "__main__":
    main()
