"""Benchmark of the SSD grasp detector -> JSON (default benchmarks/results/bench_ssd.json).

Figures per backbone ("small" at 128 px, "vgg16" = SSD300 at 300 px), on the CPU for each
of `--threads` torch thread counts and, when torch.cuda.is_available(), on the GPU too:
- parameters;
- training iteration (batch `--batch`): forward + Eq. 1-2 loss + backward + Adam step on a
  prepared batch, median over `--iterations` (`--vgg-iterations` for vgg16) after a warm-up;
- batch preparation (augmenting `--batch` images) on the CPU;
- batch-1 inference: `predict` on a 300x300 uint8 image (resize, forward, decode, NMS,
  ranking), median over `--inference-repeats`.
Baseline measured in the same run: torchvision's own ssd300_vgg16 (random weights, 91
classes) batch-1 inference, the reference implementation of the paper's detector.

`--supervised-check` runs the supervised check (train the small SSD on oracle-optimum cylinder
trials, then >= 90 % condition-(1) success on 100 evaluation trials): the simulator's part,
which models/ may not import, is benchmarks/supervised_check.py's `run_supervised_check`.

    .venv/bin/python -m benchmarks.bench_ssd [--out PATH] [--threads 1,2] [--skip-vgg16] ...
"""

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from benchmarks.common import RESULTS
from benchmarks.supervised_check import run_supervised_check
from siamgrasp.models.ssd import SSDConfig, SSDTrainer, build_ssd, predict
from siamgrasp.models.ssd.network import count_parameters
from siamgrasp.models.ssd.training import GraspSample, prepare_samples

DEFAULT_OUT = RESULTS / "bench_ssd.json"


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    samples = _synthetic_samples(args.batch, seed=args.seed)
    image = samples[0].image
    result: dict = {
        "benchmark": "bench_ssd",
        "machine": _machine(args.threads),
        "settings": vars(args) | {"out": str(args.out)},
        "backbones": {},
    }
    runs = [(f"cpu-{n}t", "cpu", n) for n in args.threads]
    if torch.cuda.is_available():
        runs.append(("cuda", "cuda", max(args.threads)))
    for name, cfg, iters in _backbones(args):
        entry: dict = {"input_size": cfg.arch.input_size, "parameters": None, "devices": {}}
        for key, device, threads in runs:
            torch.set_num_threads(threads)
            model = build_ssd(cfg, seed=args.seed).to(device)
            entry["parameters"] = count_parameters(model)
            entry["anchors"] = int(model.anchors.shape[0])
            entry["devices"][key] = _time_backbone(model, cfg, samples, image, iters, args)
            print(f"{name} {key}: {json.dumps(entry['devices'][key])}", flush=True)
        result["backbones"][name] = entry
    torch.set_num_threads(max(args.threads))
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    result["baseline_torchvision_ssd300_vgg16"] = _torchvision_baseline(image, devices, args)
    if args.supervised_check:
        report = run_supervised_check(seed=args.seed, out_dir=args.out.parent)
        result["supervised_check"] = {"status": "ran", **report}
    result["machine"]["load_average_1m_at_end"] = round(os.getloadavg()[0], 2)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.out}")
    return 0


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON output path")
    p.add_argument(
        "--threads",
        type=lambda text: [int(v) for v in text.split(",")],
        default=[1, 2],
        help="comma-separated torch CPU thread counts to time (2 = all cores here; 1 is the "
        "fair figure when other work shares the cores)",
    )
    p.add_argument("--batch", type=int, default=16, help="training batch size")
    p.add_argument("--iterations", type=int, default=10, help="timed iterations, small backbone")
    p.add_argument("--vgg-iterations", type=int, default=2, help="timed iterations, vgg16")
    p.add_argument("--warmup", type=int, default=1, help="untimed iterations before timing")
    p.add_argument("--inference-repeats", type=int, default=30, help="batch-1 predictions timed")
    p.add_argument("--skip-vgg16", action="store_true", help="benchmark the small backbone only")
    p.add_argument("--seed", type=int, default=0, help="weights / data seed")
    p.add_argument(
        "--supervised-check",
        action="store_true",
        help="also run the supervised check (benchmarks/supervised_check.py)",
    )
    return p.parse_args(argv)


