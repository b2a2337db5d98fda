"""ctma's own plugins: the modules whose import registers the built-in sims, cultures and roles.

The registry (:mod:`ctma.registry`) is the bottom layer and names nothing above it; this module, imported by
the top-level package, declares the built-ins to it. They are imported on the registry's first lookup, so
``import ctma`` stays light.
"""

from __future__ import annotations

from ctma import registry

BUILTIN_PLUGINS: tuple[str, ...] = (
    "ctma.cultures",  # culture: pacifist, pacifist_follower, ...
    "ctma.roles",  # scout, follower (and the scripted followers)
    "ctma.roles.leaders",  # leader: none, trajectory, paper-T1..T8, goal-*, feedback, drone
    "ctma.roles.strategist",  # strategist: fixed, simulate (the Crossing's plugin registers its own)
)
"""The modules registering ctma's built-in entries, in the order they are imported."""

registry.add_plugin_modules(*BUILTIN_PLUGINS)
# The Crossing (ctma.games.crossing) is not listed: like any game, it is an entry point of the group
# "ctma.plugins" (pyproject.toml), loaded on the registry's first lookup.

__all__ = ["BUILTIN_PLUGINS"]
