"""Benchmark the SN: step and inference times on the CPU, and how well S ranks grasps.

Writes JSON (default benchmarks/results/bench_siamese.json):
- SN training step time (cfg.batch_pairs pairs, Adam) and inference time per image with
  2 torch threads, at the default input size and at 96 and the paper's 300 (baseline);
- time to score 1,000 camera-2 images (300 x 300 uint8, preprocessing included);
- ranking figures on synthetic camera-2 images (tests/models/synthetic_side.py): Spearman of S
  against |offset| and ROC AUC of "offset < 1 cm" from S, for an untrained net (baseline),
  after pre-training, and after each online round, for every norm of Eq. 6.
- the same figures on the real simulator (`sim_ranking`), for the cylinder's centre, left and
  right designs: the `presample`, `collect` (random grasps) and `score` stages in a temporary
  run directory, Spearman of S against `sim.position_error_cm` and ROC AUC of condition (1)
  over the successful trials; baselines from the same run: the SN after pre-training only,
  and the whole stage with the old, narrow sub-optimal pre-samples (2-3.5 cm).

    .venv/bin/python -m benchmarks.bench_siamese [--out PATH] [--quick]
"""

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common import from_tests
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.models.contrastive import contrastive_loss
from siamgrasp.models.grasp_score import NORMS, normalise, ranking_figures
from siamgrasp.models.siamese import SiameseConfig, SiameseNet, augment
from siamgrasp.models.sn_training import (
    pretrain,
    score_images,
    train_on_trials,
)
from siamgrasp.models.teaching import calibrate
from siamgrasp.pipeline.collect import TRIALS, CollectConfig, collect
from siamgrasp.pipeline.presample import PRESAMPLES, PresampleConfig, presample
from siamgrasp.pipeline.random_policy import RandomPolicyConfig
from siamgrasp.pipeline.score import load_presample_set, score, successful_side_images
from siamgrasp.pipeline.seeding import derive_seed
from siamgrasp.sim import WorldConfig

# The synthetic camera-2 images live with the tests that also use them.
_synthetic = from_tests("models/synthetic_side")
SyntheticSideCamera, side_images = _synthetic.SyntheticSideCamera, _synthetic.side_images
THREADS = 2
SEED = 0


def step_times(cfg: SiameseConfig, steps: int) -> list[float]:
    """Seconds per training step (augment, forward, Eq. 3-5, backward, Adam) on random inputs."""
    net = SiameseNet(cfg, seed=SEED)
    optimiser = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    generator = torch.Generator().manual_seed(SEED)
    side = cfg.input_size
    x = torch.rand(2 * cfg.batch_pairs, 3, side, side, generator=generator)
    y = (torch.rand(cfg.batch_pairs, generator=generator) > 0.5).float()
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        f1, f2 = net(
            augment(x[: cfg.batch_pairs], cfg, generator),
            augment(x[cfg.batch_pairs :], cfg, generator),
        )
        total, _ = contrastive_loss(f1, f2, y, cfg.margin)
        optimiser.zero_grad(set_to_none=True)
        total.backward()
        optimiser.step()
        times.append(time.perf_counter() - start)
    return times


def inference_seconds_per_image(cfg: SiameseConfig, n: int) -> float:
    net = SiameseNet(cfg, seed=SEED).eval()
    x = torch.rand(n, 3, cfg.input_size, cfg.input_size)
    with torch.no_grad():
        net.embed(x[:2])  # warm-up
        start = time.perf_counter()
        net.embed(x)
    return (time.perf_counter() - start) / n


