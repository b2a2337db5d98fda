"""The drone scout (``"drone"``): flies over the map (it never touches the game) and each step reads the
square window of cells around itself (:func:`~ctma.games.crossing.scouts.base.read_window`) and nothing else. It
launches from the team's spawn area and sweeps lanes east and west, moving one cell per step, until the border
ring is closed and every cell inside it has been seen, or its step budget runs out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydantic import Field, field_validator

from ctma.config import StrictModel
from ctma.games.crossing.config import (
    NOOP,
)
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.scouts.base import CrossingScout, Observer, Perception, read_window
from ctma.games.crossing.scouts.sims import SimBuildConfig
from ctma.roles.base import GameLike, register_role
from ctma.roles.world import (
    Cell,
    WorldModel,
)


@register_role("scout", "drone")
class DroneScout(CrossingScout):
    """A wide-view flyer sweeping the map in lanes from the spawn area, perceiving a square window each step.

    The drone never acts in the game: the team's agents NOOP while it flies (the game still advances one step
    per drone step). Each step it moves one cell (north, east, south or west; it flies over walls and the
    border) and reads the ``view`` x ``view`` window centred on itself with :func:`read_window`.

    The sweep: lane 0 is centred ``view // 2 - 1`` rows below the map's top edge, so its window covers the
    north ring (row -1); the drone flies east until the north ring is seen to end (that fixes the width),
    drops one window height, flies back west to column -1 + view // 2, and so on, stopping once the height is
    fixed and every cell of the ring and inside it is known (``stop_when_complete``), or when ``steps`` run
    out.
    """

    class Config(StrictModel):
        """Parameters of :class:`DroneScout`."""

        steps: int = Field(1000, ge=0, le=1_000_000, description="flight budget in steps (one cell per step)")
        view: int = Field(11, ge=1, le=63, description="side of the square view window (odd)")
        team: int = Field(0, ge=0, description="the team whose spawn area the drone launches from")
        stop_when_complete: bool = Field(True, description="land as soon as the whole map is known")
        sims: SimBuildConfig = Field(default_factory=SimBuildConfig)

        @field_validator("view")
        @classmethod
        def _odd(cls, view: int) -> int:
            if view % 2 == 0:
                raise ValueError(f"view must be odd so the window is centred on the drone, got {view}")
            return view

    def explore(
        self, game: GameLike, seed: int | None = None, *, observer: Observer | None = None
    ) -> WorldModel:
        """Sweep the game (``seed`` is unused: the sweep is deterministic). See :meth:`Scout.explore`."""
        del seed
        config = self.config
        env = self._game_env(game)
        spawn = self._team_spawn(env, config.team)
        world = WorldModel(spawn, source=f"scout:{self.id or type(self).__name__}")
        radius = config.view // 2
        position = _launch_cell(spawn)
        mower = _LawnMower(radius)
        noop = np.full((env.num_envs, env.num_agents), NOOP, dtype=np.int64)
        self._perceive(env, world, position, 0, observer)
        for _ in range(config.steps):
            if config.stop_when_complete and _complete(world):
                break
            move = mower.next_move(world, position)
            if move is None:
                break
            position = (position[0] + move[0], position[1] + move[1])
            env.step(noop)
            self._perceive(env, world, position, env.frame, observer)
        return world

    def _perceive(
        self,
        env: CrossingVecEnv,
        world: WorldModel,
        position: tuple[int, int],
        frame: int,
        observer: Observer | None,
    ) -> None:
        """Read the window around ``position`` and record it (the only place the drone touches the game)."""
        side = self.config.view
        x0, y0 = position[0] - side // 2, position[1] - side // 2
        bits = read_window(env, x0, y0, side, side)
        xs, ys = np.meshgrid(np.arange(x0, x0 + side), np.arange(y0, y0 + side), indexing="ij")
        cells = np.stack([xs.ravel(), ys.ravel()], axis=-1)
        world.record(cells, bits.ravel(), frame)
        world.visit(*position)
        if observer is not None:
            observer(Perception(frame, cells, bits.ravel().copy(), position))


def _launch_cell(spawn: Sequence[tuple[int, int]]) -> tuple[int, int]:
    """The spawn cell nearest the spawn area's centre (the first such cell on ties)."""
    cx = sum(x for x, _ in spawn) / len(spawn)
    cy = sum(y for _, y in spawn) / len(spawn)
    return min(spawn, key=lambda c: (c[0] - cx) ** 2 + (c[1] - cy) ** 2)


def _complete(world: WorldModel) -> bool:
    """Whether the map size is known and every cell of the border ring and inside it has been seen."""
    width, height = world.size
    if width is None or height is None:
        return False
    return bool((world.layer("state", -1, -1, width + 2, height + 2) != Cell.UNKNOWN).all())


class _LawnMower:
    """The drone's boustrophedon plan, decided one step at a time from what the world model knows."""

    def __init__(self, radius: int) -> None:
        self.radius = radius
        self.west = radius - 1  # the drone's x when its window's west edge is column -1
        self.lane_y = radius - 1  # lane 0: the window's top edge is row -1
        self.previous_lane_y = self.lane_y
        self.direction = 1
        self.phase = "launch"

    def next_move(self, world: WorldModel, position: tuple[int, int]) -> tuple[int, int] | None:
        """The (dx, dy) of the next step, or None when the sweep is over."""
        target = self._target(world, position)
        if target is None:
            return None
        dx, dy = target[0] - position[0], target[1] - position[1]
        if dx:
            return (1 if dx > 0 else -1, 0)
        return (0, 1 if dy > 0 else -1)

    def _target(self, world: WorldModel, position: tuple[int, int]) -> tuple[int, int] | None:
        width, height = world.size
        for _ in range(4):  # at most launch -> sweep -> descend -> sweep within one decision
            if self.phase == "launch":
                if position != (self.west, self.lane_y):
                    return (self.west, self.lane_y)
                self.phase = "sweep"
            if self.phase == "sweep":
                if self.direction > 0:
                    if width is None:
                        return (position[0] + 1, self.lane_y)  # east until the north ring's end is seen
                    end = max(self.west, width + 1 - self.radius)
                else:
                    end = self.west
                if position[0] != end:
                    return (end, self.lane_y)
                if height is not None and self.lane_y + self.radius >= height:
                    return None  # this lane's window reached the south ring
                self.previous_lane_y = self.lane_y
                self.direction = -self.direction
                self.phase = "descend"
            if self.phase == "descend":
                self.lane_y = self._next_lane(height)
                if position[1] != self.lane_y:
                    return (position[0], self.lane_y)
                self.phase = "sweep"
        return None

    def _next_lane(self, height: int | None) -> int:
        """One window height below the previous lane; once the height is known, no lower than needed to see
        the south ring."""
        nominal = self.previous_lane_y + 2 * self.radius + 1
        if height is None:
            return nominal
        return min(nominal, max(self.previous_lane_y + 1, height - self.radius))
