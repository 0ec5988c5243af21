"""Checkpoints as safetensors weights plus a JSON config: loading a shared one runs no code.

A checkpoint is a directory holding two files:

- `weights.safetensors`: the state dict, tensors only;
- `checkpoint.json`: `{"format": ..., "format_version": 1, "config": {...}, "extra": {...}}`,
  where `config` rebuilds the model and `extra` carries anything else JSON can hold (a
  calibrated teaching signal, provenance, training figures).

Files are written to a temporary name and renamed, so a crash never leaves a half-written
file under the final name. Every problem reading one back is a one-line `DatasetError`.
"""

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from siamgrasp.errors import DatasetError

WEIGHTS_FILE = "weights.safetensors"
META_FILE = "checkpoint.json"
FORMAT = "siamgrasp-checkpoint"
FORMAT_VERSION = 1


def save_checkpoint(
    directory: str | Path,
    state_dict: dict[str, torch.Tensor],
    config: dict[str, Any],
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write `state_dict` and the JSON-serialisable `config`/`extra` into `directory`.

    The directory is created if needed; existing checkpoint files in it are replaced.
    Returns the directory path.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    tensors = {name: t.detach().cpu().contiguous().clone() for name, t in state_dict.items()}
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "config": config,
        "extra": extra or {},
    }
    # allow_nan=False: a NaN in a config is a bug, and strict JSON readers reject it.
    meta_text = json.dumps(meta, indent=2, sort_keys=True, allow_nan=False)
    atomic_write(out / WEIGHTS_FILE, lambda tmp: save_file(tensors, str(tmp)))
    atomic_write(out / META_FILE, lambda tmp: tmp.write_text(meta_text + "\n"))
    return out


def load_checkpoint(
    directory: str | Path,
) -> tuple[dict[str, torch.Tensor], dict[str, Any], dict[str, Any]]:
    """Read a checkpoint written by `save_checkpoint`: returns `(state_dict, config, extra)`.

    Raises `DatasetError` (one line) when a file is missing, malformed, of another format,
    or holds a non-finite weight.
    """
    src = Path(directory)
    meta = _read_meta(src / META_FILE)
    state_dict = _read_weights(src / WEIGHTS_FILE)
    return state_dict, meta["config"], meta["extra"]


def checkpoint_extra(directory: str | Path) -> dict[str, Any]:
    """The `extra` dict of a checkpoint, without reading its weights."""
    return _read_meta(Path(directory) / META_FILE)["extra"]


def _read_meta(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise DatasetError(f"checkpoint file missing: {path}")
    try:
        meta = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"checkpoint file {path} is not valid JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise DatasetError(f"{path} is not a {FORMAT} file")
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(
            f"{path} has format_version {meta.get('format_version')!r}, "
            f"this code reads {FORMAT_VERSION}"
        )
    for key in ("config", "extra"):
        if not isinstance(meta.get(key), dict):
            raise DatasetError(f"{path} lacks a '{key}' object")
    return meta


def _read_weights(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise DatasetError(f"checkpoint file missing: {path}")
    try:
        state_dict = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DatasetError(f"checkpoint weights {path} are unreadable: {message}") from None
    for name, tensor in state_dict.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise DatasetError(f"checkpoint weights {path}: tensor '{name}' is not finite")
    return state_dict


def atomic_write(final: Path, write: Any) -> None:
    """Call `write(tmp_path)`, fsync, then rename onto `final`."""
    tmp = final.with_name(final.name + ".tmp")
    write(tmp)
    with open(tmp, "rb") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, final)


def check_state_dict_shapes(
    expected: dict[str, torch.Tensor], loaded: dict[str, torch.Tensor], where: str
) -> None:
    """Raise `DatasetError` unless `loaded` has exactly `expected`'s names, shapes and dtypes."""
    missing = sorted(set(expected) - set(loaded))
    unexpected = sorted(set(loaded) - set(expected))
    if missing or unexpected:
        raise DatasetError(
            f"{where}: weights do not match the config (missing {missing[:3]}, "
            f"unexpected {unexpected[:3]})"
        )
    for name, tensor in expected.items():
        got = loaded[name]
        if got.shape != tensor.shape or got.dtype != tensor.dtype:
            raise DatasetError(
                f"{where}: weight '{name}' is {tuple(got.shape)} {got.dtype}, "
                f"the config needs {tuple(tensor.shape)} {tensor.dtype}"
            )
