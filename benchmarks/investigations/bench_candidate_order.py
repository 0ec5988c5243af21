"""How the candidate order changes what a trained SSD picks: p(grasp) against s.

Evaluates one run's latest SSD checkpoint (the paper's protocol, 1..5 objects) under several
post-processing rules, everything else equal, and writes
benchmarks/results/bench_candidate_order.json.

    .venv/bin/python -m benchmarks.investigations.bench_candidate_order --root RUN
        [--trials-per-setup 20]
"""

import argparse
import json
import os
from pathlib import Path

import numpy as np

from benchmarks.common import machine_record
from siamgrasp.datasets import RunStore
from siamgrasp.pipeline import proposer
from siamgrasp.pipeline.evaluate import EvaluateConfig, Protocol, evaluation_trials
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.robot import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.sim import WorldConfig

RULES = {
    "p(grasp) order (default)": {"rank_by": "conf"},
    "s order among the 5 most confident": {"rank_by": "s", "candidate_pool": 5},
    "s order among p(grasp) >= 0.01 (SSD's own detection threshold)": {
        "rank_by": "s",
        "conf_threshold": 0.01,
    },
}


def evaluate_rule(root: Path, overrides: dict, trials_per_setup: int) -> dict:
    store = RunStore(root)
    checkpoint = store.latest("ssd", kind="checkpoint")
    load = proposer.load_ssd

    def load_with_rule(path):
        model, cfg = load(path)
        return model, cfg.replace(**overrides)

    proposer.load_ssd = load_with_rule
    try:
        protocol = Protocol(
            0,
            EvaluateConfig(trials_per_setup=trials_per_setup),
            WorldConfig(),
            RandomPolicyConfig(),
        )
        setups = evaluation_trials(checkpoint, protocol)
    finally:
        proposer.load_ssd = load
    trials = [t for setup in setups for t in setup]
    success = np.array([t.success for t in trials])
    position = np.array([t.sim.position_error_cm for t in trials])
    angle = np.array([t.sim.angle_error_deg for t in trials])
    return {
        "checkpoint": checkpoint.ref,
        "trials": len(trials),
        "cond1": float(np.mean([t.sim.strict for t in trials])),
        "cond2": float(success.mean()),
        "position_ok": float((success & (position <= STRICT_POSITION_CM)).mean()),
        "angle_ok": float((success & (angle <= STRICT_ANGLE_DEG)).mean()),
        "median_position_error_cm": float(np.median(position)),
        "median_angle_error_deg": float(np.median(angle)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--trials-per-setup", type=int, default=20)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/bench_candidate_order.json")
    )
    args = parser.parse_args()
    record = {
        "benchmark": "bench_candidate_order",
        "run_root": str(args.root),
        "rules": {
            name: {"overrides": o} | evaluate_rule(args.root, o, args.trials_per_setup)
            for name, o in RULES.items()
        },
        "machine": machine_record(),
    }
    record["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    for name, figures in record["rules"].items():
        print(f"{name}: {figures}")


if __name__ == "__main__":
    main()
