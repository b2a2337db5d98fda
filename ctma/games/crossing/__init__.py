"""The Crossing game: two apple piles, a local optimum near the spawn and a rich pile 37 cells away.

* :class:`CrossingVecEnv` — the batched engine (numpy, leading env axis).
* :class:`ReferenceCrossing` — a plain one-agent-at-a-time implementation to read against docs/crossing.md.
* :func:`parallel_env` / :func:`env` / :func:`raw_env` — the PettingZoo ``ParallelEnv`` and AEC forms,
  defined in :mod:`ctma.games.crossing.crossing_v0`. The package re-exports them the way PettingZoo's env
  modules expose them, so it can stand in for such a module: ``from ctma.games.crossing import env`` or
  ``pettingzoo.test.max_cycles_test(ctma.games.crossing)``.

Registered ids: ``"crossing-v0"`` (PettingZoo ParallelEnv), ``"crossing-aec-v0"`` (PettingZoo AEC env) and
``"crossing-vec-v0"`` (batched engine); :class:`CrossingConfig` is the ``"game"`` registered for
``"crossing-vec-v0"`` (see :mod:`ctma.sims.protocol`).
"""

from __future__ import annotations

from typing import Any

from ctma import registry
from ctma.games.crossing import rules as _follower_rules  # noqa: F401 (registers its follower rules)
from ctma.games.crossing.config import CrossingConfig, RulesConfig, Zone
from ctma.games.crossing.types import CrossingEvents, CrossingStep
from ctma.sims.protocol import register_game_config

_LAZY = {
    "CrossingVecEnv": "ctma.games.crossing.engine",
    "unpack_observations": "ctma.games.crossing.engine",
    "ReferenceCrossing": "ctma.games.crossing.reference",
    "parallel_env": "ctma.games.crossing.crossing_v0",
    "env": "ctma.games.crossing.crossing_v0",
    "raw_env": "ctma.games.crossing.crossing_v0",
    "CrossingParallelEnv": "ctma.games.crossing.crossing_v0",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ctma.games.crossing' has no attribute {name!r}")


def _make_parallel_env(**kwargs: Any) -> Any:
    from ctma.games.crossing.crossing_v0 import parallel_env

    return parallel_env(**kwargs)


def _make_aec_env(**kwargs: Any) -> Any:
    from ctma.games.crossing.crossing_v0 import env

    return env(**kwargs)


def _make_vec_env(**kwargs: Any) -> Any:
    from ctma.games.crossing.engine import CrossingVecEnv

    return CrossingVecEnv(**kwargs)


registry.register(
    "sim", "crossing-v0", _make_parallel_env, description="the Crossing (PettingZoo ParallelEnv)"
)
registry.register("sim", "crossing-aec-v0", _make_aec_env, description="the Crossing (PettingZoo AEC env)")
registry.register("sim", "crossing-vec-v0", _make_vec_env, description="the Crossing (batched numpy engine)")
register_game_config(CrossingConfig, description="the Crossing")

# The Crossing's own cultures (pacifist, pacifist_follower, ...) register with the game.
from ctma.games.crossing import cultures as _cultures  # noqa: E402, F401

__all__ = [
    "CrossingConfig",
    "CrossingEvents",
    "CrossingStep",
    "CrossingVecEnv",
    "ReferenceCrossing",
    "RulesConfig",
    "Zone",
    "env",
    "parallel_env",
    "raw_env",
    "unpack_observations",
]
