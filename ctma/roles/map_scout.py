"""The game-free scout ``"map-reader"`` (:class:`MapReaderScout`): for any game whose config has a map.

A game offering the :data:`~ctma.roles.capabilities.GRID` capability (its config's ``grid``: size, walls, food
cells; and its team's spawn cells) is a game whose team is handed its map. The map-reader reads that map into a
:class:`~ctma.roles.world.WorldModel` (every cell known: wall, food, river or floor) and builds the sims as copies of
the game itself at shorter episode lengths:

* ``follower_static`` (name ``goal_static``): a zone parked on the problem's goal zone;
* ``follower_trajectory`` (name ``to_goal``): a zone moving from the team's spawn to the goal zone along a
  straight route, a waypoint every ``step_cells`` cells, then parked on the goal;
* ``leader`` (name ``leader``): the game without a zone, for leaders and the strategist to play.

``game`` holds config fields that every sim's copy changes (e.g. a PettingZoo game's ``env_kwargs``; a mapping
field is merged into the game's own, one level deep). Example (a pipeline's scout section)::

    scout:
      id: map-reader
      params: {follower_length: 100, leader_length: 200, game: {env_kwargs: {n_evaders: 20}}}

Unlike the Crossing's drone and crawler, this scout does not perceive through sensors: it reads the map the game
declares, so a game whose map changes during an episode (food that moves) is read as it is after the reset.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import numpy as np
from pydantic import Field, ValidationError, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.roles.base import GameLike, Scout, register_role
from ctma.roles.capabilities import GRID, game_capabilities, game_name
from ctma.roles.world import CellBits, Problem, SimSpec, WorldModel, define_problem
from ctma.sims.paths import KnownMap, ZoneMap, plan_path

FOOD_BIT, WALL_BIT, RIVER_BIT = 1, 2, 4
"""How the map-reader records a cell of the map it reads: food, wall, river (a map's ``rivers``, where it has
them); a cell with none is floor."""
MAP_BITS = CellBits(food=FOOD_BIT, wall=WALL_BIT, river=RIVER_BIT)
"""The cell bits of the map-reader's world models."""
OWNED_FIELDS = ("episode_length",)
"""The game fields the map-reader sets itself in every sim's copy."""


class MapReaderConfig(StrictModel):
    """How long the sims built from the map are and what of the game they change."""

    follower_length: int = Field(100, ge=2, description="steps of a follower sim's episode")
    leader_length: int = Field(200, ge=1, description="steps of the leader sim's episode")
    step_cells: int = Field(3, ge=1, description="follower trajectory: cells between waypoints")
    game: dict[str, Any] = Field(
        default_factory=dict, description="game config fields every sim's copy changes (mappings merged)"
    )

    @field_validator("game")
    @classmethod
    def _no_owned_fields(cls, game: dict[str, Any]) -> dict[str, Any]:
        owned = sorted(set(OWNED_FIELDS) & set(game))
        if owned:
            raise ValueError(f"game may not set {owned}: the map-reader sets them (follower_length, leader_length)")
        return game


@dataclass(frozen=True)
class MapReading:
    """What the map-reader hands an ``observer``: the cells it read and each one's bits (:data:`MAP_BITS`).

    Attributes:
        frame: Always 0 (the map after the game's reset).
        cells: Int ``(K, 2)`` map cells ``(x, y)``: every cell of the map.
        bits: ``(K,)`` each cell's bits.
    """

    frame: int
    cells: np.ndarray
    bits: np.ndarray


def read_map(game: Any) -> tuple[np.ndarray, np.ndarray]:
    """The bool ``[x, y]`` walls and food of ``game``'s map (its config's ``grid``).

    Raises:
        ConfigError: For a game without a map, or one whose walls and food are not arrays of its size.
    """
    if GRID not in game_capabilities(game):
        raise ConfigError(
            f"the map-reader scout reads a game's map, and game {game_name(game)!r} has none (no `grid` with width, "
            "height, walls and apples): write a scout of its own"
        )
    grid = game.grid
    shape = (int(grid.width), int(grid.height))
    walls, food = np.asarray(grid.walls, dtype=bool), np.asarray(getattr(grid, "apples", np.zeros(shape)), dtype=bool)
    if walls.shape != shape or food.shape != shape:
        raise ConfigError(
            f"game {game_name(game)!r}: its grid's walls {walls.shape} and apples {food.shape} must be [x, y] "
            f"arrays of its size {shape}"
        )
    return walls, food


def copy_game(game: Any, length: int, changes: Mapping[str, Any]) -> Any:
    """``game`` validated anew with ``changes`` (a mapping field merged into the game's own) and ``length``
    steps per episode.

    Raises:
        ConfigError: If the changed config does not validate (one line: the game and pydantic's reasons).
    """
    fields = game.model_dump()
    for name, value in changes.items():
        mine = fields.get(name)
        fields[name] = {**mine, **value} if isinstance(mine, Mapping) and isinstance(value, Mapping) else value
    fields["episode_length"] = int(length)
    try:
        return type(game).model_validate(fields)
    except ValidationError as error:
        reasons = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'game'}: {e['msg']}" for e in error.errors())
        raise ConfigError(f"the map-reader's sims of game {game_name(game)!r}: {reasons}") from None


