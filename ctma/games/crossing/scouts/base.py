"""What a Crossing scout perceives and the scouts' shared base.

A scout perceives the actual game only through a sensor: a drone reads the square window of cells around
itself from the true game state (:func:`read_window`), a crawler decodes its agents' 7-layer observations back
to map cells from each agent's pose (:func:`view_cells`, :func:`decode_observation`). Either way each step
becomes a :class:`Perception` recorded into a :class:`~ctma.roles.world.WorldModel`. :class:`CrossingScout`
holds the game handling both scouts share.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ctma.config import ConfigError, coerce
from ctma.games.crossing.config import (
    CrossingConfig,
)
from ctma.games.crossing.engine import FOOD, RIVER, WALL, CrossingVecEnv
from ctma.games.crossing.scouts.sims import build_sim_specs
from ctma.roles.base import GameLike, Scout
from ctma.roles.capabilities import CROSSING_OBSERVATIONS, GRID
from ctma.roles.world import (
    Problem,
    SimSpec,
    WorldModel,
)
from ctma.sims.protocol import make_vec_sim

TERRAIN_BITS = FOOD | WALL | RIVER
"""The observation bits a scout records (agents and zones are not part of the world)."""

# World step (dx, dy) of each direction 0 UP, 1 RIGHT, 2 DOWN, 3 LEFT.
DIRECTION_STEPS = ((0, -1), (1, 0), (0, 1), (-1, 0))


@dataclass(frozen=True)
class Perception:
    """One recorded perception, as handed to an ``observer`` callback.

    Attributes:
        frame: The exploration step (0 = before the first step).
        cells: Int (K, 2) map cells (x, y) perceived.
        bits: (K,) observation bits of each cell (``FOOD``, ``WALL``, ``RIVER``).
        position: The perceiving scout's (or agent's) map cell.
        orientation: The agent's orientation, or ``None`` for the drone.
        agent: The game agent that perceived, or ``None`` for the drone.
    """

    frame: int
    cells: np.ndarray
    bits: np.ndarray
    position: tuple[int, int]
    orientation: int | None = None
    agent: int | None = None


Observer = Callable[[Perception], None]


# ---------------------------------------------------------------------------------------------------- sensors


def read_window(
    env: CrossingVecEnv, x0: int, y0: int, width: int, height: int, env_index: int = 0
) -> np.ndarray:
    """The drone's sensor: the true terrain of one map rectangle of a running game.

    Args:
        env: The game.
        x0: West column of the rectangle (map coordinates; may lie off the map).
        y0: North row of the rectangle.
        width: Columns.
        height: Rows.
        env_index: Which env of the engine.

    Returns:
        uint8 ``[x, y]`` of shape (width, height): per cell the observation bits ``FOOD`` (an apple available
        now), ``WALL`` (map walls and the border ring) and ``RIVER``; 0 for floor and for the void beyond the
        ring.
    """
    grid = env.config.grid
    xs = np.arange(x0, x0 + width)[:, None]
    ys = np.arange(y0, y0 + height)[None, :]
    on_map = (xs >= 0) & (xs < grid.width) & (ys >= 0) & (ys < grid.height)
    ring = (xs >= -1) & (xs <= grid.width) & (ys >= -1) & (ys <= grid.height) & ~on_map
    bits = np.where(ring, WALL, 0).astype(np.uint8)
    cx, cy = np.nonzero(on_map)
    mx, my = cx + x0, cy + y0
    bits[cx, cy] |= (grid.walls[mx, my] * WALL | grid.rivers[mx, my] * RIVER).astype(np.uint8)
    apples = env.apple_cells
    available = env.apple_values[env_index] == 1
    inside = (
        (apples[:, 0] >= x0)
        & (apples[:, 0] < x0 + width)
        & (apples[:, 1] >= y0)
        & (apples[:, 1] < y0 + height)
    )
    for ax, ay in apples[inside & available]:
        bits[ax - x0, ay - y0] |= FOOD
    return bits


def view_rects(view_width: int, view_depth: int) -> tuple[tuple[int, int, int, int], ...]:
    """Per orientation, the view box relative to the agent: (dx0, dx1, dy0, dy1), inclusive.

    The box is ``view_width // 2`` cells to the agent's left, the rest to its right, its own row and
    ``view_depth - 1`` rows ahead, as the engine's observations.
    """
    left = view_width // 2
    right = view_width - left - 1
    ahead = view_depth - 1
    return (
        (-left, right, -ahead, 0),  # UP
        (0, ahead, -left, right),  # RIGHT
        (-right, left, 0, ahead),  # DOWN
        (-ahead, 0, -right, left),  # LEFT
    )


def view_cells(x: int, y: int, orientation: int, view_width: int, view_depth: int) -> np.ndarray:
    """Map cell of every observation cell of an agent at (x, y) facing ``orientation``.

    Returns:
        Int (view_width, view_depth, 2): ``[lateral, depth]`` -> (x, y), lateral 0 on the agent's left,
        depth 0 its own row.
    """
    left = view_width // 2
    lateral = np.arange(view_width)[:, None] - left
    depth = np.arange(view_depth)[None, :]
    if orientation == 0:
        cx, cy = x + lateral + 0 * depth, y - depth + 0 * lateral
    elif orientation == 1:
        cx, cy = x + depth + 0 * lateral, y + lateral + 0 * depth
    elif orientation == 2:
        cx, cy = x - lateral + 0 * depth, y + depth + 0 * lateral
    elif orientation == 3:
        cx, cy = x - depth + 0 * lateral, y - lateral + 0 * depth
    else:
        raise ValueError(f"orientation must be 0..3, got {orientation}")
    return np.stack([cx, cy], axis=-1)


def decode_observation(packed: np.ndarray, x: int, y: int, orientation: int) -> tuple[np.ndarray, np.ndarray]:
    """Map cells and terrain bits of one packed observation (view_width, view_depth) taken at a known pose.

    Returns:
        (cells (K, 2), bits (K,)) with K = view_width * view_depth.
    """
    packed = np.asarray(packed, dtype=np.uint8)
    cells = view_cells(x, y, orientation, packed.shape[0], packed.shape[1]).reshape(-1, 2)
    return cells, packed.reshape(-1) & np.uint8(TERRAIN_BITS)


# ------------------------------------------------------------------------------------------ shared scout base


class CrossingScout(Scout):
    """A scout of the Crossing: shared game handling and :func:`build_sim_specs`.

    It needs the game's map and the Crossing's cells and observations (its sensors decode them, its sims are
    Crossing maps): another game is refused before a pipeline's step 1.
    """

    requires: ClassVar[frozenset[str]] = frozenset({GRID, CROSSING_OBSERVATIONS})

    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        """Sims from :func:`build_sim_specs` with this scout's ``sims`` config (the defaults without one)."""
        return build_sim_specs(world_model, problem, getattr(self.config, "sims", None))

    @staticmethod
    def _game_env(game: GameLike) -> CrossingVecEnv:
        """The engine to explore (env 0 of a given one, else a new one-env engine), freshly reset."""
        if isinstance(game, CrossingVecEnv):
            env = game
        elif isinstance(game, (CrossingConfig, Mapping)):
            env = make_vec_sim(coerce(CrossingConfig, game, what="a scout's game"), 1)
        else:
            raise ConfigError(
                f"a scout explores a CrossingConfig, its fields or a CrossingVecEnv, got {game!r}"
            )
        env.reset()
        return env

    @staticmethod
    def _team_spawn(env: CrossingVecEnv, team: int) -> list[tuple[int, int]]:
        config = env.config
        if not 0 <= team < config.num_teams:
            raise ConfigError(f"team {team} out of range 0..{config.num_teams - 1}")
        return [spawn for spawn, t in zip(config.spawns, config.team_of, strict=True) if t == team]
