"""The paper's claims at a size that runs on 2 CPU cores: proposed vs baseline (Table II, Fig. 4).

Runs `siamgrasp.pipeline.compare.compare` with a reduced loop (fewer scenes, iterations and
evaluation trials than the `paper` preset: see SETTINGS) and writes, under --out:
compare.json (final condition-(1)/(2) rates, mean and 95% interval over seeds), table2.md,
fig4_compare.png and compare_events.jsonl. The paper preset itself is
`siamgrasp compare --preset paper --objects cylinder,pen,scissors,ladle,rice_paddle --seeds 5`.

    .venv/bin/python benchmarks/bench_compare.py [--seeds 2] [--optima center]
"""

import argparse
import dataclasses
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from siamgrasp.models.siamese import SiameseConfig
from siamgrasp.pipeline.compare import compare, parse_designs
from siamgrasp.pipeline.run_config import PAPER

# Algorithm 1 at 1/6 of the paper's scenes and 1/2 of its SSD iterations per scene.
SETTINGS = dataclasses.replace(
    PAPER,
    n_env=8,
    ssd_iterations_per_scene=100,
    eval_every=4,
    eval_trials_per_setup=6,
    schedule="pipelined",
    sn=SiameseConfig(train_steps=50),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/compare"))
    parser.add_argument("--objects", default="cylinder")
    parser.add_argument("--optima", default="center")
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    reused = (args.out / "runs").exists()  # finished stages are reused: wall_s is then small
    started = time.perf_counter()
    summary = compare(
        args.out / "runs",
        SETTINGS,
        designs=parse_designs(args.objects, args.optima),
        seeds=range(args.seeds),
    )
    record = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "settings": dataclasses.asdict(SETTINGS) | {"seeds": args.seeds},
        "wall_s": round(time.perf_counter() - started, 1),
        "reused_existing_runs": reused,
        "summary": summary,
    }
    for name in ("table2.md", "fig4_compare.png", "compare.json", "compare_events.jsonl"):
        (args.out / name).write_bytes((args.out / "runs" / name).read_bytes())
    (args.out / "bench_compare.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
