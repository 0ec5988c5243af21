"""The SN of Table I: config validation, shapes, output range, preprocessing, augmentation."""

import dataclasses

import numpy as np
import pytest
import torch

from siamgrasp.errors import ConfigError, DatasetError
from siamgrasp.models.device import resolve_precision
from siamgrasp.models.siamese import (
    SiameseConfig,
    SiameseNet,
    augment,
    feature_side,
    to_input,
)

torch.set_num_threads(1)


def test_table_i_layers_and_parameter_count() -> None:
    cfg = SiameseConfig()
    net = SiameseNet(cfg)
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    fcs = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    assert [c.out_channels for c in convs] == [20, 50]
    assert all(
        c.kernel_size == (5, 5) and c.stride == (1, 1) and c.padding == (1, 1) for c in convs
    )
    assert [f.out_features for f in fcs] == [500, 10, 2]
    # the default 32 -> conv 30 -> pool 15 -> conv 13 -> pool 6
    assert cfg.input_size == 32 and feature_side(cfg) == 6
    assert fcs[0].in_features == 50 * 6 * 6
    # 64 -> conv 62 -> pool 31 -> conv 29 -> pool 14
    assert feature_side(SiameseConfig(input_size=64)) == 14
    # the paper's 300 x 300: 298 -> 149 -> 147 -> 73, fc 500 alone ~133M weights
    assert 50 * feature_side(SiameseConfig(input_size=300)) ** 2 * 500 == 133_225_000


def test_embeddings_have_shape_and_range_in_every_mode() -> None:
    cfg = SiameseConfig(input_size=32)
    net = SiameseNet(cfg, seed=3)
    x = torch.rand(5, 3, 32, 32, generator=torch.Generator().manual_seed(0))
    torch.set_grad_enabled(False)
    for mode in (net.train, net.eval):
        mode()
        f1, f2 = net(x, x.flip(0))
        assert f1.shape == f2.shape == (5, 2)
        assert float(f1.abs().max()) <= 1.0
        assert torch.allclose(f1, net.embed(x)) and torch.allclose(f2, net.embed(x.flip(0)))
    # huge inputs saturate the tanh but stay in [-1, 1]
    assert float(net.embed(x * 1e4).abs().max()) <= 1.0
    torch.set_grad_enabled(True)


def test_init_is_seeded_not_global() -> None:
    cfg = SiameseConfig(input_size=32)
    a, b, c = SiameseNet(cfg, seed=1), SiameseNet(cfg, seed=1), SiameseNet(cfg, seed=2)
    torch.manual_seed(123)  # the global RNG must not matter
    d = SiameseNet(cfg, seed=1)
    for name, tensor in a.state_dict().items():
        assert torch.equal(tensor, b.state_dict()[name])
        assert torch.equal(tensor, d.state_dict()[name])
    assert not torch.equal(a.head[0].weight, c.head[0].weight)


def test_embed_rejects_wrong_input_size() -> None:
    net = SiameseNet(SiameseConfig(input_size=32))
    with pytest.raises(DatasetError, match="32, 32"):
        net.embed(torch.zeros(1, 3, 64, 64))


def test_to_input_resizes_by_area_and_scales() -> None:
    image = np.zeros((1, 4, 4, 3), dtype=np.uint8)
    image[0, :2, :2, 0] = [[0, 100], [200, 40]]  # INTER_AREA averages to 85
    image[0, 2:, 2:] = 255
    x = to_input(image, 2)
    assert x.shape == (1, 3, 2, 2) and x.dtype == torch.float32
    assert float(x[0, 0, 0, 0]) == pytest.approx(85 / 255)
    assert torch.allclose(x[0, :, 1, 1], torch.ones(3))
    assert float(x[0, 1, 0, 0]) == 0.0
    batch = to_input(np.full((3, 96, 96, 3), 128, dtype=np.uint8), 64)
    assert batch.shape == (3, 3, 64, 64)
    with pytest.raises(DatasetError, match="uint8"):
        to_input(np.zeros((1, 4, 4, 3), dtype=np.float32), 2)
    with pytest.raises(DatasetError, match="N, H, W, 3"):
        to_input(np.zeros((4, 4, 3), dtype=np.uint8), 2)


def test_augment_is_mild_seeded_and_optional() -> None:
    cfg = SiameseConfig(input_size=32)
    x = torch.rand(4, 3, 32, 32, generator=torch.Generator().manual_seed(0))
    a = augment(x, cfg, torch.Generator().manual_seed(7))
    b = augment(x, cfg, torch.Generator().manual_seed(7))
    c = augment(x, cfg, torch.Generator().manual_seed(8))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert float(a.min()) >= 0.0 and float(a.max()) <= 1.0
    off = SiameseConfig(input_size=32, augment=False)
    assert torch.equal(augment(x, off, torch.Generator().manual_seed(7)), x)
    # a flat image stays flat up to brightness and noise: mild
    flat = torch.full((1, 3, 32, 32), 0.5)
    assert float((augment(flat, cfg, torch.Generator().manual_seed(1)) - 0.5).abs().mean()) < 0.1


