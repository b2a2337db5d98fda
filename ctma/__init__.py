"""ctma: cross-functional team multi-agent reinforcement learning.

The public face:

* :func:`make` — build a registered sim, e.g. ``ctma.make("crossing-v0", rules="clean")``.
* :class:`Pipeline` and :class:`PipelineConfig` — the four CTMA steps as one resumable run.
* :func:`load_config` — a config model from a YAML file with ``key=value`` overrides.
* :mod:`ctma.registry` — register and look up sims, cultures and roles; :mod:`ctma.testing` — the conformance
  checks for plugins.

Example::

    import ctma

    config = ctma.load_config(ctma.PipelineConfig, "team.yaml", ["seed=3"])
    results = ctma.Pipeline(config, "runs/team").run()

``Pipeline``, ``PipelineConfig`` and ``load_config`` are imported on first use, so ``import ctma`` stays light
(no torch).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ctma import plugins as _plugins  # noqa: F401  (declares the built-in plugins to the registry)
from ctma import registry
from ctma.version import __version__


def make(id: str, **overrides: Any) -> Any:
    """Build the sim registered under ``id`` (e.g. ``"crossing-v0"``) with keyword ``overrides``."""
    return registry.make("sim", id, **overrides)


# Public names imported on first use: attribute -> the module that defines it.
_LAZY: dict[str, str] = {
    "Pipeline": "ctma.pipeline",
    "PipelineConfig": "ctma.pipeline",
    "load_config": "ctma.config",
}

if TYPE_CHECKING:
    from ctma.config import load_config
    from ctma.pipeline import Pipeline, PipelineConfig


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ctma' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = ["Pipeline", "PipelineConfig", "__version__", "load_config", "make", "registry"]
