"""Small test games declared as a game plugin declares one (the GameConfig of ``ctma.sims.protocol``).

A test module subclasses one of these and gives it its own ``vec_sim_id`` (and usually a ``success_metric``),
overriding whatever members its game changes. The subclass is the test module's: what ctma says about the module
that registers a game (``game config X (module M)``, the default game's claimant) names the test module, as it
would name a real plugin.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ctma.config import StrictModel


@dataclass(frozen=True)
class Board:
    """A game's map as the protocol reads one (a MapLike): its size and arrays ``[x, y]`` of walls and food."""

    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray


@dataclass
class Step:
    """What a test sim's ``step`` returns (a SimStep): ``events`` is the game's own record of the step."""

    observations: np.ndarray
    rewards: np.ndarray
    events: Any
    truncated: bool


class OneTeamGame(StrictModel):
    """The declarations of a one-team game: two observation layers, a 3x3 view, five actions; every agent in team 0.

    A subclass declares the ``num_agents`` field, its map (``grid``) and its ``spawns``.
    """

    num_teams: ClassVar[int] = 1
    observation_layers: ClassVar[int] = 2
    view_width: ClassVar[int] = 3
    view_depth: ClassVar[int] = 3
    num_actions: ClassVar[int] = 5

    if TYPE_CHECKING:  # a subclass's field (declared there to keep its fields in their order)
        num_agents: int

    @property
    def team_of(self) -> list[int]:
        return [0] * self.num_agents


class TinyGame(OneTeamGame):
    """A 6x4 open map (no walls, food on every cell) for two agents that spawn along its top row; 10 steps.

    It declares no success metric: a subclass declares its own (a game declaring none counts the food eaten).
    """

    num_agents: int = 2
    episode_length: int = 10

    @property
    def grid(self) -> Board:
        return Board(6, 4, np.zeros((6, 4), bool), np.ones((6, 4), bool))

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(i, 0) for i in range(self.num_agents)]
