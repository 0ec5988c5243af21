"""The GPU command's run, at the tiny preset, for both detectors: it runs on the card and
records what the paper-size figures need. Skipped, with the reason, without CUDA."""

import argparse

import pytest
import torch

from benchmarks import bench_run_gpu

pytestmark = pytest.mark.skipif(
    not torch.cuda.is_available(), reason="torch sees no CUDA device on this machine"
)


@pytest.mark.parametrize("detector", bench_run_gpu.DETECTORS)
def test_the_gpu_command_runs_each_detector_on_the_card(detector):
    args = argparse.Namespace(preset="tiny", eval_workers=2, seed=0)
    record = bench_run_gpu.run_detector(detector, args)
    assert record["backbone"] == detector
    assert record["input_size"] == (300 if detector == "vgg16" else 128)
    assert record["wall_s"] > 0 and record["bare_step_ms"] > 0
    assert 0.0 <= record["final_cond1"] <= 1.0
    assert record["final_hashes"]["ssd"].startswith("sha256:")
    assert set(record["seconds_by_stage"]) >= {"collect", "train-ssd", "evaluate"}
