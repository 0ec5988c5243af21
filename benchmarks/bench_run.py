"""Benchmark of the online loop (Algorithm 1): wall time, time per stage, rates, memory.

Runs the `quick` preset twice in the same process tree — `sequential` (the baseline) and
`pipelined` — in fresh run directories, and checks they produce the same versions. The
`paper` preset (about an hour or more on 2 cores) runs only with `--paper`; otherwise its
wall time is estimated from the per-unit costs measured here, and marked as an estimate.

    .venv/bin/python benchmarks/bench_run.py [--out benchmarks/results/bench_run.json] [--paper]
"""

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from siamgrasp import __version__
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.pipeline.run import run
from siamgrasp.pipeline.run_config import PAPER, preset


def measure(config, seed: int, root: Path) -> dict:
    started = time.perf_counter()
    state = run(root, config, seed=seed, log=lambda _line: None)
    wall = time.perf_counter() - started
    trials = len(read_trial_table(state.trials.path)["grasp.success"])
    iterations = config.ssd_iterations_per_scene * len(state.checkpoints)
    evals = [e for e in state.events if e["event"] == "eval"]
    return {
        "schedule": config.schedule,
        "wall_s": round(wall, 2),
        "seconds_by_stage": {k: round(v, 2) for k, v in sorted(state.seconds.items())},
        "trials": trials,
        "trials_per_s": round(trials / state.seconds.get("collect", wall), 3),
        "ssd_iterations": iterations,
        "ssd_iterations_per_s": round(iterations / state.seconds.get("train-ssd", wall), 3),
        "final_cond1": evals[-1]["cond1"],
        "final_cond2": evals[-1]["cond2"],
        "trials_until_cond1_90": trials_until(evals, state, RunStore(root), 0.9),
        "final_hashes": {
            "trials": state.trials.content_hash,
            "ssd": state.checkpoints[-1].content_hash,
        },
    }


def trials_until(evals: list[dict], state, store: RunStore, threshold: float) -> int | None:
    """Trials the SSD had trained on when condition (1) first reached `threshold`, or None."""
    for event in evals:
        if event["cond1"] >= threshold:
            ref = next(
                e["trials"]
                for e in state.events
                if e["event"] == "train" and e["ssd"] == event["ssd"]
            )
            return len(read_trial_table(store.resolve(ref).path)["grasp.success"])
    return None


def peak_memory_mb() -> dict:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"main_process_mb": round(own, 1), "largest_child_mb": round(children, 1)}


def paper_estimate(quick: dict, quick_config) -> dict:
    """Paper-preset wall time from the quick run's per-unit costs (an estimate, not a run)."""
    per_trial = quick["seconds_by_stage"].get("collect", 0.0) / max(quick["trials"], 1)
    per_iteration = 1.0 / max(quick["ssd_iterations_per_s"], 1e-9)
    evals = quick["seconds_by_stage"].get("evaluate", 0.0)
    n_evals = -(-quick_config.n_env // quick_config.eval_every)
    per_eval_trial = evals / max(n_evals * 5 * quick_config.eval_trials_per_setup, 1)
    trials = PAPER.n_env * PAPER.n_obj * 1.5  # ~1.5 attempts per object, as measured in quick
    sequential = (
        trials * per_trial
        + PAPER.n_env * PAPER.ssd_iterations_per_scene * per_iteration
        + PAPER.n_env * 100 * per_eval_trial
    )
    return {
        "status": "estimated from the quick run's per-unit costs, not run",
        "sequential_estimate_s": round(sequential),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_run.json"))
    parser.add_argument("--paper", action="store_true", help="also run the paper preset")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    results = {
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "siamgrasp": __version__,
            "load_average_at_start": os.getloadavg(),
        },
        "settings": {"preset": "quick", "seed": args.seed, "torch_threads": 1},
    }
    with tempfile.TemporaryDirectory() as tmp:
        sequential = measure(preset("quick", schedule="sequential"), args.seed, Path(tmp) / "s")
        pipelined = measure(preset("quick", schedule="pipelined"), args.seed, Path(tmp) / "p")
        results["quick"] = {
            "sequential": sequential,
            "pipelined": pipelined,
            "pipelined_speedup": round(sequential["wall_s"] / pipelined["wall_s"], 3),
            "same_versions": sequential["final_hashes"] == pipelined["final_hashes"],
        }
        if args.paper:
            results["paper"] = measure(PAPER, args.seed, Path(tmp) / "paper")
        else:
            results["paper"] = paper_estimate(sequential, preset("quick"))
    results["peak_memory"] = peak_memory_mb()
    results["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(json.dumps(results, indent=2, sort_keys=True))


if __name__ == "__main__":
    main()