def timing_figures(quick: bool) -> dict[str, Any]:
    default = SiameseConfig()
    sizes = {default.input_size: 10, 64: 5, 96: 5, 300: 2}
    if quick:
        sizes = {default.input_size: 3, 64: 2, 96: 2, 300: 1}
    out: dict[str, Any] = {}
    for size, steps in sizes.items():
        cfg = replace(default, input_size=size)
        times = step_times(cfg, steps)
        n_params = sum(p.numel() for p in SiameseNet(cfg).parameters())
        out[str(size)] = {
            "params": n_params,
            "train_step_s_all": times,
            # with more than 2 steps, drop the first (allocation warm-up)
            "train_step_s_median": statistics.median(times[1:] if len(times) > 2 else times),
            "inference_s_per_image": inference_seconds_per_image(cfg, 64 if size < 300 else 8),
        }
    images = np.random.default_rng(SEED).integers(0, 256, (1000, 300, 300, 3), dtype=np.uint8)
    net = SiameseNet(default, seed=SEED)
    start = time.perf_counter()
    score_images(net, images, images[:15], default)
    out["score_1000_images_300px_s"] = time.perf_counter() - start
    return out


def synthetic_ranking(quick: bool) -> dict[str, Any]:
    """Pre-train + online rounds on synthetic 300 x 300 camera-2 images, default config."""
    cfg = SiameseConfig()
    if quick:
        cfg = replace(cfg, pretrain_steps=20, train_steps=10)
    camera = SyntheticSideCamera(size=300)
    rng = np.random.default_rng(SEED)
    n = 15  # 30 pre-samples (Algorithm 1): 15 optimum, 15 slightly sub-optimal
    pre_offsets = np.r_[rng.uniform(-0.3, 0.3, n), rng.choice([-1, 1], n) * rng.uniform(1.5, 3, n)]
    flags = np.r_[np.ones(n, bool), np.zeros(n, bool)]
    presamples = side_images(pre_offsets, camera, SEED + 1)
    trial_offsets = rng.uniform(-5, 5, 75)  # 3 rounds ("scenes") of 25 successful trials
    trials = side_images(trial_offsets, camera, SEED + 2)
    test_offsets = rng.uniform(-5, 5, 200)
    test = side_images(test_offsets, camera, SEED + 3)
    teaching = calibrate(presamples[flags], presamples[~flags], cfg.pixel_threshold)

    net = SiameseNet(cfg, seed=SEED)
    rounds = {"untrained (baseline)": _figures(net, test, test_offsets, presamples[flags], cfg)}
    start = time.perf_counter()
    pretrain(net, presamples, flags, cfg, seed=SEED)
    rounds["pretrained"] = _figures(net, test, test_offsets, presamples[flags], cfg)
    for k in range(3):
        seen = trials[: 25 * (k + 1)]
        train_on_trials(net, presamples, flags, seen, teaching, cfg, seed=SEED + 10 + k)
        rounds[f"online round {k + 1} ({len(seen)} trials)"] = _figures(
            net, test, test_offsets, presamples[flags], cfg
        )
    labels = [teaching.label_against(image, presamples[flags]) for image in test]
    return {
        "camera": camera.__dict__,
        "teaching": teaching.to_dict(),
        "training_s": time.perf_counter() - start,
        "y_vs_offset": {
            "frac_y0_when_offset_lt_1cm": _mean_or_none(
                np.asarray(labels)[np.abs(test_offsets) < 1] == 0
            ),
            "frac_y1_when_offset_gt_2cm": _mean_or_none(
                np.asarray(labels)[np.abs(test_offsets) > 2] == 1
            ),
        },
        "rounds": rounds,
    }


def _figures(
    net: SiameseNet, test: np.ndarray, offsets: np.ndarray, optimum: np.ndarray, cfg: SiameseConfig
) -> dict[str, Any]:
    _, D = score_images(net, test, optimum, cfg)
    error = np.abs(offsets)
    per_norm = {}
    for norm in NORMS:
        S = normalise(D, norm, cfg.margin)
        per_norm[norm] = {
            **ranking_figures(S, error, error < 1.0),
            "S_mean": float(S.mean()),
            "frac_S_zero": float((S == 0).mean()),
        }
    return per_norm


SIM_EPISODES = 60  # scenes of 5 cylinders: ~300 successful trials per design
SIM_ANGLE_SPREAD_DEG = 5.0  # random-policy angle spread: ~5 % of trials meet condition (1)
SIM_DESIGNS = ("center", "left", "right")


