"""Every random stream in ctma comes from here: explicit seeds, no global RNG state.

A run has one root seed. Components ask for child streams by name, so adding a new consumer of randomness does
not shift the streams of the others.
"""

from __future__ import annotations

import hashlib

import numpy as np
import torch


def derive_seed(seed: int, *names: str | int) -> int:
    """A 63-bit seed derived deterministically from ``seed`` and a path of names."""
    text = "/".join([str(seed), *map(str, names)]).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") >> 1


def numpy_rng(seed: int, *names: str | int) -> np.random.Generator:
    """A numpy Generator for the stream ``names`` of the root ``seed``."""
    return np.random.default_rng(derive_seed(seed, *names))


def torch_generator(seed: int, *names: str | int) -> torch.Generator:
    """A CPU torch Generator for the stream ``names`` of the root ``seed``."""
    generator = torch.Generator()
    generator.manual_seed(derive_seed(seed, *names))
    return generator
