"""The CTMA roles: scouts, followers, leaders and the strategist (see :mod:`ctma.roles.base`).

Built-in roles register themselves on import: scouts ``"drone"`` (:class:`DroneScout`) and ``"crawler"``
(:class:`CrawlerScout`); followers ``"reinforce"`` (:class:`ReinforceFollower`) and ``"composed"``
(:class:`ComposedFollower`: per-agent policies of trained teams, each agent switched by registered rules), with the
deprecated ``"split"`` (:class:`SplitFollower`, agents acting with the networks of several trained teams) and
``"handoff"`` (:class:`HandoffFollower`, agents that follow the zone with one trained team, then eat with another),
both configurations of the composed follower now; the leaders of
:mod:`ctma.roles.leaders` and the strategists of :mod:`ctma.roles.strategist` when those packages are
imported.
Build one by id with ``ctma.registry.make("scout", "drone", steps=500)`` or :func:`make_role`. The scouts'
sensors (``read_window``, ``decode_observation``, ``Perception``) are in :mod:`ctma.roles.scouts`.
"""

from __future__ import annotations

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
from ctma.roles.scouts import CrawlerScout, CrossingScout, DroneScout, SimBuildConfig, build_sim_specs
from ctma.roles.scripted import FoodSeekingFollower, ScriptedFollower, ZoneSeekingFollower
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
    "CrawlerScout",
    "CrossingScout",
    "DroneScout",
    "Follower",
    "GameLike",
    "Leader",
    "PolicyChoice",
    "Problem",
    "Role",
    "RoleConfig",
    "Scout",
    "SimBuildConfig",
    "SimSpec",
    "Strategist",
    "WorldModel",
    "build_sim_specs",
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