def sim_ranking(quick: bool, work: Path) -> dict[str, Any]:
    """The stages on the real simulator, per cylinder design (see the module docstring)."""
    episodes = 6 if quick else SIM_EPISODES
    sn = SiameseConfig()
    if quick:
        sn = replace(sn, pretrain_steps=10, train_steps=10)
    out: dict[str, Any] = {
        "episodes": episodes,
        "angle_spread_deg": SIM_ANGLE_SPREAD_DEG,
        "seeds": {"presample": 0, "collect": 1, "score": 0},
    }
    for design in SIM_DESIGNS:
        world = WorldConfig(optimum=design)
        wide, narrow = (
            PresampleConfig(),
            PresampleConfig(suboptimal_max_cm=3.5),
        )
        start = time.perf_counter()
        figures = _sim_design(work / design, world, wide, sn, episodes)
        figures["stage_s"] = time.perf_counter() - start
        figures["baseline narrow pre-samples (2-3.5 cm)"] = _sim_design(
            work / f"{design}-narrow", world, narrow, sn, episodes
        )["scored"]
        out[design] = figures
    return out


def _sim_design(
    root: Path, world: WorldConfig, pre_cfg: PresampleConfig, sn: SiameseConfig, episodes: int
) -> dict[str, Any]:
    store = RunStore(root)
    quiet = lambda _: None  # noqa: E731
    presample(store, seed=0, config=pre_cfg, world=world, log=quiet)
    policy = RandomPolicyConfig(angle_spread_deg=SIM_ANGLE_SPREAD_DEG)
    collect(
        store,
        episodes=episodes,
        seed=1,
        config=CollectConfig(),
        world=world,
        policy=policy,
        log=quiet,
    )
    start = time.perf_counter()
    score(store, seed=0, config=sn, log=quiet)
    score_s = time.perf_counter() - start
    table = read_trial_table(store.latest(TRIALS).path)
    ok = table["grasp.success"].astype(bool)
    error = table["sim.position_error_cm"][ok].astype(np.float64)
    strict = table["sim.strict"][ok].astype(bool)
    scored = ranking_figures(table["grasp.score"][ok].astype(np.float64), error, strict)
    # Baseline: the same pre-training, no trial steps (Algorithm 1, line 1 only).
    pre = load_presample_set(store.latest(PRESAMPLES))
    net = SiameseNet(sn, seed=derive_seed(0, "sn-init"))
    pretrain(net, pre.images, pre.optimal, sn, derive_seed(0, "sn-pretrain"))
    sides = successful_side_images(store.latest(TRIALS).path)
    S_pre, _ = score_images(net, sides, pre.optimum_images, sn)
    return {
        "scored": {
            **scored,
            "score_stage_s": score_s,
            "y_same_frac": float((table["grasp.label"][ok] == 0).mean()),
        },
        "pretrained only (baseline)": ranking_figures(S_pre, error, strict),
        "n_trials": len(ok),
    }


def _mean_or_none(values: np.ndarray) -> float | None:
    return float(values.mean()) if values.size else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_siamese.json"))
    parser.add_argument("--quick", action="store_true", help="few steps: a smoke run")
    parser.add_argument(
        "--work", type=Path, default=None, help="run directories (default: a temp dir)"
    )
    args = parser.parse_args()
    torch.set_num_threads(THREADS)
    default = SiameseConfig()
    result = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpu_count": os.cpu_count(),
            "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(),
            "load_average_at_start": os.getloadavg(),
        },
        "settings": {"config": default.to_dict(), "seed": SEED, "quick": args.quick},
        "timing": timing_figures(args.quick),
        "synthetic_ranking": synthetic_ranking(args.quick),
    }
    with tempfile.TemporaryDirectory(prefix="bench-siamese-") as tmp:
        result["sim_ranking"] = sim_ranking(args.quick, args.work or Path(tmp))
    result["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(
        json.dumps(
            {
                "timing": {k: v for k, v in result["timing"].items() if k != "train_step_s_all"},
                "sim_ranking": result["sim_ranking"],
            },
            indent=1,
        )[:6000]
    )


if __name__ == "__main__":
    main()
