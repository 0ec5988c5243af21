"""SSD checkpoints: safetensors weights + JSON config via `siamgrasp.models.checkpoint`.

Never pickle: loading a shared checkpoint runs no code. The JSON records the full
`SSDConfig`, so `load_ssd` rebuilds the same architecture before loading the weights;
`extra` carries provenance and training figures chosen by the caller (the pipeline).
"""

from pathlib import Path
from typing import Any

from siamgrasp.errors import DatasetError, SiamgraspError
from siamgrasp.models.checkpoint import check_state_dict_shapes, load_checkpoint, save_checkpoint
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.network import GraspSSD

MODEL_KIND = "grasp-ssd"


def save_ssd(
    directory: str | Path, model: GraspSSD, cfg: SSDConfig, extra: dict[str, Any] | None = None
) -> Path:
    """Write `model`'s weights and `cfg` into `directory`; returns the directory."""
    config = {"model": MODEL_KIND, "ssd": cfg.to_dict()}
    return save_checkpoint(directory, model.state_dict(), config, extra)


def load_ssd(directory: str | Path) -> tuple[GraspSSD, SSDConfig]:
    """Rebuild the model of a `save_ssd` checkpoint (eval mode, CPU) and its config."""
    model, cfg, _ = load_ssd_with_extra(directory)
    return model, cfg


def load_ssd_with_extra(directory: str | Path) -> tuple[GraspSSD, SSDConfig, dict[str, Any]]:
    """As `load_ssd`, plus the checkpoint's `extra` dict."""
    state_dict, config, extra = load_checkpoint(directory)
    if config.get("model") != MODEL_KIND or not isinstance(config.get("ssd"), dict):
        raise DatasetError(f"{directory} is not a {MODEL_KIND} checkpoint")
    try:
        cfg = SSDConfig.from_dict(config["ssd"])
    except (SiamgraspError, TypeError) as exc:
        raise DatasetError(f"{directory}: SSD config does not load: {exc}") from None
    model = GraspSSD(cfg)
    check_state_dict_shapes(model.state_dict(), state_dict, str(directory))
    model.load_state_dict(state_dict)
    model.eval()
    return model, cfg, extra
