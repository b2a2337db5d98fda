"""The batched leader interface: what a leader knows of the map, its config, :class:`LeaderBase` and the
artifact format (:data:`STATE_FORMAT`), and the baseline :class:`NoLeader`.

Interface (every leader, batched over envs)::

    leader.reset(problem, num_envs=E, env_config=config)   # goal: the problem's; walls, spawn: the config's
    rects = leader.zone_array(frame, events)  # before step `frame`: int (E, 4) (x, y, w, h); w = 0: none
    zones = leader.zones(frame, events)       # the same as one Zone | None per env
    leader.state_dict() / LeaderBase.from_state_dict(data)  # JSON-able parameters for artifacts

``reset(E)`` (an int) only restarts E episodes toward the goal already known. The leader is assumed to know
the map (the paper's leader "has a map of the game space"); without one it plans on an open field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.eval.leader import zone_of_row
from ctma.roles.base import Leader, register_role
from ctma.roles.world import Problem
from ctma.sims.crossing.config import CrossingConfig, Zone
from ctma.sims.crossing.types import CrossingEvents
from ctma.sims.paths import Cell
from ctma.sims.zones import ZONE_SIZE

STATE_FORMAT = "ctma.leader/1"
"""The ``format`` tag of :meth:`LeaderBase.state_dict`."""

LEADER_CLASSES: dict[str, type[LeaderBase]] = {}
"""Leader classes :meth:`LeaderBase.from_state_dict` can rebuild, by class name (filled by
:mod:`ctma.roles.leaders` with the built-in leaders)."""


# ---------------------------------------------------------------------- the map a leader knows


@dataclass(frozen=True)
class LeaderMap:
    """What a leader knows of the map: its size, its walls and the team's spawn cells.

    Attributes:
        width: Map columns.
        height: Map rows.
        walls: Bool ``[x, y]`` wall cells inside the map.
        spawns: The team's spawn cells (x, y).
    """

    width: int
    height: int
    walls: np.ndarray
    spawns: tuple[Cell, ...]

    @classmethod
    def from_config(cls, config: CrossingConfig, team: int = 0) -> LeaderMap:
        """The map of a game config; the spawns are those of ``team``'s agents."""
        grid = config.grid
        spawns = tuple(s for s, t in zip(config.spawns, config.team_of, strict=True) if t == team) or tuple(
            config.spawns
        )
        return cls(grid.width, grid.height, grid.walls.copy(), tuple((int(x), int(y)) for x, y in spawns))

    @classmethod
    def open_field(cls, width: int, height: int, spawns: Sequence[Cell] = ((0, 0),)) -> LeaderMap:
        """A map without walls."""
        return cls(int(width), int(height), np.zeros((width, height), dtype=bool), tuple(spawns))

    def fit_corner(self, corner: Cell, size: tuple[int, int]) -> Cell:
        """``corner`` moved the least so that a zone of ``size`` lies on the map."""
        w, h = size
        return (min(max(int(corner[0]), 0), self.width - w), min(max(int(corner[1]), 0), self.height - h))

    def check_cell(self, cell: Cell, what: str) -> Cell:
        """Return ``cell`` as ints, or raise :class:`ConfigError` when it lies off the map."""
        x, y = int(cell[0]), int(cell[1])
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ConfigError(
                f"{what} {tuple(cell)} is off the {self.width}x{self.height} map "
                f"(x 0..{self.width - 1}, y 0..{self.height - 1})"
            )
        return x, y

    def spawn_corner(self, size: tuple[int, int]) -> Cell:
        """The corner of the zone centred on the spawn area (clipped to the map)."""
        xs = [x for x, _ in self.spawns]
        ys = [y for _, y in self.spawns]
        centre = (int(math.floor(np.mean(xs))), int(math.floor(np.mean(ys))))
        return self.fit_corner((centre[0] - size[0] // 2, centre[1] - size[1] // 2), size)


# ---------------------------------------------------------------------- one episode's perception


def _batched_events(perception: Any) -> Any:
    """Add the env axis to one env's perception (events with (N,) arrays, or (N, 2) positions)."""
    if perception is None:
        return None
    if isinstance(perception, CrossingEvents):
        if np.asarray(perception.position).ndim == 3:
            return perception
        return CrossingEvents(
            **{name: np.asarray(getattr(perception, name))[None] for name in CrossingEvents.FIELDS}
        )
    positions = np.asarray(perception)
    return positions[None] if positions.ndim == 2 else positions


# ---------------------------------------------------------------------- base


class LeaderConfig(StrictModel):
    """Fields every leader here shares."""

    goal: tuple[int, int] | None = Field(
        None, description="goal zone corner (x, y); default: the goal of the problem given to reset()"
    )
    size: tuple[int, int] = Field(ZONE_SIZE, description="zone size (w, h)")

    @field_validator("size")
    @classmethod
    def _positive_size(cls, size: tuple[int, int]) -> tuple[int, int]:
        if size[0] < 1 or size[1] < 1:
            raise ValueError(f"size must be >= 1 in both dimensions, got {size}")
        return size


class LeaderBase(Leader):
    """A leader batched over envs: :meth:`reset` for E episodes, then :meth:`zones` once per frame.

    Subclasses implement :meth:`_begin` (start E episodes) and :meth:`zone_array` (the zones of one frame).
    """

    Config: ClassVar[type[StrictModel]] = LeaderConfig
    closed_loop: ClassVar[bool] = False
    """Whether the leader reacts to what it perceives (then :meth:`zones` must be called frame by frame)."""

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.num_envs = 1
        self.leader_map: LeaderMap | None = None
        self.goal: Cell | None = None
        self.seed: int | None = None
        self._next_frame = 0
        self._ready = False

    # ---------------------------------------------------------------------- episodes

    def reset(
        self,
        problem: Problem | int | None = None,
        *,
        num_envs: int | None = None,
        seed: int | None = None,
        env_config: CrossingConfig | None = None,
    ) -> None:
        """Start ``num_envs`` episodes.

        Args:
            problem: The strategist's problem (its ``goal_zone`` corner, else ``goal``, becomes the goal
                unless the config fixes one), or an int: the number of envs (the goal stays the one already
                known).
            num_envs: Episodes played side by side (default: the previous value, 1 at first).
            seed: Seed of the leader's own randomness (if any).
            env_config: The game: map size, walls and spawn cells the leader plans with (default: the previous
                one; at first the problem's map size as an open field, else the paper's map).

        Raises:
            ConfigError: If the goal is off the map, or a goal-directed leader has no goal.
        """
        if isinstance(problem, (int, np.integer)) and not isinstance(problem, bool):
            num_envs, problem = int(problem), None
        if num_envs is not None:
            if num_envs < 1:
                raise ValueError(f"num_envs must be >= 1, got {num_envs}")
            self.num_envs = int(num_envs)
        if seed is not None:
            self.seed = int(seed)
        if env_config is not None:
            self.leader_map = LeaderMap.from_config(env_config)
        elif self.leader_map is None:
            size = problem.map_size if isinstance(problem, Problem) else None
            self.leader_map = (
                LeaderMap.open_field(*size) if size is not None else LeaderMap.from_config(CrossingConfig())
            )
        goal = self.config.goal  # type: ignore[attr-defined]
        if goal is None and isinstance(problem, Problem):
            goal = problem.goal_zone[0] if problem.goal_zone is not None else problem.goal
        if goal is not None:
            self.goal = self.leader_map.check_cell(goal, "goal")
        elif self.goal is not None:
            self.goal = self.leader_map.check_cell(self.goal, "goal")
        self._begin()
        self._next_frame = 0
        self._ready = True

    def _begin(self) -> None:  # noqa: B027 (open-loop leaders keep no per-episode state)
        """Start the episodes (per-env state)."""

    def goal_corner(self) -> Cell:
        """The goal as a zone corner that fits the map."""
        if self.goal is None:
            raise ConfigError(
                f"{type(self).__name__} has no goal: set config.goal or pass a Problem with a goal to reset()"
            )
        assert self.leader_map is not None
        return self.leader_map.fit_corner(self.goal, self.zone_size)

    @property
    def zone_size(self) -> tuple[int, int]:
        """The zone size (w, h)."""
        return tuple(self.config.size)  # type: ignore[attr-defined,return-value]

    # ---------------------------------------------------------------------- zones

    def zone_array(self, frame: int, events: Any = None) -> np.ndarray:
        """Int (E, 4) zones (x, y, w, h) to set before step ``frame``; a row with w = 0 means no zone.

        Args:
            frame: The step about to be taken (0 right after reset).
            events: The previous step's :class:`CrossingEvents` ((E, N) arrays), ``None`` at frame 0 (or when
                nothing was perceived).
        """
        if not self._ready:
            self.reset()
        if self.closed_loop:
            if frame != self._next_frame:
                raise ValueError(
                    f"{type(self).__name__} is closed-loop: call zones() once per frame, in order, "
                    "after reset() "
                    f"(expected frame {self._next_frame}, got {frame})"
                )
            self._next_frame += 1
        if frame < 0:
            raise ValueError(f"frame must be >= 0, got {frame}")
        rects = self._zone_array(int(frame), events)
        return rects

    def _zone_array(self, frame: int, events: Any) -> np.ndarray:
        raise NotImplementedError

    def zones(self, frame: int, events: Any = None) -> list[Zone | None]:
        """One zone (or ``None``) per env to set before step ``frame``; see :meth:`zone_array`."""
        return [zone_of_row(row) for row in self.zone_array(frame, events)]

    def zone(self, frame: int, perception: Any = None) -> Zone | None:
        """The zone before step ``frame`` of a single episode (``num_envs == 1``).

        Args:
            frame: The step about to be taken.
            perception: The previous step's events of that episode ((N,) arrays) or follower positions (N, 2).
        """
        if self._ready and self.num_envs != 1:
            raise ValueError(f"zone() serves one episode; this leader plays {self.num_envs}: use zones()")
        return self.zones(frame, _batched_events(perception))[0]

    # ---------------------------------------------------------------------- artifacts

    def state_dict(self) -> dict[str, Any]:
        """JSON-able parameters: the class, the registry id and the config."""
        return {
            "format": STATE_FORMAT,
            "class": type(self).__name__,
            "id": self.id,
            "config": self.config.model_dump(mode="json"),
        }

    @classmethod
    def from_state_dict(cls, data: Mapping[str, Any]) -> LeaderBase:
        """Rebuild a leader from :meth:`state_dict`'s output (any class in :data:`LEADER_CLASSES`).

        Raises:
            ConfigError: If the format tag or the class is unknown, or the config is invalid.
        """
        if not isinstance(data, Mapping) or data.get("format") != STATE_FORMAT:
            found = data.get("format") if isinstance(data, Mapping) else type(data).__name__
            raise ConfigError(f"not a leader state: format {found!r}, expected {STATE_FORMAT!r}")
        name = data.get("class")
        target = LEADER_CLASSES.get(str(name))
        if target is None:
            raise ConfigError(f"unknown leader class {name!r}; known: {', '.join(sorted(LEADER_CLASSES))}")
        if cls is not LeaderBase and not issubclass(target, cls):
            raise ConfigError(f"state holds a {name}, not a {cls.__name__}")
        return target._from_state(data)

    @classmethod
    def _from_state(cls, data: Mapping[str, Any]) -> LeaderBase:
        return cls(dict(data.get("config", {})))


# ---------------------------------------------------------------------- the baseline


@register_role("leader", "none", description="no target zone (the baseline)")
class NoLeader(LeaderBase):
    """No target zone at any frame: the followers are on their own (the baseline)."""

    def _zone_array(self, frame: int, events: Any) -> np.ndarray:
        return np.zeros((self.num_envs, 4), dtype=np.int64)
