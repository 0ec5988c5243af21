"""What every benchmark record says about the machine it was measured on."""

import os
import platform
from pathlib import Path


def machine_record() -> dict:
    """Platform, CPU (model, caches, the SIMD level torch uses: float sums, hence hashes, are
    bit-identical only on one kind of CPU), CPU count and the load when the measurement
    started (shared cores: the load says how far absolute times can be trusted;
    `load_average_at_end` is added last)."""
    import torch

    return {
        "platform": platform.platform(),
        "cpu": cpu_facts(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cpus": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
    }


def cpu_facts() -> dict:
    facts: dict = {}
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return facts
    for line in lines:
        key, _, value = line.partition(":")
        key = key.strip()
        if key in ("model name", "model", "stepping", "cache size") and key not in facts:
            facts[key] = value.strip()
    return facts
