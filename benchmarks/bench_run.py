"""Benchmark of the online loop (Algorithm 1): wall time, time per stage, rates, memory.

Runs the `quick` preset twice in the same process tree — `sequential` (the baseline) and
`pipelined` — in fresh run directories, and checks they produce the same versions. With
`--paper` it also runs the `paper` preset end to end (about an hour on 2 cores) and records
`paper: {wall_s, measured, seconds_by_stage, ssd_floor_s, ratio}`: `ssd_floor_s` is the
paper's 10,000 SSD iterations times one bare SSD training step (forward, backward, Adam on
one fixed batch, the stage's thread count) timed in the same run, and `ratio = wall_s /
ssd_floor_s` says how close the loop comes to the one cost it cannot avoid. `sn_step` is
the SN training step against its own floor: its FLOPs (torch's FlopCounterMode) over this
core's fp32 GEMM rate. `evaluate_100_trials` times the paper's 100 evaluation trials on the
quick run's last checkpoint with 1 and 2 worker processes (and checks the trials agree).

Every run records `busy_s`: the CPU seconds of the main process and of its children (the SSD
trainer process, and evaluation workers when there are more than one), so `core_share` =
busy / (2 x wall) says how much of the 2 cores the run kept busy.

`--part NAME` computes only that part and merges it into the existing file (every other key
is kept; each part carries its own machine record and load):
- `roofline`: the SSD step against its floor (benchmarks/roofline.py), both precisions.
- `side_by_side`: `--preset` (default paper) run with this tree's code and, at the same
  time in a second process tree, with the code of `--baseline REV` for the files that set
  the SSD step and the schedule (`SPEED_PATHS`; the rest of the tree is this one), each with
  its own bare-step floor; records both and the wall ratio. On 2 cores the two share them.

    .venv/bin/python -m benchmarks.bench_run [--out PATH] [--paper]
    .venv/bin/python -m benchmarks.bench_run --part roofline
    .venv/bin/python -m benchmarks.bench_run --part side_by_side --preset medium --baseline REV
"""

import argparse
import dataclasses
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from benchmarks.common import REPO, machine_record, synthetic_grasp_samples
from benchmarks.roofline import roofline_record
from siamgrasp import __version__
from siamgrasp.artifacts import SSD
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.models.contrastive import contrastive_loss
from siamgrasp.models.device import resolve_precision
from siamgrasp.models.siamese import SiameseNet
from siamgrasp.models.sn_training import pretrain
from siamgrasp.models.ssd import build_ssd
from siamgrasp.models.ssd.training import SSDTrainer, prepare_samples
from siamgrasp.pipeline.evaluate import (
    EvaluateConfig,
    EvaluationWorkers,
    Protocol,
    evaluate,
    evaluation_trials,
)
from siamgrasp.pipeline.run import run
from siamgrasp.pipeline.run_config import PAPER, preset
from siamgrasp.pipeline.threads import STAGE_THREADS
from siamgrasp.pipeline.train_ssd import detector_config


