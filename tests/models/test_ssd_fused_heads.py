"""Training runs the heads' convs fused per feature map: the separate convs' numbers (the heads'
weight gradients to float32 rounding where oneDNN blocks the stacked channels otherwise)."""

import pytest
import torch

from siamgrasp.models.ssd import SSDConfig, build_ssd
from siamgrasp.models.ssd.network import _fused_heads

torch.set_num_threads(1)


def _outputs_and_grads(model, images, fused: bool, precision: str):
    model.zero_grad(set_to_none=True)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
        features = model.backbone(
            ((images - model.mean) / model.std).contiguous(memory_format=torch.channels_last)
        )
        heads = (model.loc_head, model.conf_head, model.theta_head, model.s_head)
        outputs = _fused_heads(heads, features) if fused else [head(features) for head in heads]
    # A loss that weights every output differently, so each gradient is its own.
    generator = torch.Generator().manual_seed(5)
    loss = sum((out.float() * torch.randn(out.shape, generator=generator)).sum() for out in outputs)
    loss.backward()
    grads = {name: p.grad.clone() for name, p in model.named_parameters()}
    return [out.detach() for out in outputs], grads


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
@pytest.mark.parametrize(("fields", "batch"), [({}, 4), ({"width": 8, "input_size": 64}, 3)])
def test_fused_heads_give_the_separate_heads_outputs_and_gradients(precision, fields, batch):
    cfg = SSDConfig.of(**fields)
    model = build_ssd(cfg, seed=3)
    side = cfg.arch.input_size
    images = torch.rand(batch, 3, side, side, generator=torch.Generator().manual_seed(1))
    out_a, grads_a = _outputs_and_grads(model, images, fused=True, precision=precision)
    out_b, grads_b = _outputs_and_grads(model, images, fused=False, precision=precision)
    assert all(torch.equal(a, b) for a, b in zip(out_a, out_b, strict=True))
    different = [name for name in grads_a if not torch.equal(grads_a[name], grads_b[name])]
    # Every gradient but the heads' weights is bit-identical (the input's gradient is summed
    # in autograd's order). The stacked weights' gradient is bit-identical where oneDNN blocks
    # the stacked channels' reduction as it blocks each head's (AVX-512); on an AVX2 core it
    # may differ in the last bits of a few weights, never by more than float32 rounding.
    assert [name for name in different if not _is_head_weight(name)] == []
    for name in different:
        scale = grads_b[name].abs().max().item()
        torch.testing.assert_close(grads_a[name], grads_b[name], rtol=0, atol=ROUNDING * scale)
    assert any(g.abs().sum() > 0 for g in grads_a.values())  # gradients flowed at all


# float32 rounding of a sum, relative to the gradient's largest element (the last bits).
ROUNDING = 1e-6
_HEADS = ("loc_head.", "conf_head.", "theta_head.", "s_head.")


def _is_head_weight(name: str) -> bool:
    return name.startswith(_HEADS) and name.endswith(".weight")


def test_eval_mode_runs_the_separate_heads():
    """Inference is untouched: eval mode never takes the fused path (its batch-1 convs may
    choose other kernels), and the outputs equal the training path's on the same input."""
    cfg = SSDConfig.of(width=8, input_size=64)
    model = build_ssd(cfg, seed=0)
    images = torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    model.eval()
    with torch.no_grad():
        evaluated = model(images)
    model.train()
    model.backbone.eval()  # the same batch-norm statistics as in eval mode
    with torch.no_grad():
        trained = model(images)
    assert all(torch.equal(a, b) for a, b in zip(evaluated, trained, strict=True))


def test_vgg16_trains_its_heads_separately():
    """Its maps' stacked filters run on other oneDNN kernels (other numbers): never fused."""
    model = build_ssd(SSDConfig.of(backbone="vgg16"), seed=0)
    calls = []
    model.loc_head.register_forward_hook(lambda *_: calls.append("loc"))
    model.train()
    with torch.no_grad():
        model(torch.rand(1, 3, 300, 300))
    assert calls == ["loc"]


def test_the_small_backbone_trains_its_heads_fused():
    model = build_ssd(SSDConfig.of(width=8, input_size=64), seed=0)
    calls = []
    model.loc_head.register_forward_hook(lambda *_: calls.append("loc"))
    model(torch.rand(2, 3, 64, 64))  # training mode: the fused path, not the head's forward
    model.eval()
    model(torch.rand(2, 3, 64, 64))
    assert calls == ["loc"]
