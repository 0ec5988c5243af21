"""SSD checkpoints: safetensors weights + JSON config via `siamgrasp.models.checkpoint`.

Never pickle: loading a shared checkpoint runs no code. The JSON records the full
`SSDConfig`, so `load_ssd` rebuilds the same architecture before loading the weights;
`extra` carries provenance and training figures chosen by the caller (the pipeline).
"""

from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from siamgrasp.errors import DatasetError, SiamgraspError
from siamgrasp.models.checkpoint import (
    atomic_write,
    check_state_dict_shapes,
    load_checkpoint,
    save_checkpoint,
)
from siamgrasp.models.ssd.config import SSDConfig
from siamgrasp.models.ssd.network import GraspSSD

MODEL_KIND = "grasp-ssd"
# Adam's moments and step count per parameter (Section III-C: training continues, the
# optimiser included, rather than restarting at every stage). Tensors only, as the weights.
OPTIMIZER_FILE = "optimizer.safetensors"
_ADAM_KEYS = ("step", "exp_avg", "exp_avg_sq")


def save_ssd(
    directory: str | Path,
    model: GraspSSD,
    cfg: SSDConfig,
    extra: dict[str, Any] | None = None,
    optimizer: torch.optim.Optimizer | None = None,
) -> Path:
    """Write `model`'s weights and `cfg` (and the optimiser's state) into `directory`."""
    config = {"model": MODEL_KIND, "ssd": cfg.to_dict()}
    out = save_checkpoint(directory, model.state_dict(), config, extra)
    if optimizer is not None:
        tensors = {
            f"{index}.{key}": value.detach().cpu().contiguous().clone()
            for index, state in optimizer.state_dict()["state"].items()
            for key, value in state.items()
        }
        atomic_write(out / OPTIMIZER_FILE, lambda tmp: save_file(tensors, str(tmp)))
    return out


def load_optimizer_state(directory: str | Path) -> dict[int, dict[str, torch.Tensor]] | None:
    """The per-parameter Adam state saved by `save_ssd`, or None when the checkpoint has none."""
    path = Path(directory) / OPTIMIZER_FILE
    if not path.is_file():
        return None
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise DatasetError(f"optimizer state {path} is unreadable: {exc}") from None
    state: dict[int, dict[str, torch.Tensor]] = {}
    for name, tensor in tensors.items():
        index, _, key = name.partition(".")
        if not index.isdigit() or key not in _ADAM_KEYS:
            raise DatasetError(f"optimizer state {path}: unexpected tensor {name!r}")
        state.setdefault(int(index), {})[key] = tensor
    return state


def load_ssd(directory: str | Path, device: str = "cpu") -> tuple[GraspSSD, SSDConfig]:
    """Rebuild the model of a `save_ssd` checkpoint (eval mode, on `device`) and its config.

    Checkpoints hold CPU tensors, so one made on either device loads on either."""
    model, cfg, _ = load_ssd_with_extra(directory, device)
    return model, cfg


def load_ssd_with_extra(
    directory: str | Path, device: str = "cpu"
) -> tuple[GraspSSD, SSDConfig, dict[str, Any]]:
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
    model.to(device).eval()
    return model, cfg, extra