def _backbones(args: argparse.Namespace) -> list[tuple[str, SSDConfig, int]]:
    small = SSDConfig.of(batch_size=args.batch)
    out = [("small", small, args.iterations)]
    if not args.skip_vgg16:
        out.append(("vgg16", SSDConfig.ssd300(batch_size=args.batch), args.vgg_iterations))
    return out


def _time_backbone(model, cfg, samples, image, iterations, args) -> dict:
    device = model.anchors.device
    trainer = SSDTrainer(model, cfg, seed=args.seed)
    prepared = prepare_samples(samples, cfg.arch.input_size)
    prep_times, batches = [], []
    for _ in range(args.warmup + iterations):
        start = time.perf_counter()
        batches.append(trainer.draw_batch(prepared))
        prep_times.append(time.perf_counter() - start)
    step_times = _timed(lambda i: trainer.step(batches[i]), args.warmup, iterations, device)
    repeats = args.inference_repeats if cfg.backbone == "small" else max(3, iterations)
    infer_times = _timed(lambda _: predict(model, image, cfg), args.warmup, repeats, device)
    return {
        "train_iteration_ms": _ms(step_times),
        "train_iterations_timed": iterations,
        "batch_preparation_ms": _ms(prep_times[args.warmup :]),
        "inference_batch1_ms": _ms(infer_times),
        "inference_repeats": repeats,
    }


def _timed(run: Callable[[int], object], warmup: int, count: int, device: torch.device) -> list:
    for i in range(warmup):
        run(i)
    times = []
    for i in range(count):
        _sync(device)
        start = time.perf_counter()
        run(warmup + i)
        _sync(device)
        times.append(time.perf_counter() - start)
    return times


def _torchvision_baseline(image: np.ndarray, devices: list[str], args) -> dict:
    from torchvision.models.detection import ssd300_vgg16

    out = {}
    for device in devices:
        model = ssd300_vgg16(weights=None, weights_backbone=None).to(device).eval()
        tensor = torch.from_numpy(image).permute(2, 0, 1).float().div(255).to(device)

        def run(_: int, model=model, tensor=tensor) -> None:
            with torch.no_grad():
                model([tensor])

        out[device] = {
            "parameters": count_parameters(model),
            "inference_batch1_ms": _ms(_timed(run, args.warmup, 3, torch.device(device))),
        }
    return out


def _synthetic_samples(n: int, seed: int) -> list[GraspSample]:
    """Camera-sized (300x300) images with a bar and a grasp box across it."""
    import cv2

    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(n):
        image = np.full((300, 300, 3), (200, 190, 170), np.uint8)
        cx, cy = rng.uniform(60, 240, 2)
        phi = float(rng.uniform(-90, 90))
        corners = cv2.boxPoints(((cx, cy), (100, 20), phi)).astype(np.int32)
        cv2.fillPoly(image, [corners], (40, 60, 160))
        box = np.array([cx, cy, 50.0, 20.0, np.radians(phi + 90.0)])
        samples.append(
            GraspSample(image, box, float(rng.uniform(0.2, 1.0)), int(rng.integers(1, 6)))
        )
    return samples


def _machine(threads: list[int]) -> dict:
    info = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch_threads_timed": threads,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        # Other work on the cores skews CPU timings: compare figures only at similar load.
        "load_average_1m_at_start": round(os.getloadavg()[0], 2),
    }
    return info


def _ms(times: list[float]) -> dict:
    values = [1000.0 * t for t in times]
    return {
        "median": round(statistics.median(values), 3),
        "min": round(min(values), 3),
        "max": round(max(values), 3),
    }


def _sync(device: torch.device | str) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize()


if __name__ == "__main__":
    raise SystemExit(main())
