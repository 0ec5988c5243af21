"""The SSD on a CUDA card: repeatable training, pinned batches, the fused heads' numbers.

These run where torch sees a CUDA device and are skipped, with the reason, elsewhere."""

import numpy as np
import pytest
import torch

from siamgrasp.models.device import resolve_device
from siamgrasp.models.ssd import GraspSample, SSDConfig, SSDTrainer, build_ssd
from siamgrasp.models.ssd.network import _fused_heads
from siamgrasp.models.ssd.training import prepare_samples

pytestmark = pytest.mark.skipif(
    not torch.cuda.is_available(), reason="torch sees no CUDA device on this machine"
)

CFG = SSDConfig.of(width=8, input_size=64, batch_size=4)


def _samples(n: int = 6) -> list[GraspSample]:
    rng = np.random.default_rng(0)
    return [
        GraspSample(
            rng.integers(0, 255, (80, 80, 3), dtype=np.uint8),
            np.array([rng.uniform(20, 60), rng.uniform(20, 60), 20.0, 8.0, rng.uniform(-1, 1)]),
            float(rng.uniform()),
            int(rng.integers(1, 5)),
        )
        for _ in range(n)
    ]


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_cuda_training_repeats_for_a_seed(precision):
    resolve_device("cuda")  # deterministic algorithms, as a run sets them
    cfg = CFG.replace(train_precision=precision)
    runs = []
    for _ in range(2):
        trainer = SSDTrainer(build_ssd(cfg, seed=1).to("cuda"), cfg, seed=2)
        history = trainer.train(_samples(), 4)
        runs.append((history, trainer.model.state_dict()))
    (ha, a), (hb, b) = runs
    assert ha == hb
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert {v.device.type for v in a.values()} == {"cuda"}


def test_a_cuda_trainer_draws_pinned_batches_and_the_cpu_one_does_not():
    prepared = prepare_samples(_samples(), CFG.arch.input_size)
    on_card = SSDTrainer(build_ssd(CFG, seed=0).to("cuda"), CFG, seed=0)
    images, targets = on_card.draw_batch(prepared)
    assert images.is_pinned() and all(t.is_pinned() for t in targets)
    on_cpu = SSDTrainer(build_ssd(CFG, seed=0), CFG, seed=0)
    assert not on_cpu.draw_batch(prepared)[0].is_pinned()


def test_cuda_fused_heads_match_the_separate_heads():
    """On the card the stacked conv may take other kernels: the same numbers to rounding."""
    model = build_ssd(CFG, seed=3).to("cuda")
    images = torch.rand(4, 3, 64, 64, device="cuda")
    features = model.backbone((images - model.mean) / model.std)
    heads = (model.loc_head, model.conf_head, model.theta_head, model.s_head)
    fused = _fused_heads(heads, features)
    separate = [head(features) for head in heads]
    for a, b in zip(fused, separate, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    grads = torch.autograd.grad(sum(o.sum() for o in fused), features)
    reference = torch.autograd.grad(sum(o.sum() for o in separate), features)
    for a, b in zip(grads, reference, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
