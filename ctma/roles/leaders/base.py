"""The grid leader: what a leader knows of the map (:class:`LeaderMap`), the fields every built-in leader
shares (:class:`LeaderConfig`), :class:`LeaderBase` and the baseline :class:`NoLeader`.

The interface every leader has is :class:`~ctma.roles.base.Leader`'s (``reset``, ``zone_array``, ``zones``,
``zone``, ``state_dict`` / ``from_state_dict``). :class:`LeaderBase` implements its :meth:`~LeaderBase.prepare`
hook for games on a grid: from the problem and the game config it learns the goal, the map's size and walls
and the team's spawn cells. A leader built on it implements :meth:`~ctma.roles.base.Leader.plan_zones` and,
when it keeps per-episode state, :meth:`~ctma.roles.base.Leader.begin_episodes`::

    @register_role("leader", "hold-goal")
    class HoldGoal(LeaderBase):
        def plan_zones(self, frame, events):
            (x, y), (w, h) = self.goal_corner(), self.zone_size
            return np.tile([x, y, w, h], (self.num_envs, 1))

The leader is assumed to know the map (the paper's leader "has a map of the game space"); without one it
plans on an open field of the problem's size.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.roles.base import LEADER_STATE_FORMAT, Leader, register_role
from ctma.roles.capabilities import GRID
from ctma.roles.world import Problem
from ctma.sims.paths import Cell, KnownMap
from ctma.sims.protocol import GameConfig
from ctma.sims.zones import ZONE_SIZE, check_zone_size

STATE_FORMAT = LEADER_STATE_FORMAT
"""The ``format`` tag of :meth:`~ctma.roles.base.Leader.state_dict` (:data:`ctma.roles.base.LEADER_STATE_FORMAT`)."""


# ---------------------------------------------------------------------- the map a leader knows


class LeaderMap(KnownMap):
    """What a leader knows of the map: its size, its walls and the team's spawn cells
    (a :class:`~ctma.sims.paths.KnownMap` read from a game config)."""

    @classmethod
    def from_config(cls, config: GameConfig, team: int = 0) -> LeaderMap:
        """The map of a game config; the spawns are those of ``team``'s agents."""
        grid = config.grid
        spawns = tuple(s for s, t in zip(config.spawns, config.team_of, strict=True) if t == team) or tuple(
            config.spawns
        )
        return cls(grid.width, grid.height, grid.walls.copy(), tuple((int(x), int(y)) for x, y in spawns))


# ---------------------------------------------------------------------- base


class LeaderConfig(StrictModel):
    """Fields every leader here shares."""

    goal: tuple[int, int] | None = Field(
        None, description="goal zone corner (x, y); default: the goal of the problem given to reset()"
    )
    size: tuple[int, int] = Field(ZONE_SIZE, description="zone size (w, h)")

    _positive_size = field_validator("size")(check_zone_size)


class LeaderBase(Leader):
    """A leader on a grid game: :meth:`prepare` learns the goal and the map; subclasses plan the zones.

    Implement :meth:`~ctma.roles.base.Leader.plan_zones` (and :meth:`~ctma.roles.base.Leader.begin_episodes`
    for per-episode state); read :attr:`leader_map`, :attr:`goal` / :meth:`goal_corner` and :attr:`zone_size`
    there.

    Attributes:
        leader_map: The map the leader plans with (``None`` before the first :meth:`reset`).
        goal: The goal corner (``None`` while no goal is known).
    """

    Config: ClassVar[type[StrictModel]] = LeaderConfig
    requires: ClassVar[frozenset[str]] = frozenset({GRID})  # prepare() reads the game's map and spawns

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.leader_map: KnownMap | None = None
        self.goal: Cell | None = None

    def prepare(self, problem: Problem | None, env_config: Any) -> None:
        """Learn the map and the goal.

        The map is ``env_config``'s (a :class:`~ctma.sims.protocol.GameConfig`); without one, the previous map;
        at first, an open field of ``problem.map_size``, else the paper's map. The goal is the config's
        ``goal``, else the problem's ``goal_zone`` corner, else its ``goal``, else the previous one.

        Raises:
            ConfigError: If the goal is off the map.
        """
        if env_config is not None:
            self.leader_map = LeaderMap.from_config(env_config)
        elif self.leader_map is None:
            size = problem.map_size if problem is not None else None
            if size is not None:
                self.leader_map = LeaderMap.open_field(*size)
            else:
                from ctma.sims.games import default_game

                self.leader_map = LeaderMap.from_config(default_game())
        assert self.leader_map is not None
        goal = self.config.goal  # type: ignore[attr-defined]
        if goal is None and problem is not None:
            goal = problem.goal_zone[0] if problem.goal_zone is not None else problem.goal
        if goal is not None:
            self.goal = self.leader_map.check_cell(goal, "goal")
        elif self.goal is not None:
            self.goal = self.leader_map.check_cell(self.goal, "goal")

    def goal_corner(self) -> Cell:
        """The goal as a zone corner that fits the map.

        Raises:
            ConfigError: If no goal is known.
            RuntimeError: Before :meth:`reset`.
        """
        if self.leader_map is None:
            raise RuntimeError(f"{type(self).__name__} knows no map yet: call reset() first")
        if self.goal is None:
            raise ConfigError(
                f"{type(self).__name__} has no goal: set config.goal or pass a Problem with a goal to reset()"
            )
        return self.leader_map.fit_corner(self.goal, self.zone_size)

    @property
    def zone_size(self) -> tuple[int, int]:
        """The zone size (w, h)."""
        return tuple(self.config.size)  # type: ignore[attr-defined]


# ---------------------------------------------------------------------- the baseline


@register_role("leader", "none", description="no target zone (the baseline)")
class NoLeader(LeaderBase):
    """No target zone at any frame: the followers are on their own (the baseline)."""

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """All rows zero: no zone in any env."""
        return np.zeros((self.num_envs, 4), dtype=np.int64)
