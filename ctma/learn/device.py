"""Where the networks and updates run: ``--device auto|cpu|cuda``.

The engine is numpy and stays on the CPU; the policies, their forwards and the REINFORCE updates move to the
chosen device. The device is a runtime option, not part of a config: a run started on a GPU resumes on a CPU
and the other way round (checkpoints hold CPU tensors), and both compute the same maths (results agree to
float rounding, not bit for bit: GPU kernels sum in other orders).
"""

from __future__ import annotations

import torch

from ctma.config import ConfigError

DEVICE_CHOICES = ("auto", "cpu", "cuda")


def resolve_device(device: str | torch.device | None = "auto") -> torch.device:
    """The torch device a ``--device`` value names.

    Args:
        device: ``"auto"`` (a CUDA GPU when one is available, else the CPU), ``"cpu"``, ``"cuda"`` or
            ``"cuda:N"``, a ``torch.device``, or None (= ``"auto"``).

    Raises:
        ConfigError: For an unknown name, or a CUDA device when no CUDA GPU is available (one line saying
            what is allowed).
    """
    name = check_device_name("auto" if device is None else device)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ConfigError(
            f"device {device!r} asked for, but no CUDA GPU is available to torch {torch.__version__}; "
            "use --device cpu (or auto)"
        )
    index = name.partition(":")[2]
    count = torch.cuda.device_count()
    if index and int(index) >= count:
        raise ConfigError(f"device {device!r}: only {count} CUDA device(s), cuda:0..cuda:{count - 1}")
    return torch.device(name)


def check_device_name(device: str | torch.device) -> str:
    """Check that ``device`` names a device (``auto``, ``cpu``, ``cuda``, ``cuda:N``) without asking whether
    this machine has it: for a driver that sends work to other machines (a Ray cluster's GPU nodes).

    Returns:
        The name, lower-cased and stripped.

    Raises:
        ConfigError: For anything else (one line saying what is allowed).
    """
    if isinstance(device, torch.device):
        name = str(device)
    elif isinstance(device, str):
        name = device.strip().lower()
    else:
        raise ConfigError(f"device must be one of {', '.join(DEVICE_CHOICES)}, got {device!r}")
    if name in DEVICE_CHOICES:
        return name
    if name.startswith("cuda:"):
        if not name.partition(":")[2].isdigit():
            raise ConfigError(f"device {device!r}: the CUDA index must be a number, e.g. cuda:0")
        return name
    raise ConfigError(f"device must be one of {', '.join(DEVICE_CHOICES)} (or cuda:N), got {device!r}")


def wants_cuda(device: str) -> bool:
    """Whether a device name asks for a CUDA GPU explicitly (``cuda`` or ``cuda:N``; ``auto`` does not)."""
    return check_device_name(device).startswith("cuda")


__all__ = ["DEVICE_CHOICES", "check_device_name", "resolve_device", "wants_cuda"]
