"""The CTMA roles: scouts, followers, leaders and the strategist (see :mod:`ctma.roles.base`).

Built-in roles register themselves on import: followers ``"reinforce"`` (:class:`ReinforceFollower`) and ``"composed"``
(:class:`ComposedFollower`: per-agent policies of trained teams, each agent switched by registered rules), with the
deprecated ``"split"`` (:class:`SplitFollower`, agents acting with the networks of several trained teams) and
``"handoff"`` (:class:`HandoffFollower`, agents that follow the zone with one trained team, then eat with another),
both configurations of the composed follower now; the leaders of
:mod:`ctma.roles.leaders` and the strategists of :mod:`ctma.roles.strategist` when those packages are
imported.
Build one by id with ``ctma.registry.make("scout", "drone", steps=500)`` or :func:`make_role`. The Crossing's
scouts ``"drone"`` and ``"crawler"`` and their sensors are the game's own (:mod:`ctma.games.crossing.scouts`,
registered with the game); their classes are still importable from here (deprecated path).
"""

from __future__ import annotations

from typing import Any

from ctma.roles.base import (
    ROLE_KINDS,
    Actor,
    Follower,
    GameLike,
    Leader,
    PolicyChoice,
    Role,
    RoleConfig,
    Scout,
    Strategist,
    make_role,
    register_role,
)
from ctma.roles.composed import ComposedActor, ComposedFollower, ComposedFollowerConfig, register_rule, register_view
from ctma.roles.followers import ReinforceFollower, ReinforceFollowerConfig
from ctma.roles.handoff import HandoffActor, HandoffFollower, HandoffFollowerConfig, HandoffStage
from ctma.roles.map_scout import MapReaderScout  # noqa: F401 - registers the scout "map-reader"
from ctma.roles.scripted import ScriptedFollower
from ctma.roles.split import SplitFollower, SplitFollowerConfig, SplitPart
from ctma.roles.world import (
    Cell,
    Problem,
    SimSpec,
    WorldModel,
    define_problem,
    favourability,
    goal,
    goal_zone,
    open_field,
    perceived_map,
)

MOVED_TO_THE_CROSSING = ("CrawlerScout", "CrossingScout", "DroneScout", "SimBuildConfig", "build_sim_specs")
"""Names this package used to give that moved to :mod:`ctma.games.crossing.scouts`."""
MOVED_FOLLOWERS = ("FoodSeekingFollower", "ZoneSeekingFollower")
"""The Crossing's scripted followers, moved to :mod:`ctma.games.crossing.followers`."""


def __getattr__(name: str) -> Any:
    """The deprecated import path of the Crossing's scouts and scripted followers."""
    if name in MOVED_TO_THE_CROSSING:
        from ctma.games.crossing import scouts

        return getattr(scouts, name)
    if name in MOVED_FOLLOWERS:
        from ctma.games.crossing import followers

        return getattr(followers, name)
    raise AttributeError(f"module 'ctma.roles' has no attribute {name!r}")


__all__ = [
    "ROLE_KINDS",
    "ComposedActor",
    "ComposedFollower",
    "ComposedFollowerConfig",
    "FoodSeekingFollower",
    "HandoffActor",
    "HandoffFollower",
    "HandoffFollowerConfig",
    "HandoffStage",
    "ReinforceFollower",
    "ScriptedFollower",
    "SplitFollower",
    "SplitFollowerConfig",
    "SplitPart",
    "ZoneSeekingFollower",
    "ReinforceFollowerConfig",
    "Actor",
    "Cell",
    "Follower",
    "GameLike",
    "Leader",
    "PolicyChoice",
    "Problem",
    "Role",
    "RoleConfig",
    "Scout",
    "SimSpec",
    "Strategist",
    "WorldModel",
    "define_problem",
    "favourability",
    "goal",
    "goal_zone",
    "make_role",
    "open_field",
    "perceived_map",
    "register_role",
    "register_rule",
    "register_view",
]