def test_augment_around_a_centre_scales_the_object_not_the_background() -> None:
    cfg = SiameseConfig(input_size=32, aug_noise_std=0.0, aug_shift_px=0)  # the gain alone
    background = torch.full((1, 3, 32, 32), 0.6)
    x = background.repeat(6, 1, 1, 1)
    x[:, :, 10:14, 10:14] = 0.9  # a small object on the fixed background
    plain = augment(x, cfg, torch.Generator().manual_seed(3))
    centred = augment(x, cfg, torch.Generator().manual_seed(3), background)
    assert float((plain[:, :, 0, 0] - 0.6).abs().max()) > 0.01  # the background moves
    assert torch.allclose(centred[:, :, 0, 0], background[:, :, 0, 0])  # it stays
    gain = (centred[:, 0, 12, 12] - 0.6) / 0.3  # the same draws scale the object's deviation
    assert float((gain - 1).abs().max()) <= cfg.aug_brightness + 1e-6
    assert torch.allclose(gain, plain[:, 0, 12, 12] / 0.9, atol=1e-6)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("input_size", 8, "input_size"),
        ("input_size", 64.0, "input_size"),
        ("margin", 0.0, "margin"),
        ("conv_channels", (20,), "conv_channels"),
        ("optimum_anchor_fraction", 1.5, "optimum_anchor_fraction"),
        ("pixel_threshold", 255, "pixel_threshold"),
        ("lr", float("nan"), "lr"),
        ("train_precision", "fp16", "train_precision"),
    ],
)
def test_config_rejects_bad_values(field: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        SiameseConfig(**{field: value})


def test_config_round_trips_through_json_dict() -> None:
    cfg = SiameseConfig(input_size=96, fc_dims=(400, 10))
    assert SiameseConfig.from_dict(cfg.to_dict()) == cfg
    # A checkpoint written when Eq. 6's norm was an SN field still loads.
    assert SiameseConfig.from_dict({**cfg.to_dict(), "norm": "minmax"}) == cfg
    with pytest.raises(ConfigError, match="unknown"):
        SiameseConfig.from_dict({**cfg.to_dict(), "dropout": 0.5})


def test_precision_is_recorded_resolved_and_fp32_keeps_the_old_records() -> None:
    fp32, bf16 = (SiameseConfig(train_precision=p) for p in ("fp32", "bf16"))
    # fp32 is what every SN before the field trained in: its record is the old one, and a
    # record without the field reads back as fp32 (not as the default "auto").
    assert "train_precision" not in fp32.to_dict()
    assert SiameseConfig.from_dict(fp32.to_dict()) == fp32
    assert bf16.to_dict()["train_precision"] == "bf16"
    assert SiameseConfig.from_dict(bf16.to_dict()) == bf16
    assert SiameseConfig().train_precision == "fp32"  # the reference arithmetic
    resolved = SiameseConfig(train_precision="auto").resolved("cpu")
    assert resolved.train_precision == resolve_precision("auto", "cpu") != "auto"
    assert fp32.resolved("cpu") == fp32 and bf16.resolved("cpu") == bf16


def test_centring_subtracts_the_mean_it_was_given_and_only_when_configured() -> None:
    centred = SiameseConfig()
    plain = dataclasses.replace(centred, centre_inputs=False)
    x = torch.rand(5, 3, 32, 32)
    a, b = SiameseNet(centred, seed=2), SiameseNet(plain, seed=2)
    a.set_input_mean(x)
    b.set_input_mean(x)  # not centring: stays zero
    with torch.no_grad():
        assert torch.equal(a.embed(x), b.embed(x - x.mean(dim=0, keepdim=True)))
        assert not torch.equal(a.embed(x), b.embed(x))
    assert torch.count_nonzero(b.input_mean) == 0
    # Saved with the weights only when centring: uncentred checkpoints keep their old keys.
    assert "input_mean" in a.state_dict() and "input_mean" not in b.state_dict()


def test_centring_is_recorded_and_old_records_read_as_uncentred() -> None:
    assert SiameseConfig().to_dict()["centre_inputs"] is True
    plain = SiameseConfig(centre_inputs=False)
    assert "centre_inputs" not in plain.to_dict()
    assert SiameseConfig.from_dict(plain.to_dict()) == plain
    with pytest.raises(ConfigError, match="centre_inputs"):
        SiameseConfig(centre_inputs=1)


def test_pool_before_relu_is_table_i_order_bit_for_bit() -> None:
    """The net runs conv -> pool -> ReLU; Table I's conv -> ReLU -> pool gives the same values
    and the same gradients (max and ReLU commute), so the reorder is free."""
    net = SiameseNet(SiameseConfig(), seed=4)
    conv1, pool1, relu1, conv2, pool2, relu2 = net.features
    table_i = torch.nn.Sequential(conv1, relu1, pool1, conv2, relu2, pool2)
    x = torch.rand(6, 3, 32, 32).contiguous(memory_format=torch.channels_last)
    x[:, :, :8] = 0.0  # flat regions: ties and all-negative windows in the pools
    grads = []
    for features in (net.features, table_i):
        net.zero_grad()
        out = features(x)
        (out * torch.linspace(-1, 1, out.numel()).reshape(out.shape)).sum().backward()
        grads.append((out.detach(), [p.grad.clone() for p in features.parameters()]))
    (out_a, grad_a), (out_b, grad_b) = grads
    assert torch.equal(out_a, out_b)
    assert all(torch.equal(a, b) for a, b in zip(grad_a, grad_b, strict=True))
