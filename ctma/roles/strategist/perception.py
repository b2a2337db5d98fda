"""What a strategist perceives of a map: the favourability goal and the features a master policy needs.

The *favourability* of each cell is the food summed over the 5x5 window whose north-west corner is that cell
(truncated at the map edge; :func:`ctma.roles.world.favourability`), and the goal is its argmax — map (54, 4)
on the Crossing's food_d37, whose window holds all 13 rich-pile apples. On top of the goal, :func:`perceive`
computes :data:`FEATURE_NAMES`: where the goal is, how rich it is, how much food lies near the spawn already,
how far the goal is along a walkable path, whether walls stand in between or enclose it.

It reads only the protocol's map (food, walls, spawn cells: the ``grid`` capability), from a scouts'
:class:`~ctma.roles.world.WorldModel`, a game config, a :class:`~ctma.sims.grid.GridMap` or map text, so every
strategist perceives alike on any game. A game may make its own objects perceivable
(:func:`register_perception_source`): the Crossing's variants are (:mod:`ctma.games.crossing.strategist.features`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field

from ctma import registry
from ctma.config import ConfigError
from ctma.roles.world import (
    DEFAULT_WINDOW,
    Cell,
    Problem,
    WorldModel,
    favourability,
    goal,
    goal_zone,
    perceived_map,
)
from ctma.sims.grid import GridMap, load_map
from ctma.sims.paths import KnownMap, line_cells, plan_path
from ctma.sims.protocol import Zone

# ---------------------------------------------------------------------- perception

FEATURE_NAMES: tuple[str, ...] = (
    "goal_x",
    "goal_y",
    "goal_food",
    "spawn_food",
    "food_gain",
    "path_length",
    "detour",
    "walls_between",
    "goal_enclosure",
    "total_food",
)
"""The perception features, in the order of :meth:`PerceivedProblem.feature_vector`:

