"""Algorithm 1 on a CUDA card: a tiny run, pipelined, twice, ends with the same versions
(torch's deterministic algorithms; repeatable on one card and software stack), and its
stages record the device. Skipped, with the reason, without CUDA."""

import dataclasses

import pytest
import torch

from siamgrasp.pipeline.run import run
from siamgrasp.pipeline.run_config import TINY

pytestmark = pytest.mark.skipif(
    not torch.cuda.is_available(), reason="torch sees no CUDA device on this machine"
)


def test_a_cuda_run_repeats_and_records_its_device(tmp_path):
    config = dataclasses.replace(TINY, device="cuda", schedule="pipelined")
    finals = []
    for name in ("a", "b"):
        state = run(tmp_path / name, config, seed=4, log=lambda _line: None)
        finals.append([v.content_hash for v in (state.trials, *state.checkpoints)])
        assert state.checkpoints[-1].config.get("device") == "cuda"
    assert finals[0] == finals[1]
