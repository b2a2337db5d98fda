"""ctma: cross-functional team multi-agent reinforcement learning.

The public face:

* :func:`make` — build a registered sim, e.g. ``ctma.make("crossing-v0", rules="clean")``.
* :mod:`ctma.registry` — register and look up sims, cultures and roles.
"""

from __future__ import annotations

from typing import Any

from ctma import registry

__version__ = "0.1.0"


def make(id: str, **overrides: Any) -> Any:
    """Build the sim registered under ``id`` (e.g. ``"crossing-v0"``) with keyword ``overrides``."""
    return registry.make("sim", id, **overrides)


__all__ = ["make", "registry", "__version__"]
