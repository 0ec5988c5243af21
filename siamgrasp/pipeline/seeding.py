"""Derived seeds: every random draw of a stage comes from its seed and a named purpose."""

import hashlib

import numpy as np


def derive_seed(seed: int, *parts: int | str) -> int:
    """A 63-bit seed for one purpose (e.g. `derive_seed(seed, "scene", 12)`), stable across runs."""
    text = ":".join([str(seed), *map(str, parts)])
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1


def rng_for(seed: int, *parts: int | str) -> np.random.Generator:
    return np.random.default_rng(derive_seed(seed, *parts))
