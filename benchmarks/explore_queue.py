"""The exploration ablation as one queue, most informative runs first.

`--preset` (default `medium`), +-10 deg random policy (d_rand's angle spread) and SSD
candidates tried displaced by up to +-1.5 cm (`policy.candidate_jitter_cm`, outside the
paper), cylinder designs (`--designs`, default right and left): the proposed method on
`--seeds` seeds per design (default 3), the baseline on `--baseline-seeds`. The runs sit
where `siamgrasp compare` puts them (ROOT/cylinder-<design>/<method>/seed<k>), each
resumable; at the end compare.json, table2.md and Fig. 4 are written for every run there,
exactly as `compare` writes them.

    .venv/bin/python benchmarks/explore_queue.py --workers 2 [--baseline-seeds 1] [--root R]
    .venv/bin/python benchmarks/explore_queue.py --preset paper --designs center,left --seeds 1 \
        --baseline-seeds 0 --root benchmarks/results/compare_paper/explore
"""

import argparse
import dataclasses
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from siamgrasp.pipeline.compare import design_config, run_name, write_comparison
from siamgrasp.pipeline.executors import run_jobs
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.run_config import PRESETS, RunConfig

ROOT = Path(__file__).parent / "results" / "compare_medium" / "explore"
POLICY = RandomPolicyConfig(angle_spread_deg=10.0, candidate_jitter_cm=1.5)


def job(
    root: Path, preset: RunConfig, design: str, method: str, seed: int
) -> tuple[Path, object, int]:
    base = dataclasses.replace(preset, policy=POLICY)
    config = design_config(base, "cylinder", design, method, sequential=True)
    return root / run_name("cylinder", design, method, seed), config, seed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--preset", choices=sorted(PRESETS), default="medium")
    parser.add_argument("--seeds", type=int, default=3, help="seeds of the proposed method")
    parser.add_argument("--baseline-seeds", type=int, default=1)
    parser.add_argument("--root", type=Path, default=ROOT)
    parser.add_argument("--designs", default="right,left", help="cylinder designs, in order")
    args = parser.parse_args()
    designs = args.designs.split(",")
    order = [(d, "proposed", s) for d in designs for s in range(args.seeds)]
    order += [(d, "baseline", s) for s in range(args.baseline_seeds) for d in designs]
    jobs = [job(args.root, PRESETS[args.preset], *j) for j in order]
    results = run_jobs(jobs, workers=args.workers)
    summary = write_comparison(args.root, [event for events in results for event in events])
    print(summary)


if __name__ == "__main__":
    main()
