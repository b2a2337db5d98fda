"""The Crossing's scripted followers, registered as follower roles ``"zone-seeking"`` and ``"food-seeking"``.

* ``"zone-seeking"`` (:class:`ZoneSeekingFollower`): walks to the target zone it sees and waits there
  (:class:`~ctma.games.crossing.scripted.ZoneSeekingActor`).
* ``"food-seeking"`` (:class:`FoodSeekingFollower`): ignores zones, walks to the nearest food it sees (the
  local optimum of the paper's baseline, written by hand; :class:`~ctma.games.crossing.scripted.FoodSeekingActor`).

Both read the Crossing's observation layers (the capability ``crossing-observations``), so they are the game's
own: the Crossing's plugin (:mod:`ctma.games.crossing.plugin`) registers them. Their base,
:class:`~ctma.roles.scripted.ScriptedFollower`, is the core's and knows no game.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from ctma.config import StrictModel
from ctma.games.crossing.scripted import FoodSeekingActor, ZoneSeekingActor
from ctma.roles.base import register_role
from ctma.roles.capabilities import CROSSING_OBSERVATIONS
from ctma.roles.scripted import ScriptedFollower


class ZoneSeekingConfig(StrictModel):
    """Parameters of the zone-seeking follower."""

    explore: float = Field(0.05, ge=0.0, le=1.0, description="probability of a random move or rotation")


@register_role("follower", "zone-seeking")
class ZoneSeekingFollower(ScriptedFollower):
    """Walks to the target zone it sees and waits there; otherwise heads east (scripted)."""

    Config = ZoneSeekingConfig
    actor_class = ZoneSeekingActor
    requires: ClassVar[frozenset[str]] = frozenset({CROSSING_OBSERVATIONS})  # the actor reads its layers


class FoodSeekingConfig(StrictModel):
    """Parameters of the food-seeking follower."""

    turn: float = Field(0.25, ge=0.0, le=1.0, description="probability of a random rotation while wandering")


@register_role("follower", "food-seeking")
class FoodSeekingFollower(ScriptedFollower):
    """Ignores zones: walks to the nearest food it sees, else wanders (scripted)."""

    Config = FoodSeekingConfig
    actor_class = FoodSeekingActor
    requires: ClassVar[frozenset[str]] = frozenset({CROSSING_OBSERVATIONS})  # the actor reads its layers


__all__ = ["FoodSeekingConfig", "FoodSeekingFollower", "ZoneSeekingConfig", "ZoneSeekingFollower"]
