"""A paper-size run on one CUDA GPU, with the small detector and with VGG16-SSD300 (Table I's).

For a machine with PyTorch and CUDA and no network. First the bundle that
`benchmarks/gpu_wheels.py` packed (`--bundle`, an xz tarball of the installed distributions
the target lacks) is unpacked into `--site` and put at the end of the path, so that the
target's own packages come first and the bundle fills what they lack (spawned workers get
the same path). Then each detector runs the preset (default `paper`: 50 scenes, 10,000 SSD
iterations, 100 evaluation trials after every scene) pipelined with `--device cuda`, seed 0,
in a fresh root, and `benchmarks/results/bench_run_gpu.json` records per detector the wall
time, the seconds by stage, the bare SSD step on the card (its precision as `auto` resolves
there), the final conditions (1) and (2) and the final hashes, with the machine (GPU, CUDA,
torch) and the versions of the packages the run imported. Evaluation trials run in
`--eval-workers` processes (the same trials in any number).

    python3 -m benchmarks.gpu_wheels --have TARGET.txt   # here: .whl/site.tar.xz
    MUJOCO_GL=egl python3 -m benchmarks.bench_run_gpu --bundle .whl/site.tar.xz \\
        [--detectors small,vgg16] [--parallel] [--out PATH]  # there

`--parallel` runs the detectors at the same time, each in its own process with half the
evaluation workers (one card, shared cores: each wall time is then an upper bound). MuJoCo
renders off-screen through EGL, so the machine needs libEGL.so.1 (glvnd: Debian's libegl1 and
libopengl0) beside the driver. Only the standard library is imported before the bundle is
unpacked.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "bench_run_gpu.json"
DETECTORS = ("small", "vgg16")
STEPS = 30  # bare SSD steps timed on the card (after 5 to warm up)


def unpack(bundle: Path, site: Path) -> bool:
    """Unpack `bundle` into `site` (once: a marker names the bundle unpacked) and append it
    to the path; whether it was unpacked now."""
    marker = site / ".unpacked"
    stamp = f"{bundle.resolve()} {bundle.stat().st_size} {bundle.stat().st_mtime_ns}"
    fresh = not marker.is_file() or marker.read_text() != stamp
    if fresh:
        shutil.rmtree(site, ignore_errors=True)
        site.mkdir(parents=True)
        with tarfile.open(bundle, "r:xz") as tar:
            tar.extractall(site, filter="data")
        marker.write_text(stamp)
    sys.path.append(str(site))
    return fresh


def versions() -> dict[str, str]:
    """The versions of the distributions a run imports that matter most for its numbers."""
    names = ("torch", "torchvision", "numpy", "mujoco", "lerobot", "datasets", "pandas")
    found = {}
    for name in names:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def import_runtime() -> None:
    """What the run below imports, at once: a missing wheel is named before any work."""
    import torch  # noqa: F401

    import siamgrasp.pipeline.run
    import siamgrasp.pipeline.run_config  # noqa: F401


def detector_config(name: str):
    from siamgrasp.models.ssd import SSDConfig

    return SSDConfig.ssd300() if name == "vgg16" else SSDConfig()


def bare_step_ms(config) -> float:
    """Median milliseconds of one SSD training step on the card (one fixed batch of random
    images, forward, loss, backward, Adam), synchronised."""
    import numpy as np
    import torch

    from benchmarks.common import synthetic_grasp_samples
    from siamgrasp.models.ssd import SSDTrainer, build_ssd
    from siamgrasp.models.ssd.training import prepare_samples
    from siamgrasp.pipeline.train_ssd import detector_config as with_method

    cfg = with_method(config.ssd, config.method)
    samples = synthetic_grasp_samples(config.world.image_size, cfg.train.batch_size)
    trainer = SSDTrainer(build_ssd(cfg, seed=0).to("cuda"), cfg, seed=0)
    batch = trainer.draw_batch(prepare_samples(samples, cfg.arch.input_size))
    times = []
    for _ in range(STEPS + 5):
        torch.cuda.synchronize()
        started = time.perf_counter()
        trainer.step(batch)
        torch.cuda.synchronize()
        times.append(time.perf_counter() - started)
    return round(1000 * float(np.median(times[5:])), 2)


def run_detector(name: str, args) -> dict:
    from siamgrasp.datasets import read_trial_table
    from siamgrasp.models.device import resolve_precision
    from siamgrasp.pipeline.run import run
    from siamgrasp.pipeline.run_config import preset

    config = preset(
        args.preset,
        device="cuda",
        schedule="pipelined",
        eval_workers=args.eval_workers,
        ssd=detector_config(name),
    )
    step_ms = bare_step_ms(config)
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        state = run(Path(tmp) / "run", config, seed=args.seed, log=lambda _line: None)
        wall = time.perf_counter() - started
        trials = len(read_trial_table(state.trials.path)["grasp.success"])
    evals = [e for e in state.events if e["event"] == "eval"]
    iterations = config.n_env * config.train_ssd.iterations
    return {
        "backbone": config.ssd.arch.backbone,
        "input_size": config.ssd.arch.input_size,
        "train_precision": resolve_precision(config.ssd.train.train_precision, "cuda"),
        "wall_s": round(wall, 1),
        "seconds_by_stage": {k: round(v, 1) for k, v in sorted(state.seconds.items())},
        "bare_step_ms": step_ms,
        "ssd_floor_s": round(step_ms * iterations / 1000, 1),
        "ssd_iterations": iterations,
        "trials": trials,
        "final_cond1": evals[-1]["cond1"],
        "final_cond2": evals[-1]["cond2"],
        "cond1_by_scene": [e["cond1"] for e in evals],
        "final_hashes": {
            "trials": state.trials.content_hash,
            "ssd": state.checkpoints[-1].content_hash,
        },
    }


def machine() -> dict:
    import torch

    return {
        "gpu": torch.cuda.get_device_name(0),
        "torch": torch.__version__,
        "cuda": torch.version.cuda,
        "cpus": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--bundle", type=Path, default=REPO / ".whl" / "site.tar.xz")
    parser.add_argument("--site", type=Path, default=Path("/tmp/siamgrasp-site"))
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--detectors", default=",".join(DETECTORS))
    parser.add_argument("--eval-workers", type=int, default=max(1, min(8, os.cpu_count() - 2)))
    parser.add_argument("--parallel", action="store_true", help="the detectors at one time")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    detectors = args.detectors.split(",")
    unknown = sorted(set(detectors) - set(DETECTORS))
    if unknown:
        parser.exit(2, f"bench_run_gpu: unknown detector(s) {unknown}; known: {DETECTORS}\n")
    if not args.bundle.is_file():
        parser.exit(2, f"bench_run_gpu: --bundle {args.bundle} is not a file\n")
    unpacked = unpack(args.bundle, args.site)
    import_runtime()
    import torch

    if not torch.cuda.is_available():
        parser.exit(2, "bench_run_gpu: torch sees no CUDA device here\n")
    record = {"machine": machine(), "versions": versions(), "preset": args.preset}
    record |= {"bundle_unpacked_now": unpacked, "eval_workers": args.eval_workers}
    if args.parallel and len(detectors) > 1:
        record |= {"parallel": True} | parallel_runs(detectors, args)
    for name in detectors:
        if name not in record:
            record[name] = run_detector(name, args)
            write(args.out, record)  # each detector as it ends
        print(json.dumps({name: {k: record[name][k] for k in ("wall_s", "final_cond1")}}))
    record["machine"]["load_average_at_end"] = os.getloadavg()
    write(args.out, record)


def parallel_runs(detectors: list[str], args) -> dict:
    """Each detector's run in its own process, all at once, sharing the card and the cores
    (the evaluation workers split between them)."""
    workers = max(1, args.eval_workers // len(detectors))
    with tempfile.TemporaryDirectory() as tmp:
        procs = {}
        for name in detectors:
            out = Path(tmp) / f"{name}.json"
            command = [sys.executable, "-m", "benchmarks.bench_run_gpu", "--detectors", name]
            command += ["--bundle", str(args.bundle), "--site", str(args.site)]
            command += ["--preset", args.preset, "--eval-workers", str(workers)]
            command += ["--seed", str(args.seed), "--out", str(out)]
            procs[name] = (subprocess.Popen(command, cwd=REPO), out)
        results = {}
        for name, (proc, out) in procs.items():
            if proc.wait() != 0:
                raise SystemExit(f"bench_run_gpu: the {name} run exited with {proc.returncode}")
            results[name] = json.loads(out.read_text())[name] | {"eval_workers": workers}
    return results


def write(out: Path, record: dict) -> None:
    """Merged into the file as it is (a detector run by an earlier call keeps its entry)."""
    old = json.loads(out.read_text()) if out.is_file() else {}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(old | record, indent=2) + "\n")


if __name__ == "__main__":
    main()
