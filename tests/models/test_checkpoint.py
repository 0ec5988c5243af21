"""Checkpoints: generic safetensors + JSON round trip, the SN's, and clear errors when broken."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from siamgrasp.errors import DatasetError, SiamgraspError
from siamgrasp.models.checkpoint import META_FILE, WEIGHTS_FILE, load_checkpoint, save_checkpoint
from siamgrasp.models.siamese import SiameseConfig, SiameseNet, load_siamese, save_siamese, to_input
from siamgrasp.models.teaching import TeachingSignal

torch.set_num_threads(1)
CFG = SiameseConfig(input_size=32, lr=3e-4)
TEACHING = TeachingSignal(pixel_threshold=25, count_threshold=120.5, balanced_accuracy=0.95)


def test_generic_round_trip(tmp_path: Path) -> None:
    state = {"w": torch.arange(6, dtype=torch.float32).reshape(2, 3), "n": torch.tensor([3])}
    save_checkpoint(tmp_path / "ck", state, {"a": 1, "b": [1, 2]}, {"note": "x"})
    loaded, config, extra = load_checkpoint(tmp_path / "ck")
    assert set(loaded) == {"w", "n"}
    assert torch.equal(loaded["w"], state["w"]) and torch.equal(loaded["n"], state["n"])
    assert config == {"a": 1, "b": [1, 2]} and extra == {"note": "x"}
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == [META_FILE, WEIGHTS_FILE]
    assert json.loads((tmp_path / "ck" / META_FILE).read_text())["format_version"] == 1


def _saved(tmp_path: Path) -> tuple[Path, SiameseNet]:
    net = SiameseNet(CFG, seed=5)
    return save_siamese(tmp_path / "sn", net, CFG, TEACHING, {"stage": "score"}), net


def test_siamese_round_trip_gives_identical_outputs(tmp_path: Path) -> None:
    directory, net = _saved(tmp_path)
    loaded, cfg, teaching = load_siamese(directory)
    assert cfg == CFG and teaching == TEACHING
    images = np.random.default_rng(0).integers(0, 256, (3, 48, 48, 3), dtype=np.uint8)
    x = to_input(images, CFG.input_size)
    with torch.no_grad():
        assert torch.equal(net.eval().embed(x), loaded.embed(x))
    assert load_checkpoint(directory)[2]["stage"] == "score"


def test_siamese_round_trip_keeps_the_input_centring(tmp_path: Path) -> None:
    net = SiameseNet(CFG, seed=5)
    net.set_input_mean(torch.rand(4, 3, CFG.input_size, CFG.input_size))
    loaded = load_siamese(save_siamese(tmp_path / "sn", net, CFG, TEACHING))[0]
    assert torch.count_nonzero(net.input_mean) > 0
    assert torch.equal(loaded.input_mean, net.input_mean)


def test_missing_and_truncated_files_are_dataset_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="missing"):
        load_siamese(tmp_path / "nothing")
    directory, _ = _saved(tmp_path)
    weights = directory / WEIGHTS_FILE
    weights.write_bytes(weights.read_bytes()[:1000])
    with pytest.raises(DatasetError, match="unreadable") as info:
        load_siamese(directory)
    assert "\n" not in str(info.value)


def test_malformed_json_and_bad_config_are_dataset_errors(tmp_path: Path) -> None:
    directory, _ = _saved(tmp_path)
    meta_path = directory / META_FILE
    meta = json.loads(meta_path.read_text())
    meta_path.write_text("{not json")
    with pytest.raises(DatasetError, match="not valid JSON"):
        load_siamese(directory)
    meta_path.write_text(json.dumps({**meta, "config": {**meta["config"], "input_size": 64}}))
    # The first tensor whose shape the config does not fit is named (the input centring).
    with pytest.raises(DatasetError, match=r"weight 'input_mean' is \(1, 3, 32, 32\)"):
        load_siamese(directory)
    meta_path.write_text(json.dumps({**meta, "config": {**meta["config"], "margin": -1}}))
    with pytest.raises(DatasetError, match="margin"):
        load_siamese(directory)
    meta_path.write_text(json.dumps({**meta, "extra": {"model": "ssd"}}))
    with pytest.raises(DatasetError, match="not an SN checkpoint"):
        load_siamese(directory)


def test_non_finite_weights_are_refused(tmp_path: Path) -> None:
    state = {"w": torch.tensor([1.0, float("nan")])}
    save_checkpoint(tmp_path / "ck", state, {}, None)
    with pytest.raises(SiamgraspError, match="not finite"):
        load_checkpoint(tmp_path / "ck")