def measure(config, seed: int, root: Path) -> dict:
    before = _cpu_seconds()
    started = time.perf_counter()
    state = run(root, config, seed=seed, log=lambda _line: None)
    wall = time.perf_counter() - started
    busy = {k: round(v - before[k], 1) for k, v in _cpu_seconds().items()}
    trials = len(read_trial_table(state.trials.path)["grasp.success"])
    iterations = config.train_ssd.iterations * len(state.checkpoints)
    evals = [e for e in state.events if e["event"] == "eval"]
    return {
        "schedule": config.schedule,
        "wall_s": round(wall, 2),
        "busy_s": busy,
        "core_share": round((busy["main"] + busy["children"]) / (2 * wall), 3),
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


def _cpu_seconds() -> dict[str, float]:
    """User + system CPU seconds of this process and of its reaped children (a run's
    trainer process is reaped when the run ends)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {
        "main": own.ru_utime + own.ru_stime,
        "children": children.ru_utime + children.ru_stime,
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


def ssd_step_s(config, steps: int = 30, precision: str | None = None) -> float:
    """Median seconds of one bare SSD training step on one fixed batch (no data pipeline),
    in the config's training precision or the one named."""
    torch.set_num_threads(STAGE_THREADS)
    cfg = detector_config(config.ssd, config.method)
    if precision is not None:
        cfg = cfg.replace(train_precision=precision)
    model = build_ssd(cfg, seed=0)
    samples = synthetic_grasp_samples(config.world.image_size, cfg.train.batch_size)
    trainer = SSDTrainer(model, cfg, seed=0)
    batch = trainer.draw_batch(prepare_samples(samples, cfg.arch.input_size))
    times = []
    for _ in range(steps + 5):
        started = time.perf_counter()
        trainer.step(batch)
        times.append(time.perf_counter() - started)
    return float(np.median(times[5:]))


def ssd_step_by_precision(config) -> dict:
    """The bare SSD step in each training precision, side by side (fp32 is the baseline)."""
    ms = {p: round(1000 * ssd_step_s(config, precision=p), 1) for p in ("fp32", "bf16")}
    return ms | {"bf16_speedup": round(ms["fp32"] / ms["bf16"], 3)}


def sn_step(config, steps: int = 50) -> dict:
    """The SN training step (batch_pairs pairs at input_size, augmentation included) in fp32
    and in bf16 side by side, against the fp32 step's compute floor."""
    torch.set_num_threads(STAGE_THREADS)
    out = {p: round(1000 * sn_step_s(config.sn, p, steps), 2) for p in ("fp32", "bf16")}
    flops = sn_step_flops(config.sn)
    gemm = gemm_flops_per_s()
    return {
        "step_ms": out,
        "bf16_speedup": round(out["fp32"] / out["bf16"], 3),
        "resolved_here": resolve_precision(config.sn.train_precision, "cpu"),
        "gflop_per_step": round(flops / 1e9, 3),
        "gemm_gflop_per_s": round(gemm / 1e9, 1),
        "floor_ms_fp32": round(1000 * flops / gemm, 2),
        "settings": {"batch_pairs": config.sn.batch_pairs, "input_size": config.sn.input_size},
    }


def sn_step_s(cfg, precision: str, steps: int) -> float:
    """Seconds per step of the SN's pre-training (pairs drawn, augmented, Adam) on random
    images already at the input size."""
    side = cfg.input_size
    images = np.random.default_rng(0).integers(0, 256, (2 * cfg.batch_pairs, side, side, 3))
    images = images.astype(np.uint8)
    flags = np.arange(len(images)) % 2 == 0
    net = SiameseNet(cfg, seed=0)
    warm = dataclasses.replace(cfg, train_precision=precision, pretrain_steps=5)
    pretrain(net, images, flags, warm, seed=0)
    timed = dataclasses.replace(warm, pretrain_steps=steps)
    started = time.perf_counter()
    pretrain(net, images, flags, timed, seed=0)
    return (time.perf_counter() - started) / steps


def sn_step_flops(cfg) -> int:
    net = SiameseNet(cfg, seed=0)
    x = torch.rand(2 * cfg.batch_pairs, 3, cfg.input_size, cfg.input_size)
    y = torch.from_numpy((np.arange(cfg.batch_pairs) % 2).astype(np.float32))
    with FlopCounterMode(display=False) as counter:
        f1, f2 = net(x[: cfg.batch_pairs], x[cfg.batch_pairs :])
        contrastive_loss(f1, f2, y, cfg.margin)[0].backward()
    return counter.get_total_flops()


def gemm_flops_per_s(n: int = 512, repeats: int = 20) -> float:
    """This core's fp32 matrix-multiply rate: the best a dense network can do here."""
    a, b = torch.rand(n, n), torch.rand(n, n)
    for _ in range(3):
        a @ b
    started = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * n**3 * repeats / (time.perf_counter() - started)


def evaluation_workers(root: Path, seed: int) -> dict:
    """The paper's 100 evaluation trials on a run's last SSD, in one process (its cell and
    detector kept from the `first` call) and in 2 worker processes: `cold`, started for the
    call (the `evaluate` command), and kept by the caller: `kept_first` (start-up included, a
    run's first evaluation) and `kept` (every later one). Wall time of the stage (the trials,
    then writing and hashing the eval version), of the trials alone (`trials_s`, again on the
    same workers), and the version's hash, which must agree everywhere."""
    store = RunStore(root)
    ssd = store.latest(SSD, kind="checkpoint")
    config = EvaluateConfig()  # 5 setups x 20 trials
    cell = {"world": PAPER.world, "policy": PAPER.policy}
    protocol = Protocol(seed, config, PAPER.world, PAPER.policy)

    def timed(workers) -> dict:
        started = time.perf_counter()
        result, _ = evaluate(
            store, ssd=ssd, seed=seed, config=config, **cell, workers=workers, redo=True,
            log=lambda _: None,
        )  # fmt: skip
        wall = time.perf_counter() - started
        started = time.perf_counter()
        evaluation_trials(ssd, protocol, workers)
        return {
            "wall_s": round(wall, 2),
            "trials_s": round(time.perf_counter() - started, 2),
            "content_hash": result.version.content_hash,
        }

    out = {"workers_1": {"first": timed(1), "kept": timed(1)}, "workers_2": {"cold": timed(2)}}
    with EvaluationWorkers(2, PAPER.world) as kept:  # started after the cold call: no overlap
        out["workers_2"] |= {"kept_first": timed(kept), "kept": timed(kept)}
    w1, w2 = out["workers_1"]["kept"], out["workers_2"]["kept"]
    out["kept_speedup"] = round(w1["wall_s"] / w2["wall_s"], 3)
    out["kept_trials_speedup"] = round(w1["trials_s"] / w2["trials_s"], 3)
    hashes = {
        run["content_hash"] for by in (out["workers_1"], out["workers_2"]) for run in by.values()
    }
    out["same_trials"] = len(hashes) == 1
    return out


def paper_measured(config, seed: int, root: Path, floor_step_s: float) -> dict:
    figures = measure(config, seed, root)
    iterations = config.n_env * config.train_ssd.iterations
    floor = floor_step_s * iterations
    return {
        **figures,
        "measured": True,
        "ssd_step_s": round(floor_step_s, 4),
        "train_precision": resolve_precision(config.ssd.train.train_precision, "cpu"),
        "ssd_floor_s": round(floor, 1),
        "ratio": round(figures["wall_s"] / floor, 3),
    }


# The files whose code sets the SSD step and the schedule: what `side_by_side` takes from the
# baseline revision (the rest of the tree is this one, so only these differ between the two).
SPEED_PATHS = (
    "siamgrasp/models/ssd/training.py",
    "siamgrasp/models/ssd/network.py",
    "siamgrasp/models/ssd/heads.py",
    "siamgrasp/models/ssd/loss.py",
    "siamgrasp/models/ssd/augment.py",
    "siamgrasp/pipeline/run.py",
    "siamgrasp/pipeline/threads.py",
    "siamgrasp/pipeline/evaluate.py",  # its workers' pin_process_threads call
)
PARTS = ("roofline", "side_by_side", "run")  # "run": one side of side_by_side


def part_record(name: str, args) -> dict:
    torch.set_num_threads(STAGE_THREADS)
    record = {"machine": machine_record(), "code": _code_revision()}
    if name == "roofline":
        cfg = detector_config(PAPER.ssd, PAPER.method)
        record |= roofline_record(cfg, rounds=args.rounds)
    elif name == "side_by_side":
        record |= side_by_side(args.preset, args.baseline, args.seed)
    else:
        config = preset(args.preset, schedule="pipelined")
        floor_step = ssd_step_s(config)
        with tempfile.TemporaryDirectory() as tmp:
            record |= paper_measured(config, args.seed, Path(tmp) / "run", floor_step)
    record["machine"]["load_average_at_end"] = os.getloadavg()
    return record


def _code_revision() -> str:
    """The commit measured, "+changes" when the tree differs from it, and where siamgrasp was
    imported from (side_by_side's baseline side imports a copy)."""
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(["git", "diff", "--quiet", "HEAD"], cwd=REPO).returncode != 0
    package = Path(sys.modules["siamgrasp"].__file__).parent
    return f"{head}{'+changes' if dirty else ''} ({package})"


def side_by_side(preset_name: str, baseline: str, seed: int) -> dict:
    """The preset run by this tree and, at the same time, by the baseline's SPEED_PATHS."""
    with tempfile.TemporaryDirectory() as tmp:
        old_tree = Path(tmp) / "baseline"
        shutil.copytree(REPO / "siamgrasp", old_tree / "siamgrasp")
        for path in SPEED_PATHS:
            shown = subprocess.run(
                ["git", "show", f"{baseline}:{path}"], cwd=REPO, capture_output=True, check=True
            )
            (old_tree / path).write_bytes(shown.stdout)
        # `python -m` puts its working directory first on the path: the baseline side runs
        # in the copy's, where these benchmarks are a link back to this tree's.
        (old_tree / "benchmarks").symlink_to(REPO / "benchmarks")
        procs = {}
        for label, tree in {"this_code": REPO, "baseline_code": old_tree}.items():
            out = Path(tmp) / f"{label}.json"
            command = [sys.executable, "-m", "benchmarks.bench_run", "--part", "run"]
            command += ["--preset", preset_name, "--seed", str(seed), "--out", str(out)]
            procs[label] = (subprocess.Popen(command, cwd=tree), out)
        results = {}
        for label, (proc, out) in procs.items():
            if proc.wait() != 0:
                raise SystemExit(f"bench_run: the {label} side exited with {proc.returncode}")
            results[label] = json.loads(out.read_text())["run"]
    return {
        "preset": preset_name,
        "baseline": baseline,
        "speed_paths": list(SPEED_PATHS),
        **results,
        "wall_ratio_baseline_over_this": round(
            results["baseline_code"]["wall_s"] / results["this_code"]["wall_s"], 3
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_run.json"))
    parser.add_argument("--paper", action="store_true", help="also run the paper preset")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--part", choices=PARTS, help="only this part, merged into --out")
    parser.add_argument("--preset", default="paper", help="side_by_side's preset")
    parser.add_argument("--baseline", default="HEAD", help="side_by_side's baseline revision")
    parser.add_argument("--rounds", type=int, default=12, help="roofline's timing rounds")
    parser.add_argument("--key", help="the key --part is stored under (default: its name)")
    args = parser.parse_args()
    key = args.key or args.part
    new = {key: part_record(args.part, args)} if args.part is not None else full_record(args)
    # Merged into the file as it is now: another part may have been written meanwhile.
    results = json.loads(args.out.read_text()) if args.out.exists() else {}
    results |= new
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(json.dumps(results.get(key, results), indent=2, sort_keys=True))


def full_record(args) -> dict:
    results = {
        "machine": machine_record()
        | {"python": platform.python_version(), "siamgrasp": __version__},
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
        results["sn_step"] = sn_step(PAPER)
        results["evaluate_100_trials"] = evaluation_workers(Path(tmp) / "s", args.seed)
        results["ssd_step_ms"] = ssd_step_by_precision(PAPER)
        if args.paper:
            floor_step = ssd_step_s(PAPER)
            results["paper"] = paper_measured(PAPER, args.seed, Path(tmp) / "paper", floor_step)
    results["peak_memory"] = peak_memory_mb()
    results["machine"]["load_average_at_end"] = os.getloadavg()
    return results


if __name__ == "__main__":
    main()
