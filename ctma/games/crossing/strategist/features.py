"""What the strategist perceives of the Crossing: its variants as perception sources, and the features.

The favourability goal and the :data:`FEATURE_NAMES` a master policy tells problems apart by are computed from
the protocol's map by the core's perception (:mod:`ctma.roles.strategist.perception`), the same for every
game. What is the Crossing's is what it perceives: a :class:`~ctma.games.crossing.variants.Variant` (a map of
the family a master policy trains on) is read as its game config's map under the variant's name, registered here
as a perception source (:func:`~ctma.roles.strategist.perception.register_perception_source`), so that
``perceive(variant)`` works wherever the Crossing's plugin is loaded. The perception's names are re-exported.
"""

from __future__ import annotations

from collections.abc import Sequence

from ctma.games.crossing.variants import Variant
from ctma.roles.strategist.perception import (
    FEATURE_NAMES,
    PerceivedProblem,
    PerceptionSource,
    Terrain,
    perceive,
    register_perception_source,
    terrain_of,
)


def variant_terrain(variant: Variant, spawn: Sequence[tuple[int, int]] | None = None) -> Terrain:
    """What a Crossing variant shows: its map's food and walls, its spawn points (or ``spawn``), its name."""
    config = variant.config()
    return Terrain(
        config.grid.apples.copy(),
        config.grid.walls.copy(),
        tuple(spawn or config.spawns),
        variant.name,
        config.grid.to_text(),
    )


register_perception_source(Variant, variant_terrain)

__all__ = [
    "FEATURE_NAMES",
    "PerceivedProblem",
    "PerceptionSource",
    "Terrain",
    "perceive",
    "terrain_of",
    "variant_terrain",
]
