"""Where a paper-preset scene's time goes: stages (wall), and the ops of one SSD and one SN step.

Runs the `paper` preset for two scenes (sequential schedule, one torch thread) and records the
seconds of every stage per scene; then profiles one SSD training step (batch 16 at 128 px) and
one SN step (32 pairs at 32 px) with torch.profiler (top ops by self CPU time) and times them
in fp32 and bf16 autocast side by side. Writes benchmarks/results/bench_profile.json.

    .venv/bin/python benchmarks/bench_profile.py
"""

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from siamgrasp import __version__
from siamgrasp.models.contrastive import contrastive_loss
from siamgrasp.models.siamese import SiameseNet
from siamgrasp.models.ssd import GraspSample, SSDTrainer, build_ssd
from siamgrasp.models.ssd.training import prepare_samples
from siamgrasp.pipeline.run import run
from siamgrasp.pipeline.run_config import PAPER

SCENES = 2


def stage_seconds(root: Path) -> dict:
    config = dataclasses.replace(PAPER, n_env=SCENES, schedule="sequential")
    started = time.perf_counter()
    state = run(root, config, seed=0, log=lambda _line: None)
    wall = time.perf_counter() - started
    return {
        "scenes": SCENES,
        "wall_s": round(wall, 2),
        "seconds_by_stage": {k: round(v, 2) for k, v in sorted(state.seconds.items())},
        "seconds_per_scene": round(wall / SCENES, 2),
    }


def _top_ops(prof, n: int = 8) -> list[dict]:
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events) or 1.0
    return [
        {"op": e.key, "share": round(e.self_cpu_time_total / total, 3), "calls": e.count}
        for e in events[:n]
    ]


def ssd_step(precision: str, repeats: int) -> dict:
    cfg = PAPER.ssd.replace(train_precision=precision)
    rng = np.random.default_rng(0)
    samples = [
        GraspSample(
            rng.integers(0, 255, (300, 300, 3), dtype=np.uint8),
            np.array([150.0, 150.0, 40.0, 20.0, 0.3]),
            0.5,
            5,
        )
        for _ in range(32)
    ]
    trainer = SSDTrainer(build_ssd(cfg, 0), cfg, 0)
    prepared = prepare_samples(samples, cfg.arch.input_size)
    batch = trainer.draw_batch(prepared)
    for _ in range(3):
        trainer.step(batch)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        trainer.step(batch)
        times.append(time.perf_counter() - start)
    start = time.perf_counter()
    for _ in range(repeats):
        trainer.draw_batch(prepared)
    batch_ms = 1000 * (time.perf_counter() - start) / repeats
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        trainer.step(batch)
    return {
        "step_ms_median": round(1000 * float(np.median(times)), 1),
        "batch_preparation_ms": round(batch_ms, 1),
        "top_ops": _top_ops(prof),
    }


def sn_step(repeats: int) -> dict:
    net = SiameseNet(PAPER.sn, seed=0)
    optimiser = torch.optim.Adam(net.parameters(), lr=PAPER.sn.lr)
    x = torch.rand(2 * PAPER.sn.batch_pairs, 3, PAPER.sn.input_size, PAPER.sn.input_size)
    y = torch.randint(0, 2, (PAPER.sn.batch_pairs,)).float()

    def step() -> None:
        f1, f2 = net(x[: len(y)], x[len(y) :])
        loss, _ = contrastive_loss(f1, f2, y, PAPER.sn.margin)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    for _ in range(5):
        step()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        step()
    return {"step_ms_median": round(1000 * float(np.median(times)), 1), "top_ops": _top_ops(prof)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_profile.json"))
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        stages = stage_seconds(Path(tmp) / "run")
    fp32 = ssd_step("fp32", args.repeats)
    bf16 = ssd_step("bf16", args.repeats)
    record = {
        "benchmark": "bench_profile",
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "torch": torch.__version__,
            "siamgrasp": __version__,
            "torch_threads": 1,
            "load_average_at_start": load_start,
            "load_average_at_end": os.getloadavg(),
        },
        "paper_scenes": stages,
        "ssd_step": {
            "fp32": fp32,
            "bf16": bf16,
            "bf16_speedup": round(fp32["step_ms_median"] / bf16["step_ms_median"], 2),
            "fp32_10000_steps_s": round(10 * fp32["step_ms_median"], 0),
        },
        "sn_step": sn_step(args.repeats),
    }
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record["ssd_step"] | {"sn": record["sn_step"]["step_ms_median"]}, indent=1))


if __name__ == "__main__":
    main()