def spawn_corner(world_model: WorldModel, size: tuple[int, int]) -> tuple[int, int]:
    """The corner of a zone of ``size`` centred on the team's spawn cells, moved onto the map."""
    (w, h), (zw, zh) = world_model.extent(), size
    cx, cy = np.mean(np.asarray(world_model.spawn, dtype=np.float64), axis=0)
    x, y = int(round(cx)) - zw // 2, int(round(cy)) - zh // 2
    return (min(max(x, 0), w - zw), min(max(y, 0), h - zh))


@register_role("scout", "map-reader", description="reads any grid game's map and builds sims as copies of the game")
class MapReaderScout(Scout):
    """Reads the map a game's config declares (walls, food, spawn cells) into a world model, and builds the
    follower and leader sims as copies of the game (see the module doc)."""

    Config = MapReaderConfig
    config: MapReaderConfig
    requires: ClassVar[frozenset[str]] = frozenset({GRID})

    def __init__(self, config: Any = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self._game: Any = None

    def explore(
        self, game: GameLike, seed: int | None = None, *, observer: Callable[[Any], None] | None = None
    ) -> WorldModel:
        """Read ``game``'s map: every cell recorded at frame 0 (wall, food, river or floor), the spawn cells visited.

        Args:
            game: A game config with a ``grid`` (or a batched sim: its ``config``).
            seed: Unused: reading a map takes no randomness.
            observer: Called once with the :class:`MapReading` of every cell.

        Raises:
            ConfigError: For a game without a map.
        """
        del seed
        config: Any = getattr(game, "config", game)  # a sim's game, or the game itself
        if isinstance(config, Mapping):
            raise ConfigError("the map-reader scout reads a built game config, not a mapping of its fields")
        walls, food = read_map(config)
        world = WorldModel.for_game(config, self.id, bits=MAP_BITS)
        rivers = np.asarray(getattr(config.grid, "rivers", np.zeros_like(walls)), dtype=bool)
        bits = WALL_BIT * walls + FOOD_BIT * (food & ~walls) + RIVER_BIT * (rivers.reshape(walls.shape) & ~walls)
        reading = MapReading(0, np.argwhere(np.ones_like(walls)), bits.ravel())
        world.record(reading.cells, reading.bits, 0)
        for x, y in world.spawn:
            world.visit(x, y)
        if observer is not None:
            observer(reading)
        self._game = config
        return world

    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        """The game explored, three times: a zone parked on the goal, a zone moving from the spawn to the goal
        (the follower sims, ``follower_length`` steps), no zone (the leader sim, ``leader_length`` steps).

        Raises:
            ConfigError: Before :meth:`explore` (no game to copy), or when the map shows no food (no goal).
        """
        if self._game is None:
            raise ConfigError("the map-reader builds its sims as copies of the game it read: call explore() first")
        problem = problem or define_problem(world_model)
        if problem.goal is None or problem.goal_zone is None:
            raise ConfigError("the map-reader read no food on the map: there is no goal to build sims for")
        (w, h), (goal, size) = world_model.extent(), problem.goal_zone
        start = spawn_corner(world_model, size)
        field = cast("ZoneMap", KnownMap.open_field(w, h))  # frozen, read as the protocol's map all the same
        path = plan_path(start, goal, field, size)
        waypoints = list(dict.fromkeys([*path[:: self.config.step_cells], goal]))
        f_len, l_len = self.config.follower_length, self.config.leader_length
        pace = max(1, f_len // (2 * len(waypoints)))  # the zone reaches the goal by half the episode
        moving = {"waypoints": waypoints, "durations": [pace] * (len(waypoints) - 1) + [f_len], "size": size}
        rows: list[tuple[str, str, int, dict[str, Any], str]] = [
            ("follower_static", "goal_static", f_len, {"kind": "static", "zone": problem.goal_zone},
             f"the game, a zone parked on the goal zone at {goal}"),
            ("follower_trajectory", "to_goal", f_len, {"kind": "trajectory", "rule": "exact", **moving},
             f"the game, a zone moving from {start} to the goal zone at {goal} in {len(waypoints)} waypoints"),
            ("leader", "leader", l_len, {"kind": "none"}, f"the game, {w}x{h}, no zone"),
        ]  # fmt: skip
        target = {"goal": problem.goal, "goal_zone": problem.goal_zone}
        return [
            SimSpec(
                kind=kind, name=name, config=copy_game(self._game, n, self.config.game), zones=zones,
                episode_length=n, description=text, **target,
            )
            for kind, name, n, zones, text in rows
        ]  # fmt: skip


__all__ = ["MAP_BITS", "MapReaderConfig", "MapReading", "MapReaderScout", "copy_game", "read_map", "spawn_corner"]
