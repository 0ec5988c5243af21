"""Where the networks run: "cpu", "cuda", or "auto" (cuda when this machine has it).

The CPU is the reference device: every recorded hash was made there, bit-reproducibly for a
torch thread count. CUDA runs with torch's deterministic algorithms (repeatable on one card and
software stack), but its float sums differ from the CPU's, so weights, S and therefore every
later version's hash differ between devices; the stages record a non-CPU device in their
provenance so that the two are never mixed up.
"""

import functools
import os
from pathlib import Path
from typing import Literal, get_args

import torch

from siamgrasp.config_checks import one_of
from siamgrasp.errors import ConfigError

Device = Literal["auto", "cpu", "cuda"]
DEVICES = get_args(Device)
REFERENCE_DEVICE = "cpu"
# A network's training arithmetic: "bf16" autocasts the forward pass (weights, loss and Adam
# stay fp32); "auto" is resolved by `resolve_precision` before training and recorded so.
Precision = Literal["auto", "fp32", "bf16"]
PRECISIONS = get_args(Precision)
# What every record made before a network had a precision field trained in.
REFERENCE_PRECISION = "fp32"


def resolve_device(name: str) -> str:
    """ "cpu" or "cuda" for a DEVICES name; ConfigError when cuda is asked for and absent."""
    one_of("device", "device", name, DEVICES)
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else REFERENCE_DEVICE
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError("device cuda was asked for, but torch sees no CUDA device here")
        _deterministic_cuda()
    return name


def device_facts(device: str) -> dict[str, str]:
    """What a stage adds to its provenance config: nothing on the reference device (so CPU
    keys are those of every earlier record), the device otherwise."""
    return {} if device == REFERENCE_DEVICE else {"device": device}


def _deterministic_cuda() -> None:
    # cuBLAS needs a fixed workspace for deterministic matmuls (set before its first call).
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.backends.cudnn.benchmark = False


def resolve_precision(name: str, device: str) -> str:
    """ "fp32" or "bf16" for a training precision name; "auto" is bf16 where `device` has bf16
    units (autocast there is faster; elsewhere it is emulated and slower), fp32 otherwise."""
    if name != "auto":
        return name
    if device == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if _cpu_has_bf16_units() else "fp32"


@functools.cache
def _cpu_has_bf16_units() -> bool:
    # x86 AMX or AVX512-BF16, as Linux reports them; other systems keep fp32.
    try:
        flags = Path("/proc/cpuinfo").read_text().split()
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags
