"""Device choice: auto falls back to the CPU, cuda without a GPU is one line, checkpoints move."""

import pytest
import torch

from siamgrasp.errors import ConfigError
from siamgrasp.models.device import device_facts, resolve_device
from siamgrasp.models.siamese import SiameseConfig, SiameseNet, load_siamese, save_siamese
from siamgrasp.models.ssd import SSDConfig, build_ssd, load_ssd, save_ssd
from siamgrasp.models.teaching import TeachingSignal
from siamgrasp.pipeline.threads import STAGE_THREADS, pin_process_threads

HAS_CUDA = torch.cuda.is_available()


def test_auto_is_cuda_exactly_when_torch_sees_one():
    assert resolve_device("auto") == ("cuda" if HAS_CUDA else "cpu")
    assert resolve_device("cpu") == "cpu"


@pytest.mark.skipif(HAS_CUDA, reason="this machine has a CUDA device")
def test_cuda_without_a_gpu_is_a_one_line_config_error():
    with pytest.raises(ConfigError, match="no CUDA device") as caught:
        resolve_device("cuda")
    assert "\n" not in str(caught.value)


def test_an_unknown_device_is_refused():
    with pytest.raises(ConfigError, match="'tpu'"):
        resolve_device("tpu")


def test_only_a_non_reference_device_enters_provenance():
    # CPU provenance keys stay those of every earlier record; another device's differ.
    assert device_facts("cpu") == {}
    assert device_facts("cuda") == {"device": "cuda"}


DEVICES = ["cpu"] + (["cuda"] if HAS_CUDA else [])


@pytest.mark.parametrize("device", DEVICES)
def test_checkpoints_load_onto_the_device_asked_for(tmp_path, device):
    ssd_cfg = SSDConfig.of(width=8)
    save_ssd(tmp_path / "ssd", build_ssd(ssd_cfg, seed=1), ssd_cfg)
    model, _ = load_ssd(tmp_path / "ssd", device)
    assert {p.device.type for p in model.parameters()} == {device}
    assert model.anchors.device.type == device
    sn_cfg = SiameseConfig(input_size=32)
    teaching = TeachingSignal(pixel_threshold=30, count_threshold=10.0, balanced_accuracy=1.0)
    save_siamese(tmp_path / "sn", SiameseNet(sn_cfg, seed=1), sn_cfg, teaching)
    net, _, _ = load_siamese(tmp_path / "sn", device)
    assert {p.device.type for p in net.parameters()} == {device}


@pytest.mark.skipif(not HAS_CUDA, reason="torch sees no CUDA device on this machine")
def test_a_process_pinned_for_cuda_takes_deterministic_algorithms():
    """A spawned trainer or evaluation worker does not inherit them: pinning sets them."""
    before = torch.are_deterministic_algorithms_enabled()
    try:
        pin_process_threads("cuda")
        assert torch.are_deterministic_algorithms_enabled()
        assert torch.get_num_threads() == STAGE_THREADS
    finally:
        torch.use_deterministic_algorithms(before)


@pytest.mark.skipif(HAS_CUDA, reason="this machine has a CUDA device")
def test_pinning_a_process_for_cuda_without_one_is_the_one_line_error():
    with pytest.raises(ConfigError, match="no CUDA device"):
        pin_process_threads("cuda")
    pin_process_threads("cpu")  # the CPU asks for nothing more
    assert not torch.are_deterministic_algorithms_enabled()