* ``goal_x``, ``goal_y`` — the goal corner over the map width / height (0 without food);
* ``goal_food`` — food in the goal's window over the window's cells;
* ``spawn_food`` — the richest window within ``near_spawn`` cells of the spawn's zone, likewise;
* ``food_gain`` — ``goal_food - spawn_food``: what the trip is worth;
* ``path_length`` — the zone's walkable path from the spawn to the goal, in cells over (width + height);
* ``detour`` — that path over the straight (Chebyshev) distance, minus 1;
* ``walls_between`` — 1 when a wall lies on the straight line from the spawn's zone centre to the goal's;
* ``goal_enclosure`` — the largest fraction of wall cells on a ring 1..3 cells outside the goal window;
* ``total_food`` — apple cells over 100.
"""


class PerceivedProblem(Problem):
    """A :class:`~ctma.roles.world.Problem` with what the strategist perceived around it.

    Attributes:
        features: :data:`FEATURE_NAMES` to values.
        spawn: The team's spawn cells.
        source: What was perceived (a variant's name, ``"world_model"``, a map name).
        map_text: The perceived map as map text (walls, apples and rivers where seen): the game a strategist
            can rehearse the candidate pairs in (the Crossing's ``rehearsal`` strategist,
            :class:`~ctma.games.crossing.strategist.rehearsal.RehearsalStrategist`).
    """

    features: dict[str, float] = Field(default_factory=dict)
    spawn: list[tuple[int, int]] = Field(default_factory=list)
    source: str = ""
    map_text: str = ""

    def feature_vector(self) -> np.ndarray:
        """Float (F,) in :data:`FEATURE_NAMES` order (missing features are 0)."""
        return np.array([float(self.features.get(name, 0.0)) for name in FEATURE_NAMES], dtype=np.float64)


@dataclass(frozen=True)
class Terrain:
    """Food, walls and spawn cells of a map as the strategist sees them (arrays ``[x, y]``)."""

    food: np.ndarray
    walls: np.ndarray
    spawn: tuple[tuple[int, int], ...]
    source: str = ""
    map_text: str = ""

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return int(self.food.shape[0]), int(self.food.shape[1])


PerceptionSource = Any
"""What :func:`perceive` reads: a :class:`WorldModel`, a game config (the protocol's ``grid`` and ``spawns``), a
:class:`GridMap`, a map (shipped name, path or text), or an object of a type a game registered
(:func:`register_perception_source`, e.g. the Crossing's ``Variant``)."""

TerrainReader = Callable[[Any, Sequence[tuple[int, int]] | None], Terrain]
"""How a registered source type is read: ``reader(source, spawn)`` gives its :class:`Terrain`."""

_READERS: dict[type, TerrainReader] = {}


def register_perception_source(kind: type, reader: TerrainReader) -> None:
    """Let strategists perceive objects of ``kind`` (a game's own, e.g. its map variants).

    A game's plugin registers its types when it is imported; :func:`terrain_of` imports the plugins (through
    the registry) before it gives up on a type it does not know.

    Raises:
        ConfigError: If ``kind`` is already registered with another reader.
    """
    known = _READERS.get(kind)
    same = known is not None and (known.__module__, known.__qualname__) == (reader.__module__, reader.__qualname__)
    if known is not None and not same:  # a module imported again registers the same reader again
        raise ConfigError(f"perception source {kind.__name__} is already registered; register each type once")
    _READERS[kind] = reader


def _registered_reader(source: Any) -> TerrainReader | None:
    for kind, reader in _READERS.items():
        if isinstance(source, kind):
            return reader
    return None


def _is_game_config(source: Any) -> bool:
    """Whether ``source`` has the protocol's map (``grid`` with food and walls) and spawn cells."""
    grid = getattr(source, "grid", None)
    return hasattr(source, "spawns") and all(hasattr(grid, name) for name in ("width", "height", "walls", "apples"))


def terrain_of(source: PerceptionSource, spawn: Sequence[tuple[int, int]] | None = None) -> Terrain:
    """What a source shows of the map.

    Args:
        source: A :class:`WorldModel` (seen food and walls over its extent), a game config (its ``grid`` and
            ``spawns``), a :class:`GridMap`, a map (shipped name, path or text), or an object of a registered
            type (:func:`register_perception_source`).
        spawn: The team's spawn cells (default: the world model's or the game config's; a bare map's: the first
            ten cells of its top row, the Crossing's default spawn points).

    Raises:
        ConfigError: For a source of no known type, naming the types there are, or an unloadable map.
    """
    if isinstance(source, WorldModel):
        width, height = source.extent()
        food = source.food_map(width, height)
        walls = source.layer("state", 0, 0, width, height) == Cell.WALL
        text = perceived_map(source, width, height)
        return Terrain(food, walls, tuple(spawn or source.spawn), source.source or "world_model", text)
    if isinstance(source, GridMap):
        grid = source
    elif isinstance(source, str):
        try:
            grid = load_map(source)
        except ValueError as error:
            raise ConfigError(str(error)) from None
    else:
        reader = _registered_reader(source)
        if reader is None and not _is_game_config(source):
            registry.namespaces()  # a lookup imports the games' plugins, which register their sources
            reader = _registered_reader(source)
        if reader is not None:
            return reader(source, spawn)
        if _is_game_config(source):
            config_grid = source.grid
            return Terrain(
                np.array(config_grid.apples, copy=True),
                np.array(config_grid.walls, copy=True),
                tuple(spawn or source.spawns),
                str(getattr(config_grid, "name", "")),
                config_grid.to_text() if hasattr(config_grid, "to_text") else "",
            )
        registered = ", ".join(kind.__name__ for kind in _READERS) or "none"
        raise ConfigError(
            f"cannot perceive a {type(source).__name__}; pass a WorldModel, a game config (grid and spawns), a "
            f"GridMap, a map (shipped name, path or text) or a registered source type ({registered})"
        )
    default_spawn = [(i, 0) for i in range(min(10, grid.width))]
    return Terrain(grid.apples.copy(), grid.walls.copy(), tuple(spawn or default_spawn), grid.name, grid.to_text())


def perceive(
    source: PerceptionSource,
    window: tuple[int, int] = DEFAULT_WINDOW,
    near_spawn: int = 12,
    spawn: Sequence[tuple[int, int]] | None = None,
) -> PerceivedProblem:
    """The strategist's perception: the favourability goal and the features of the problem.

    Args:
        source: What to perceive (see :func:`terrain_of`).
        window: The favourability window (w, h), also the zone size.
        near_spawn: Windows whose corner lies within this many cells (Chebyshev) of the spawn's zone corner
            count as "near the spawn".
        spawn: Spawn cells override.

    Returns:
        A :class:`PerceivedProblem` (``goal`` ``None`` when no food is known; its features are then 0 but
        ``walls_between`` and ``total_food``).
    """
    terrain = terrain_of(source, spawn)
    width, height = terrain.size
    fav = favourability(terrain.food, window)
    target = goal(fav)
    leader_map = KnownMap(width, height, terrain.walls, terrain.spawn)
    zone_size = goal_zone((0, 0), (width, height), window)[1]
    cells = float(zone_size[0] * zone_size[1])
    start = leader_map.spawn_corner(zone_size)
    features = dict.fromkeys(FEATURE_NAMES, 0.0)
    features["total_food"] = float(terrain.food.sum()) / 100.0
    if target is None:
        return PerceivedProblem(
            window=window,
            map_size=(width, height),
            features=features,
            spawn=list(terrain.spawn),
            source=terrain.source,
            map_text=terrain.map_text,
        )
    zone = goal_zone(target, (width, height), window)
    corner = zone[0]
    xs, ys = np.meshgrid(np.arange(width), np.arange(height), indexing="ij")
    near = np.maximum(np.abs(xs - start[0]), np.abs(ys - start[1])) <= near_spawn
    spawn_food = float(fav[near].max()) if near.any() else 0.0
    path = plan_path(start, corner, leader_map, zone_size)
    straight = max(abs(corner[0] - start[0]), abs(corner[1] - start[1]))
    half = (zone_size[0] // 2, zone_size[1] // 2)
    centre_line = line_cells((start[0] + half[0], start[1] + half[1]), (corner[0] + half[0], corner[1] + half[1]))
    features.update(
        goal_x=corner[0] / width,
        goal_y=corner[1] / height,
        goal_food=float(fav[target]) / cells,
        spawn_food=spawn_food / cells,
        food_gain=(float(fav[target]) - spawn_food) / cells,
        path_length=(len(path) - 1) / (width + height),
        detour=(len(path) - 1) / max(straight, 1) - 1.0,
        walls_between=float(any(terrain.walls[x, y] for x, y in centre_line)),
        goal_enclosure=_ring_walls(terrain.walls, zone),
    )
    return PerceivedProblem(
        goal=target,
        goal_zone=zone,
        window=window,
        food_in_goal=int(fav[target]),
        map_size=(width, height),
        features=features,
        spawn=list(terrain.spawn),
        source=terrain.source,
        map_text=terrain.map_text,
    )


def _ring_walls(walls: np.ndarray, zone: Zone, max_distance: int = 3) -> float:
    """How walled-in ``zone`` is: the largest wall fraction of a ring 1..``max_distance`` cells outside it.

    Cells off the map are left out, so a goal by the map edge is not "enclosed" by the edge alone.
    """
    (x, y), (w, h) = zone
    width, height = walls.shape
    best = 0.0
    for d in range(1, max_distance + 1):
        x0, y0, x1, y1 = x - d, y - d, x + w - 1 + d, y + h - 1 + d
        ring = [(cx, cy) for cx in range(x0, x1 + 1) for cy in (y0, y1)]
        ring += [(cx, cy) for cx in (x0, x1) for cy in range(y0 + 1, y1)]
        on_map = [(cx, cy) for cx, cy in ring if 0 <= cx < width and 0 <= cy < height]
        if on_map:
            best = max(best, float(np.mean([walls[cx, cy] for cx, cy in on_map])))
    return best


__all__ = [
    "FEATURE_NAMES",
    "PerceivedProblem",
    "PerceptionSource",
    "Terrain",
    "TerrainReader",
    "perceive",
    "register_perception_source",
    "terrain_of",
]
