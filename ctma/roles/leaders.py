"""Leaders: who moves a team's target zone, and how a leader learns to (CTMA step 3).

In the Crossing the leader is a drone hovering over the team's 5x5 target zone: it decides where the zone is
before every step, and its followers (any :data:`~ctma.roles.base.Actor`) were trained to gather inside it.
Leaders here:

* :class:`NoLeader` (``"none"``) — no zone at all (the baseline).
* :class:`TrajectoryLeader` (``"trajectory"``; the paper's presets as ``"paper-T1"`` .. ``"paper-T8"``;
  goal-directed shapes as ``"goal-straight"``, ``"goal-east-then-south"``, ``"goal-south-then-east"``) — open
  loop: waypoints and dwell times, a :class:`~ctma.sims.zones.WaypointTrajectory` underneath. Goal-directed
  trajectories put a waypoint every ``step_cells`` cells along a path from the spawn to the goal and end on
  the goal.
* :class:`FeedbackLeader` (``"feedback"``) — closed loop, the learned leader: each step it counts the
  followers in or near its zone (what a drone above the zone sees) and advances the zone along its path to the
  goal only when enough of them are with it. Its few parameters (advance threshold, cells per advance, minimum
  dwell, patience, perception radius, where it starts, the path's bend) are learned by the cross-entropy
  method (:func:`train_feedback_leader`) over batched leader-sim episodes with the followers frozen: one
  generation is one batched rollout, one env per candidate and repeat.
* :class:`DroneLeader` (``"drone"``) — the original's drone-leader idea: a small MLP over the normalised delta
  to the goal and the fraction of followers with the zone picks N/E/S/W/stay every few steps, trained with
  REINFORCE (:func:`train_drone_leader`).

The leader's dilemma is the paper's open problem: reach the rich pile fast, yet keep the majority of the team
with the zone so that it crosses over. :class:`LeaderScore` turns an episode into one number that weighs both
(agents crossed, apples per agent, how early the majority crossed).

Interface (every leader here, batched over envs)::

    leader.reset(problem, num_envs=E, env_config=config)   # goal: the problem's; walls, spawn: the config's
    zones = leader.zones(frame, events)    # before step `frame`: one Zone | None per env (last step's events)
    leader.state_dict() / Leader.from_state_dict(data)      # JSON-able parameters for artifacts

``reset(E)`` (an int) only restarts E episodes toward the goal already known. :func:`evaluate_leader` plays
all episodes of a leader and a follower actor as one batch and reports the crossing metrics with confidence
intervals.

Paths. A zone moves through *corners* (its north-west cell). Paths are planned for the zone's centre: a
straight raster line when no wall lies on it, otherwise a shortest walkable path (breadth-first) pulled taut
into straight legs, so that a leader leads through the gap of a barrier instead of into the wall. The leader
is assumed to know the map (the paper's leader "has a map of the game space"); without one it plans on an open
field.
"""

from __future__ import annotations

import inspect
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from pydantic import Field, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.eval.metrics import PAPER_CROSSED_REGION, EpisodeMetrics, mean_ci
from ctma.roles.base import Actor, Leader, register_role
from ctma.roles.world import Problem, SimSpec
from ctma.seeding import derive_seed, numpy_rng, torch_generator
from ctma.sims.crossing.config import CrossingConfig, Zone
from ctma.sims.crossing.engine import CrossingVecEnv
from ctma.sims.crossing.types import CrossingEvents
from ctma.sims.grid import reachable
from ctma.sims.zones import (
    PAPER_TRAJECTORY_NAMES,
    ZONE_SIZE,
    SwitchRule,
    WaypointTrajectory,
    paper_trajectory,
)

Cell = tuple[int, int]
FollowerFactory = Callable[[int, int], Actor]
"""``factory(num_envs, seed) -> actor``: a fresh follower actor for one batch of episodes."""
FollowerSource = Actor | FollowerFactory
"""An actor (its ``reset()`` is called, when it has one, before each batch) or a :data:`FollowerFactory`."""

STATE_FORMAT = "ctma.leader/1"
"""The ``format`` tag of :meth:`LeaderBase.state_dict`."""

_NO_ZONE = np.zeros(4, dtype=np.int64)  # a zone row (x, y, w, h) with w = 0 means "no zone"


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


# ---------------------------------------------------------------------- paths


def line_cells(a: Cell, b: Cell) -> list[Cell]:
    """The 8-connected raster line from ``a`` to ``b``, ends included: a cell per step of the longer axis."""
    (ax, ay), (bx, by) = a, b
    steps = max(abs(bx - ax), abs(by - ay))
    if steps == 0:
        return [(int(ax), int(ay))]
    t = np.arange(steps + 1) / steps
    # floor(v + 0.5) rounds halves the same way in both directions of travel, unlike banker's rounding.
    xs = np.floor(ax + t * (bx - ax) + 0.5).astype(int)
    ys = np.floor(ay + t * (by - ay) + 0.5).astype(int)
    return [(int(x), int(y)) for x, y in zip(xs, ys, strict=True)]


def _line_is_free(a: Cell, b: Cell, walls: np.ndarray) -> bool:
    """No wall on the raster line, and no diagonal step squeezing between two walls."""
    cells = line_cells(a, b)
    for (x0, y0), (x1, y1) in zip(cells, cells[1:] + [cells[-1]], strict=True):
        if walls[x1, y1]:
            return False
        if x0 != x1 and y0 != y1 and walls[x1, y0] and walls[x0, y1]:
            return False
    return not walls[cells[0]]


def _shortest_path(a: Cell, b: Cell, walls: np.ndarray) -> list[Cell] | None:
    """A shortest 4-connected path from ``a`` to ``b`` through non-wall cells (the ends may be walls)."""
    width, height = walls.shape
    previous = np.full((width, height, 2), -1, dtype=np.int64)
    seen = np.zeros((width, height), dtype=bool)
    seen[a] = True
    queue = deque([a])
    while queue:
        x, y = queue.popleft()
        if (x, y) == b:
            path = [b]
            while path[-1] != a:
                px, py = previous[path[-1]]
                path.append((int(px), int(py)))
            return path[::-1]
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if (
                0 <= nx < width
                and 0 <= ny < height
                and not seen[nx, ny]
                and (not walls[nx, ny] or (nx, ny) == b)
            ):
                seen[nx, ny] = True
                previous[nx, ny] = (x, y)
                queue.append((nx, ny))
    return None


def _pull_taut(path: list[Cell], walls: np.ndarray) -> list[Cell]:
    """The vertices of ``path`` once every run that a free straight line can cut short is replaced by it."""
    vertices = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not _line_is_free(path[i], path[j], walls):
            j -= 1
        vertices.append(path[j])
        i = j
    return vertices


def _leg_vertices(a: Cell, b: Cell, walls: np.ndarray) -> list[Cell]:
    """Legs from ``a`` to ``b``: just (a, b) when the line is free, else a shortest path pulled taut."""
    if _line_is_free(a, b, walls):
        return [a, b]
    path = _shortest_path(a, b, walls)
    if path is None:  # unreachable: fly straight and let the followers do what they can
        return [a, b]
    return _pull_taut(path, walls)


def _reachable(start: Cell, walls: np.ndarray) -> np.ndarray:
    """Bool [x, y]: non-wall cells 4-connected to ``start`` (``start`` itself included)."""
    return reachable(walls, start)


def _snap(cell: Cell, allowed: np.ndarray) -> Cell:
    """The allowed cell nearest to ``cell`` (Euclidean; ties: x-major order); ``cell`` if none is."""
    if allowed[cell]:
        return cell
    candidates = np.argwhere(allowed)
    if len(candidates) == 0:
        return cell
    distance = ((candidates - np.array(cell)) ** 2).sum(axis=1)
    x, y = candidates[int(np.argmin(distance))]
    return int(x), int(y)


@dataclass(frozen=True)
class Route:
    """A planned zone route.

    Attributes:
        path: Zone corners from the start to the goal, consecutive ones at most one cell apart in x and y.
        bends: Indices into ``path`` of the route's vertices (start, bends round walls and via points, goal).
    """

    path: list[Cell]
    bends: list[int]


def plan_route(
    start: Cell,
    goal: Cell,
    leader_map: LeaderMap,
    size: tuple[int, int] = ZONE_SIZE,
    via: Sequence[Cell] = (),
) -> Route:
    """A route for the zone from corner ``start`` to corner ``goal`` through the corners ``via``.

    The zone's centre is planned: each leg is a straight raster line when no wall lies on it, else a shortest
    walkable path pulled taut into straight legs. A via point whose centre falls on a wall (or out of the
    start's reach) is moved to the nearest reachable cell, so that a bend never sends the zone through a wall.

    Args:
        start: First zone corner.
        goal: Last zone corner.
        leader_map: The map (size and walls).
        size: Zone size (w, h).
        via: Intermediate corners, visited in order.

    Returns:
        The :class:`Route`; every corner lies on the map.
    """
    w, h = size
    half = (w // 2, h // 2)
    corners = [leader_map.fit_corner(c, size) for c in (start, *via, goal)]
    centres = [(cx + half[0], cy + half[1]) for cx, cy in corners]
    walls = leader_map.walls
    if len(centres) > 2:
        reach = _reachable(centres[0], walls)
        centres[1:-1] = [_snap(c, reach) for c in centres[1:-1]]
    vertices = [centres[0]]
    for a, b in zip(centres, centres[1:], strict=False):
        vertices += _leg_vertices(a, b, walls)[1:]
    path: list[Cell] = []
    bends: list[int] = []
    for k, (a, b) in enumerate(zip(vertices, vertices[1:] + [vertices[-1]], strict=True)):
        cells = line_cells(a, b) if k < len(vertices) - 1 else [a]
        for i, (cx, cy) in enumerate(cells):
            corner = leader_map.fit_corner((cx - half[0], cy - half[1]), size)
            if not path or path[-1] != corner:
                path.append(corner)
            if i == 0 and (not bends or bends[-1] != len(path) - 1):
                bends.append(len(path) - 1)
    return Route(path, bends)


def plan_path(
    start: Cell,
    goal: Cell,
    leader_map: LeaderMap,
    size: tuple[int, int] = ZONE_SIZE,
    via: Sequence[Cell] = (),
) -> list[Cell]:
    """The corners of :func:`plan_route`'s route (see there)."""
    return plan_route(start, goal, leader_map, size, via).path


def waypoints_every(path: Sequence[Cell], step_cells: int, bends: Sequence[int] = ()) -> list[Cell]:
    """Waypoints along ``path``: on each leg between consecutive ``bends``, every ``step_cells``-th cell and
    the leg's end (so every bend and the last cell are waypoints; the start is not)."""
    if step_cells < 1:
        raise ConfigError(f"step_cells must be >= 1, got {step_cells}")
    marks = sorted({0, len(path) - 1, *(b for b in bends if 0 <= b < len(path))})
    indices: list[int] = []
    for a, b in zip(marks, marks[1:], strict=False):
        indices += list(range(a + step_cells, b, step_cells)) + [b]
    if not indices:
        indices = [len(path) - 1]
    return [(int(path[i][0]), int(path[i][1])) for i in indices]


PathShape = Literal["straight", "east_then_south", "south_then_east"]
PATH_SHAPES: tuple[str, ...] = ("straight", "east_then_south", "south_then_east")


def shape_via(start: Cell, goal: Cell, shape: PathShape) -> list[Cell]:
    """The bend of a path shape: none (straight), along x first (east_then_south) or along y first.

    ``east`` and ``south`` name the paper's case (goal east and south of the spawn); for other goals the legs
    run the same way along x first or y first.
    """
    if shape == "straight":
        return []
    if shape == "east_then_south":
        return [(goal[0], start[1])]
    if shape == "south_then_east":
        return [(start[0], goal[1])]
    raise ConfigError(f"unknown path shape {shape!r}; allowed: {', '.join(PATH_SHAPES)}")


# ---------------------------------------------------------------------- perception


def followers_with_zone(rects: np.ndarray, events: Any, radius: int | np.ndarray = 0) -> np.ndarray:
    """How many followers each env's leader sees with its zone: inside it or within ``radius`` cells of it.

    Args:
        rects: Int (E, 4) zones (x, y, w, h); w = 0 means no zone (then nobody counts).
        events: The last step's :class:`CrossingEvents` ((E, N) arrays; ``position`` (E, N, 2), (-1, -1) while
            out), or an (E, N, 2) array of positions.
        radius: Chebyshev distance from the zone rectangle that still counts (one value or one per env).

    Returns:
        Int (E,) counts.
    """
    positions = np.asarray(getattr(events, "position", events))
    in_zone = getattr(events, "in_target_zone", None)
    if positions.ndim != 3 or positions.shape[-1] != 2 or positions.shape[0] != len(rects):
        raise ValueError(f"expected follower positions (E={len(rects)}, N, 2), got shape {positions.shape}")
    x, y = positions[..., 0], positions[..., 1]
    alive = (x >= 0) & (y >= 0)
    x0, y0, w, h = (rects[:, k, None] for k in range(4))
    dx = np.maximum(np.maximum(x0 - x, x - (x0 + w - 1)), 0)
    dy = np.maximum(np.maximum(y0 - y, y - (y0 + h - 1)), 0)
    radius = np.broadcast_to(np.asarray(radius), (len(rects),))[:, None]
    near = alive & (np.maximum(dx, dy) <= radius) & (w > 0)
    if in_zone is not None:
        near |= np.asarray(in_zone, dtype=bool) & (w > 0)
    return near.sum(axis=1)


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
        return [_as_zone(row) for row in self.zone_array(frame, events)]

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
        """Rebuild a leader from :meth:`state_dict`'s output (any leader class of this module).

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


def _as_zone(row: np.ndarray) -> Zone | None:
    x, y, w, h = (int(v) for v in row)
    return None if w == 0 else ((x, y), (w, h))


# ---------------------------------------------------------------------- open-loop leaders


@register_role("leader", "none", description="no target zone (the baseline)")
class NoLeader(LeaderBase):
    """No target zone at any frame: the followers are on their own (the baseline)."""

    def _zone_array(self, frame: int, events: Any) -> np.ndarray:
        return np.zeros((self.num_envs, 4), dtype=np.int64)


class TrajectoryLeaderConfig(LeaderConfig):
    """A waypoint trajectory: a paper preset, explicit waypoints, or a path toward the goal.

    Exactly one source: ``preset`` (``"T1"`` .. ``"T8"``), ``waypoints`` (with ``durations``), or neither —
    then the trajectory is goal-directed: a waypoint every ``step_cells`` cells along a ``shape`` path
    (bending through ``via``) from ``start`` to the goal, each held ``dwell`` steps, the goal ``final_dwell``.
    """

    preset: str | None = Field(None, description="a paper trajectory, T1..T8")
    mode: Literal["eval", "train"] = Field(
        "eval", description="preset durations: eval (100, last 400) or train"
    )
    waypoints: list[tuple[int, int]] | None = Field(None, description="explicit zone corners")
    durations: list[int] | None = Field(None, description="explicit steps per waypoint")
    shape: PathShape = Field("straight", description="goal-directed path shape")
    via: list[tuple[int, int]] = Field(
        default_factory=list, description="goal-directed: corners to pass through"
    )
    start: tuple[int, int] | None = Field(
        None, description="goal-directed: first corner (default: the spawn's)"
    )
    step_cells: int = Field(10, ge=1, description="goal-directed: cells between waypoints")
    dwell: int = Field(100, ge=1, description="goal-directed: steps at each waypoint but the last")
    final_dwell: int = Field(400, ge=1, description="goal-directed: steps at the goal")
    rule: SwitchRule = Field("paper", description="waypoint switching rule (see ctma.sims.zones)")
    length: int | None = Field(None, ge=1, description="episode length override")
    name: str | None = Field(None, description="a label for reports")

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, preset: str | None) -> str | None:
        if preset is None:
            return None
        key = preset.strip().upper()
        if key not in PAPER_TRAJECTORY_NAMES:
            raise ValueError(
                f"unknown trajectory preset {preset!r}; allowed: {', '.join(PAPER_TRAJECTORY_NAMES)}"
            )
        return key

    @model_validator(mode="after")
    def _one_source(self) -> TrajectoryLeaderConfig:
        if self.preset is not None and self.waypoints is not None:
            raise ValueError("give either a preset or waypoints, not both")
        if self.waypoints is not None:
            if not self.waypoints:
                raise ValueError("waypoints must not be empty")
            if self.durations is None or len(self.durations) != len(self.waypoints):
                raise ValueError("explicit waypoints need one duration each")
        elif self.durations is not None:
            raise ValueError("durations go with explicit waypoints")
        return self


@register_role(
    "leader", "trajectory", description="waypoints and dwell times (paper presets or toward the goal)"
)
class TrajectoryLeader(LeaderBase):
    """An open-loop leader: the zone follows a :class:`~ctma.sims.zones.WaypointTrajectory` in every env.

    Examples:
        >>> TrajectoryLeader(preset="T8").zones(199)                       # doctest: +SKIP
        [((55, 5), (5, 5))]
        >>> leader = TrajectoryLeader(shape="east_then_south", goal=(54, 4))
        >>> leader.reset(env_config=CrossingConfig()); leader.trajectory.waypoints[-1]
        (54, 4)
    """

    Config = TrajectoryLeaderConfig

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.trajectory: WaypointTrajectory | None = None
        if self.config.preset is not None or self.config.waypoints is not None:
            self.trajectory = self._fixed_trajectory()

    def _fixed_trajectory(self) -> WaypointTrajectory:
        cfg = self.config
        if cfg.preset is not None:
            return paper_trajectory(cfg.preset, mode=cfg.mode, length=cfg.length, rule=cfg.rule)
        return WaypointTrajectory(
            cfg.waypoints,
            cfg.durations,
            size=cfg.size,
            name=cfg.name or "trajectory",
            length=cfg.length,
            rule=cfg.rule,
        )

    def _begin(self) -> None:
        assert self.leader_map is not None
        cfg = self.config
        if cfg.preset is not None or cfg.waypoints is not None:
            self.trajectory = self._fixed_trajectory()
            self.trajectory.validate(self.leader_map.width, self.leader_map.height)
            return
        goal = self.goal_corner()
        start = (
            self.leader_map.fit_corner(cfg.start, cfg.size)
            if cfg.start
            else self.leader_map.spawn_corner(cfg.size)
        )
        via = list(cfg.via) or shape_via(start, goal, cfg.shape)
        route = plan_route(start, goal, self.leader_map, cfg.size, via=via)
        points = waypoints_every(route.path, cfg.step_cells, route.bends)
        durations = [cfg.dwell] * (len(points) - 1) + [cfg.final_dwell]
        self.trajectory = WaypointTrajectory(
            points,
            durations,
            size=cfg.size,
            name=cfg.name or f"goal-{cfg.shape}",
            length=cfg.length,
            rule=cfg.rule,
        )

    @property
    def length(self) -> int | None:
        """The episode length the trajectory implies (known after :meth:`reset` for goal-directed ones)."""
        return None if self.trajectory is None else self.trajectory.length

    def _zone_array(self, frame: int, events: Any) -> np.ndarray:
        assert self.trajectory is not None
        (x, y), (w, h) = self.trajectory.zone_at(frame)  # type: ignore[misc]
        return np.tile(np.array([x, y, w, h], dtype=np.int64), (self.num_envs, 1))


for _name in PAPER_TRAJECTORY_NAMES:
    registry.register(
        "leader",
        f"paper-{_name}",
        TrajectoryLeader,
        description=f"the paper's trajectory {_name}",
        preset=_name,
    )
for _shape in PATH_SHAPES:
    registry.register(
        "leader",
        f"goal-{_shape.replace('_', '-')}",
        TrajectoryLeader,
        description=f"waypoints every 10 cells along a {_shape.replace('_', ' ')} path to the goal",
        shape=_shape,
    )


# ---------------------------------------------------------------------- the feedback leader


class FeedbackLeaderConfig(LeaderConfig):
    """A closed-loop leader's parameters (those :func:`train_feedback_leader` learns are marked *learned*)."""

    start: tuple[int, int] | None = Field(None, description="path start corner (default: the spawn's)")
    advance_fraction: float = Field(
        0.6, ge=0.0, le=1.0, description="learned: advance when this fraction of the team is with the zone"
    )
    cells_per_advance: int = Field(
        1, ge=1, le=64, description="learned: cells moved along the path per advance"
    )
    min_dwell: int = Field(5, ge=1, description="learned: steps at a position before the next advance")
    max_wait: int = Field(
        150, ge=1, description="learned: patience; advance anyway after this many steps at one position"
    )
    near_radius: int = Field(
        1, ge=0, le=20, description="learned: followers this close to the zone count as with it"
    )
    start_cells: int = Field(5, ge=0, description="learned: the zone starts this many cells along its path")
    via_u: float = Field(
        0.5, ge=0.0, le=1.0, description="learned: bend point x, as a fraction of start->goal"
    )
    via_v: float = Field(
        0.5, ge=0.0, le=1.0, description="learned: bend point y, as a fraction of start->goal"
    )
    final_dwell: int | None = Field(
        None, ge=0, description="steps at the goal before the zone is lifted (None: it stays to the end)"
    )


@dataclass
class _FeedbackState:
    """Per-env state of a batch of feedback-leader episodes."""

    paths: np.ndarray  # (E, L, 2) corners, padded with the goal
    last: np.ndarray  # (E,) index of the goal in each path
    index: np.ndarray  # (E,) current position along the path
    dwell: np.ndarray  # (E,) steps spent at the current position
    at_goal: np.ndarray  # (E,) steps spent at the goal
    arrival: np.ndarray  # (E,) frame the goal was reached, -1 before


@register_role(
    "leader", "feedback", description="closed loop: advances toward the goal when followers keep up"
)
class FeedbackLeader(LeaderBase):
    """A closed-loop leader that waits for its followers.

    Each frame, from the previous step's events, it counts the followers inside its zone or within
    ``near_radius`` cells of it. After at least ``min_dwell`` steps at a position it advances
    ``cells_per_advance`` cells along its path to the goal when that count reaches ``advance_fraction`` of the
    team, or after ``max_wait`` steps in any case (a leader that waits forever for a lost follower loses the
    whole team's time). The path runs from the spawn's zone through a bend point (``via_u``, ``via_v``:
    fractions of the start-to-goal offset along x and y; 0.5/0.5 is straight, 1/0 along x first, 0/1 along y
    first) to the goal, around walls.

    A *population* leader plays a different parameter set in each block of envs (:meth:`population`); that is
    how the cross-entropy method evaluates a whole generation in one batched rollout.
    """

    Config = FeedbackLeaderConfig
    closed_loop = True

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.members: list[FeedbackLeaderConfig] = [self.config]  # type: ignore[list-item]
        self._state: _FeedbackState | None = None

    @classmethod
    def population(cls, members: Sequence[FeedbackLeaderConfig | Mapping[str, Any]]) -> FeedbackLeader:
        """A leader whose envs are split into ``len(members)`` equal blocks, block m playing ``members[m]``.

        ``reset`` then needs a multiple of ``len(members)`` envs (the repeats of each member are consecutive).
        """
        if len(members) == 0:
            raise ConfigError("a population needs at least one member")
        configs = [
            m if isinstance(m, FeedbackLeaderConfig) else build(FeedbackLeaderConfig, dict(m))
            for m in members
        ]
        leader = cls(configs[0])
        leader.members = configs
        return leader

    def _per_env(self, name: str) -> np.ndarray:
        """A parameter as an (E,) array over the envs (members repeated over their blocks)."""
        repeats = self.num_envs // len(self.members)
        values = [getattr(m, name) for m in self.members]
        return np.repeat(np.asarray(values), repeats)

    def _member_path(self, member: FeedbackLeaderConfig) -> list[Cell]:
        assert self.leader_map is not None
        size = tuple(member.size)
        goal = self.leader_map.fit_corner(
            member.goal if member.goal is not None else self.goal_corner(), size
        )
        start = (
            self.leader_map.fit_corner(member.start, size)
            if member.start is not None
            else self.leader_map.spawn_corner(size)
        )
        via = (
            int(round(start[0] + member.via_u * (goal[0] - start[0]))),
            int(round(start[1] + member.via_v * (goal[1] - start[1]))),
        )
        return plan_path(start, goal, self.leader_map, size, via=[via])

    def _begin(self) -> None:
        if self.num_envs % len(self.members):
            raise ValueError(
                f"a population of {len(self.members)} leaders needs a multiple of {len(self.members)} envs, "
                f"got {self.num_envs}"
            )
        cache: dict[str, list[Cell]] = {}
        paths = []
        for member in self.members:
            key = member.model_dump_json(include={"goal", "start", "via_u", "via_v", "size"})
            if key not in cache:
                cache[key] = self._member_path(member)
            paths.append(cache[key])
        longest = max(len(p) for p in paths)
        padded = np.array([p + [p[-1]] * (longest - len(p)) for p in paths], dtype=np.int64)
        repeats = self.num_envs // len(self.members)
        last = np.repeat([len(p) - 1 for p in paths], repeats)
        start = np.minimum(self._per_env("start_cells"), last)
        E = self.num_envs
        self._state = _FeedbackState(
            paths=np.repeat(padded, repeats, axis=0),
            last=last,
            index=start.astype(np.int64),
            dwell=np.zeros(E, dtype=np.int64),
            at_goal=np.zeros(E, dtype=np.int64),
            arrival=np.where(start == last, 0, -1).astype(np.int64),
        )
        self._params = {
            name: self._per_env(name)
            for name in ("advance_fraction", "cells_per_advance", "min_dwell", "max_wait", "near_radius")
        }
        final = [m.final_dwell if m.final_dwell is not None else -1 for m in self.members]
        self._params["final_dwell"] = np.repeat(final, repeats)
        self._sizes = np.repeat(np.array([m.size for m in self.members], dtype=np.int64), repeats, axis=0)

    def _rects(self) -> np.ndarray:
        state = self._state
        assert state is not None
        corners = state.paths[np.arange(self.num_envs), state.index]
        rects = np.concatenate([corners, self._sizes], axis=1)
        final = self._params["final_dwell"]
        lifted = (final >= 0) & (state.at_goal >= final) & (state.index == state.last)
        rects[lifted] = _NO_ZONE
        return rects

    def _zone_array(self, frame: int, events: Any) -> np.ndarray:
        state = self._state
        assert state is not None
        if frame == 0:
            return self._rects()
        p = self._params
        reached = state.index == state.last
        state.at_goal += reached
        state.dwell += 1
        if events is not None:
            with_zone = followers_with_zone(self._rects(), events, p["near_radius"])
            num_agents = np.asarray(getattr(events, "position", events)).shape[1]
            enough = with_zone >= p["advance_fraction"] * num_agents - 1e-9
        else:  # nothing perceived: only patience can move the zone
            enough = np.zeros(self.num_envs, dtype=bool)
        advance = ~reached & (state.dwell >= p["min_dwell"]) & (enough | (state.dwell >= p["max_wait"]))
        state.index = np.where(
            advance, np.minimum(state.index + p["cells_per_advance"], state.last), state.index
        )
        state.dwell[advance] = 0
        state.arrival = np.where((state.arrival < 0) & (state.index == state.last), frame, state.arrival)
        return self._rects()

    @property
    def arrival_frames(self) -> np.ndarray:
        """Int (E,): the frame each env's zone reached the goal, -1 where it has not (yet)."""
        return np.full(self.num_envs, -1) if self._state is None else self._state.arrival.copy()

    def path(self, member: int = 0) -> list[Cell]:
        """The path (zone corners) of a member, planned on the map known at the last :meth:`reset`."""
        if self.leader_map is None:
            self.reset()
        return self._member_path(self.members[member])

    def state_dict(self) -> dict[str, Any]:
        data = super().state_dict()
        if len(self.members) > 1:
            data["members"] = [m.model_dump(mode="json") for m in self.members]
        return data

    @classmethod
    def _from_state(cls, data: Mapping[str, Any]) -> LeaderBase:
        if "members" in data:
            return cls.population(list(data["members"]))
        return cls(dict(data.get("config", {})))


# ---------------------------------------------------------------------- the drone leader

DRONE_MOVES = np.array([(0, -1), (1, 0), (0, 1), (-1, 0), (0, 0)], dtype=np.int64)
"""The drone's actions: N, E, S, W (one cell each) and stay."""
DRONE_ACTION_NAMES = ("N", "E", "S", "W", "stay")


class DroneLeaderConfig(LeaderConfig):
    """The drone leader's network and how often it acts."""

    start: tuple[int, int] | None = Field(None, description="first zone corner (default: the spawn's)")
    hidden: int = Field(32, ge=1, le=1024, description="hidden units of the MLP")
    init_seed: int = Field(0, description="seed of the initial weights (when no weights are given)")
    decision_every: int = Field(5, ge=1, description="the drone moves at most once every this many steps")
    near_radius: int = Field(1, ge=0, le=20, description="followers this close to the zone count as with it")
    temperature: float = Field(1.0, gt=0.0, description="softmax temperature")
    greedy: bool = Field(False, description="take the most probable action instead of sampling")
    weights: dict[str, list[Any]] | None = Field(None, description="trained MLP parameters (nested lists)")


class DroneNet(torch.nn.Module):
    """Linear(3 -> hidden) + ReLU + Linear(hidden -> 5): inputs (dx / width, dy / height, fraction with zone).

    Weights start as PyTorch's default U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn from ``seed`` (not the global
    RNG).
    """

    def __init__(self, hidden: int = 32, seed: int = 0) -> None:
        super().__init__()
        self.body = torch.nn.Sequential(
            torch.nn.Linear(3, hidden), torch.nn.ReLU(), torch.nn.Linear(hidden, 5)
        )
        generator = torch_generator(seed, "drone-net")
        with torch.no_grad():
            for layer in (self.body[0], self.body[2]):
                bound = 1.0 / math.sqrt(layer.in_features)
                for tensor in (layer.weight, layer.bias):
                    tensor.copy_((torch.rand(tensor.shape, generator=generator) * 2 - 1) * bound)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Action logits (B, 5)."""
        return self.body(features)


@register_role(
    "leader", "drone", description="an MLP drone (delta to goal + follower fraction -> N/E/S/W/stay)"
)
class DroneLeader(LeaderBase):
    """The original's drone-leader idea: an MLP moves the zone one cell N/E/S/W or keeps it, every few steps.

    Inputs per env: the normalised delta from the zone to the goal ((gx - x) / width, (gy - y) / height) and
    the fraction of the team in or near the zone. Train it with :func:`train_drone_leader`.
    """

    Config = DroneLeaderConfig
    closed_loop = True

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.net = DroneNet(self.config.hidden, self.config.init_seed)
        if self.config.weights is not None:
            self.net.load_state_dict(
                {k: torch.tensor(v, dtype=torch.float32) for k, v in self.config.weights.items()}
            )
        self._corner = np.zeros((1, 2), dtype=np.int64)
        self._generator: torch.Generator | None = None
        self.record: list[tuple[torch.Tensor, torch.Tensor]] | None = None
        """When a list, every decision's (features, actions) is appended (used by training)."""

    def _begin(self) -> None:
        assert self.leader_map is not None
        size = self.zone_size
        self.goal_corner()  # fail early without a goal
        start = (
            self.leader_map.fit_corner(self.config.start, size)
            if self.config.start
            else self.leader_map.spawn_corner(size)
        )
        self._corner = np.tile(np.array(start, dtype=np.int64), (self.num_envs, 1))
        self._generator = torch_generator(self.seed if self.seed is not None else 0, "drone-leader")

    def _rects(self) -> np.ndarray:
        sizes = np.tile(np.array(self.zone_size, dtype=np.int64), (self.num_envs, 1))
        return np.concatenate([self._corner, sizes], axis=1)

    def features(self, events: Any) -> torch.Tensor:
        """Float (E, 3): the network's inputs for the current zones and the last step's events."""
        assert self.leader_map is not None
        goal = np.array(self.goal_corner(), dtype=np.float64)
        delta = (goal[None, :] - self._corner) / np.array([self.leader_map.width, self.leader_map.height])
        if events is None:
            fraction = np.zeros(self.num_envs)
        else:
            count = followers_with_zone(self._rects(), events, self.config.near_radius)
            fraction = count / np.asarray(getattr(events, "position", events)).shape[1]
        return torch.tensor(np.column_stack([delta, fraction]), dtype=torch.float32)

    def _zone_array(self, frame: int, events: Any) -> np.ndarray:
        if frame > 0 and frame % self.config.decision_every == 0:
            features = self.features(events)
            with torch.no_grad():
                logits = self.net(features) / self.config.temperature
            if self.config.greedy:
                actions = logits.argmax(dim=1)
            else:
                actions = torch.multinomial(torch.softmax(logits, dim=1), 1, generator=self._generator)[:, 0]
            if self.record is not None:
                self.record.append((features, actions))
            assert self.leader_map is not None
            moved = self._corner + DRONE_MOVES[actions.numpy()]
            w, h = self.zone_size
            moved[:, 0] = np.clip(moved[:, 0], 0, self.leader_map.width - w)
            moved[:, 1] = np.clip(moved[:, 1], 0, self.leader_map.height - h)
            self._corner = moved
        return self._rects()

    def state_dict(self) -> dict[str, Any]:
        data = super().state_dict()
        data["config"]["weights"] = {k: v.tolist() for k, v in self.net.state_dict().items()}
        return data


LEADER_CLASSES: dict[str, type[LeaderBase]] = {
    cls.__name__: cls for cls in (NoLeader, TrajectoryLeader, FeedbackLeader, DroneLeader)
}
"""Leader classes :meth:`LeaderBase.from_state_dict` can rebuild, by class name."""


# ---------------------------------------------------------------------- rollouts and scores


@dataclass
class LeaderRollout:
    """Per-env results of one batch of leader episodes.

    Attributes:
        crossed: Int (E,) agents that ate inside the crossed region.
        apples_per_agent: Float (E,) apples eaten per agent.
        first_crossing: Float (E,) the step at which the first agent crossed (NaN if none did).
        majority_crossing: Float (E,) the step at which more than half the team had crossed (NaN if never).
        with_zone: Float (E,) mean fraction of the team in or within one cell of the zone over the episode.
        steps: Steps per episode.
        num_agents: Agents per env.
    """

    crossed: np.ndarray
    apples_per_agent: np.ndarray
    first_crossing: np.ndarray
    majority_crossing: np.ndarray
    with_zone: np.ndarray
    steps: int
    num_agents: int


class LeaderScore(StrictModel):
    """One number per episode: ``crossed * agents crossed + apples_per_agent * apples per agent + speed * s``.

    ``s`` = 1 - (step at which the majority had crossed) / steps, 0 if the majority never crossed: a small
    reward for getting the team over early.
    """

    crossed: float = Field(1.0, description="weight of the agents crossed")
    apples_per_agent: float = Field(0.05, description="weight of the apples per agent")
    speed: float = Field(1.0, description="weight of the early-majority bonus (in [0, 1])")

    def per_env(self, rollout: LeaderRollout) -> np.ndarray:
        """Float (E,) scores."""
        speed = np.where(
            np.isnan(rollout.majority_crossing), 0.0, 1.0 - rollout.majority_crossing / rollout.steps
        )
        return (
            self.crossed * rollout.crossed
            + self.apples_per_agent * rollout.apples_per_agent
            + self.speed * speed
        )


def _is_factory(source: Any) -> bool:
    """True for a ``factory(num_envs, seed)``: two or more required positional parameters."""
    try:
        signature = inspect.signature(source)
    except (TypeError, ValueError):
        return False
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = [p for p in signature.parameters.values() if p.kind in positional and p.default is p.empty]
    return len(required) >= 2


def follower_for(source: FollowerSource, num_envs: int, seed: int) -> Actor:
    """The follower actor for one batch: ``source(num_envs, seed)`` for a factory, else the actor (reset)."""
    if _is_factory(source):
        return source(num_envs, seed)  # type: ignore[call-arg]
    reset = getattr(source, "reset", None)
    if callable(reset):
        reset()
    return source  # type: ignore[return-value]


def rollout_leader(
    leader: LeaderBase,
    follower: FollowerSource,
    env_config: CrossingConfig,
    num_envs: int,
    steps: int | None = None,
    crossed_region: Zone | None = PAPER_CROSSED_REGION,
    seed: int = 0,
    problem: Problem | None = None,
) -> LeaderRollout:
    """Play ``num_envs`` episodes of ``steps`` steps in one batch: the leader moves each env's zone.

    Args:
        leader: The leader (reset here with ``num_envs``, ``env_config`` and ``problem``).
        follower: The follower actor or factory (:data:`FollowerSource`).
        env_config: The game (its ``episode_length`` is replaced by ``steps``).
        num_envs: Episodes played side by side.
        steps: Steps per episode (default ``env_config.episode_length``).
        crossed_region: Eating inside it counts as crossing; ``None``: nobody can cross (no rich region).
        seed: Seeds the follower factory and the leader's own randomness.
        problem: Handed to the leader's reset (its goal), if given.

    Returns:
        The :class:`LeaderRollout`.
    """
    steps = int(steps or env_config.episode_length)
    config = CrossingConfig(**{**env_config.model_dump(), "episode_length": steps})
    env = CrossingVecEnv(num_envs, config=config)
    leader.reset(problem, num_envs=num_envs, seed=derive_seed(seed, "leader"), env_config=config)
    actor = follower_for(follower, num_envs, derive_seed(seed, "follower"))
    obs = env.reset(packed=True)
    N = config.num_agents
    region = crossed_region if crossed_region is not None else ((0, 0), (1, 1))
    metrics = EpisodeMetrics(num_envs, N, region)
    first = np.full(num_envs, np.nan)
    majority = np.full(num_envs, np.nan)
    with_zone = np.zeros(num_envs)
    current = np.full((num_envs, 4), -1, dtype=np.int64)
    events = None
    for frame in range(steps):
        rects = leader.zone_array(frame, events)
        changed = np.any(rects != current, axis=1)
        if changed.any():
            for rect in np.unique(rects[changed], axis=0):
                envs = np.nonzero(changed & np.all(rects == rect, axis=1))[0]
                env.set_target_zone(_as_zone(rect), envs=envs)
            current = rects.copy()
        actions = np.asarray(actor(obs))
        if actions.shape != (num_envs, N):
            raise ValueError(
                f"follower actor returned actions of shape {actions.shape}, expected {(num_envs, N)}"
            )
        step = env.step(actions, packed=True)
        events = step.events
        metrics.update(step.rewards, events)
        with_zone += followers_with_zone(rects, events, 1) / N
        if crossed_region is not None:
            crossed = metrics.crossed()
            first = np.where(np.isnan(first) & (crossed > 0), frame + 1, first)
            majority = np.where(np.isnan(majority) & (crossed > N / 2), frame + 1, majority)
        obs = step.observations
    crossed = metrics.crossed() if crossed_region is not None else np.zeros(num_envs, dtype=np.int64)
    return LeaderRollout(
        crossed=crossed,
        apples_per_agent=metrics.apples_per_agent(),
        first_crossing=first,
        majority_crossing=majority,
        with_zone=with_zone / steps,
        steps=steps,
        num_agents=N,
    )


def evaluate_leader(
    leader: LeaderBase,
    follower_actor: FollowerSource,
    env_config: CrossingConfig | Mapping[str, Any] | None = None,
    episodes: int = 30,
    steps: int | None = None,
    crossed_region: Zone | None = PAPER_CROSSED_REGION,
    seed: int = 0,
    *,
    problem: Problem | None = None,
    score: LeaderScore | None = None,
    confidence: float = 0.95,
) -> dict[str, Any]:
    """Evaluate a leader with a follower actor: all episodes as one batch.

    Args:
        leader: The leader; its goal comes from its config, an earlier ``reset(problem)``, or ``problem``.
        follower_actor: The follower actor, or a factory ``factory(num_envs, seed) -> actor``.
        env_config: The game (default: the paper's).
        episodes: Episodes, played side by side.
        steps: Steps per episode (default: the env config's ``episode_length``).
        crossed_region: Eating inside it counts as crossing (default: the paper's, map x >= 31); ``None`` when
            the game has no rich region (nobody crosses).
        seed: Seeds the follower factory and the leader's randomness.
        problem: The problem handed to the leader's reset.
        score: How to score an episode (default :class:`LeaderScore`).
        confidence: Level of the t confidence intervals.

    Returns:
        ``crossed_mean``, ``crossed_ci``, ``apples_per_agent_mean``, ``apples_per_agent_ci``, ``score_mean``,
        ``score_ci``, ``first_crossing_mean`` (mean step of the first crossing over the episodes that had one,
        ``None`` if none), ``majority_crossing_mean`` (likewise for the majority), ``episodes_with_crossing``,
        ``with_zone_mean``, ``episodes``, ``steps``, and the per-episode lists ``crossed`` and
        ``apples_per_agent``. Intervals are half-widths (``None`` for a single episode).
    """
    if isinstance(env_config, Mapping):
        env_config = build(CrossingConfig, dict(env_config))
    env_config = env_config or CrossingConfig()
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    rollout = rollout_leader(
        leader, follower_actor, env_config, episodes, steps, crossed_region, seed, problem
    )
    scores = (score or LeaderScore()).per_env(rollout)

    def ci(values: np.ndarray) -> tuple[float, float | None]:
        mean, half = mean_ci(values, confidence)
        return mean, None if math.isnan(half) else half

    def mean_or_none(values: np.ndarray) -> float | None:
        finite = values[~np.isnan(values)]
        return float(finite.mean()) if finite.size else None

    crossed_mean, crossed_ci = ci(rollout.crossed)
    apples_mean, apples_ci = ci(rollout.apples_per_agent)
    score_mean, score_ci = ci(scores)
    return {
        "crossed_mean": crossed_mean,
        "crossed_ci": crossed_ci,
        "apples_per_agent_mean": apples_mean,
        "apples_per_agent_ci": apples_ci,
        "score_mean": score_mean,
        "score_ci": score_ci,
        "first_crossing_mean": mean_or_none(rollout.first_crossing),
        "majority_crossing_mean": mean_or_none(rollout.majority_crossing),
        "episodes_with_crossing": int(np.sum(~np.isnan(rollout.first_crossing))),
        "with_zone_mean": float(rollout.with_zone.mean()),
        "episodes": int(episodes),
        "steps": int(rollout.steps),
        "crossed": rollout.crossed.tolist(),
        "apples_per_agent": rollout.apples_per_agent.tolist(),
    }


# ---------------------------------------------------------------------- CEM training

LEARNED_BOUNDS: dict[str, tuple[float, float]] = {
    "advance_fraction": (0.0, 1.0),
    "cells_per_advance": (1.0, 6.0),
    "min_dwell": (1.0, 40.0),
    "max_wait": (10.0, 300.0),
    "near_radius": (0.0, 4.0),
    "start_cells": (0.0, 20.0),
    "via_u": (0.0, 1.0),
    "via_v": (0.0, 1.0),
}
"""The search box of each parameter the cross-entropy method learns (integers are rounded when used)."""

_INTEGER_PARAMS = {"cells_per_advance", "min_dwell", "max_wait", "near_radius", "start_cells", "final_dwell"}


class CEMConfig(StrictModel):
    """The cross-entropy method over :class:`FeedbackLeader` parameters.

    Each generation samples ``population`` parameter vectors from a Gaussian (clipped to ``bounds``), plays
    each for ``episodes_per_candidate`` episodes in one batched rollout, keeps the best ``elite_fraction`` and
    moves the mean and standard deviation toward them (``smoothing``; the deviation never falls below
    ``min_std`` of the range).
    """

    generations: int = Field(8, ge=1, le=1000)
    population: int = Field(16, ge=2, le=4096)
    episodes_per_candidate: int = Field(2, ge=1, le=256)
    elite_fraction: float = Field(0.25, gt=0.0, le=1.0)
    smoothing: float = Field(0.7, gt=0.0, le=1.0, description="weight of the elite in the new mean and std")
    init_std: float = Field(0.35, gt=0.0, description="initial std as a fraction of each range")
    min_std: float = Field(0.03, ge=0.0, description="std floor as a fraction of each range")
    include_mean: bool = Field(True, description="candidate 0 of every generation is the current mean")
    steps: int | None = Field(None, ge=1, description="steps per episode (default: the sim's episode length)")
    final_episodes: int = Field(8, ge=1, description="episodes to score the learned parameters at the end")
    score: LeaderScore = Field(default_factory=LeaderScore)
    bounds: dict[str, tuple[float, float]] = Field(default_factory=lambda: dict(LEARNED_BOUNDS))
    initial: dict[str, float] = Field(default_factory=dict, description="initial mean (default: box centre)")
    fixed: dict[str, Any] = Field(default_factory=dict, description="other FeedbackLeaderConfig fields")
    seed: int = Field(0, description="root seed of sampling and of the follower factory")

    @field_validator("bounds")
    @classmethod
    def _known_bounds(cls, bounds: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        if not bounds:
            raise ValueError("bounds must name at least one parameter to learn")
        for name, (lo, hi) in bounds.items():
            if name not in LEARNED_BOUNDS:
                raise ValueError(f"cannot learn {name!r}; learnable: {', '.join(LEARNED_BOUNDS)}")
            if not lo <= hi:
                raise ValueError(f"bounds of {name!r} must have low <= high, got {(lo, hi)}")
        return bounds

    @model_validator(mode="after")
    def _consistent(self) -> CEMConfig:
        unknown = [k for k in self.initial if k not in self.bounds]
        if unknown:
            raise ValueError(f"initial values for parameters not learned: {unknown}")
        clash = [k for k in self.fixed if k in self.bounds]
        if clash:
            raise ValueError(f"parameters both fixed and learned: {clash}")
        bad = [k for k in self.fixed if k not in FeedbackLeaderConfig.model_fields]
        if bad:
            raise ValueError(
                f"unknown fixed parameters {bad}; allowed: {', '.join(FeedbackLeaderConfig.model_fields)}"
            )
        return self


@dataclass
class CEMResult:
    """What :func:`train_feedback_leader` learned.

    Attributes:
        config: The learned leader's parameters (the final mean of the search, rounded).
        history: One dict per generation: ``generation``, ``mean_score`` (over the population),
            ``elite_score``, ``best_score``, ``mean_candidate_score`` (the current mean's, when included),
            ``mean`` and ``std``.
        initial_score: Mean score of the first generation's population (the starting point).
        final_score: Mean score of the learned parameters over ``final_episodes`` episodes.
        final_eval: :func:`evaluate_leader`'s dict for the learned parameters.
        goal: The goal corner trained toward.
        seed: The root seed.
    """

    config: FeedbackLeaderConfig
    history: list[dict[str, Any]]
    initial_score: float
    final_score: float
    final_eval: dict[str, Any]
    goal: Cell
    seed: int
    names: list[str] = field(default_factory=list)

    def leader(self) -> FeedbackLeader:
        """The learned :class:`FeedbackLeader`."""
        return FeedbackLeader(self.config)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "config": self.config.model_dump(mode="json"),
            "history": self.history,
            "initial_score": self.initial_score,
            "final_score": self.final_score,
            "final_eval": self.final_eval,
            "goal": list(self.goal),
            "seed": self.seed,
            "names": list(self.names),
        }


def _leader_sim(
    sim: SimSpec | CrossingConfig | Mapping[str, Any], goal: Cell | None, crossed_region: Zone | None
) -> tuple[CrossingConfig, Cell, Zone]:
    """The env config, goal corner and crossed region of a leader sim."""
    if isinstance(sim, SimSpec):
        config = sim.config
        goal = goal if goal is not None else (sim.goal_zone[0] if sim.goal_zone is not None else sim.goal)
    elif isinstance(sim, CrossingConfig):
        config = sim
    elif isinstance(sim, Mapping):
        config = build(CrossingConfig, dict(sim))
    else:
        raise ConfigError(
            f"a leader sim must be a SimSpec, a CrossingConfig or a mapping, got {type(sim).__name__}"
        )
    if goal is None:
        raise ConfigError("the leader sim has no goal: pass goal=(x, y) or a SimSpec with a goal")
    leader_map = LeaderMap.from_config(config)
    corner = leader_map.fit_corner(leader_map.check_cell(goal, "goal"), ZONE_SIZE)
    region = crossed_region if crossed_region is not None else (corner, ZONE_SIZE)
    return config, corner, region


def _vector_to_config(
    vector: np.ndarray, names: Sequence[str], fixed: Mapping[str, Any], goal: Cell
) -> FeedbackLeaderConfig:
    values: dict[str, Any] = {"goal": goal, **fixed}
    for name, value in zip(names, vector, strict=True):
        values[name] = int(round(float(value))) if name in _INTEGER_PARAMS else float(value)
    return build(FeedbackLeaderConfig, values)


def train_feedback_leader(
    sim: SimSpec | CrossingConfig | Mapping[str, Any],
    follower: FollowerSource,
    config: CEMConfig | Mapping[str, Any] | None = None,
    *,
    goal: Cell | None = None,
    crossed_region: Zone | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
) -> CEMResult:
    """Learn a :class:`FeedbackLeader` in a leader sim with the followers frozen, by the cross-entropy method.

    Args:
        sim: The leader sim: a :class:`SimSpec` (its config and goal) or a game config.
        follower: The frozen followers: an actor or a factory ``factory(num_envs, seed)`` (preferred: a fresh,
            seeded actor per generation makes the result independent of anything run before).
        config: The search (:class:`CEMConfig`).
        goal: The goal corner (default: the sim's goal zone).
        crossed_region: Where eating counts as crossing (default: the goal zone).
        callback: Called with each generation's history entry.

    Returns:
        The :class:`CEMResult`; the same inputs and seed give the same result.
    """
    if config is None:
        config = CEMConfig()
    elif isinstance(config, Mapping):
        config = build(CEMConfig, dict(config))
    env_config, corner, region = _leader_sim(sim, goal, crossed_region)
    steps = config.steps or env_config.episode_length
    names = list(config.bounds)
    low = np.array([config.bounds[n][0] for n in names], dtype=np.float64)
    high = np.array([config.bounds[n][1] for n in names], dtype=np.float64)
    span = np.maximum(high - low, 1e-12)
    mean = np.array(
        [config.initial.get(n, (lo + hi) / 2) for n, lo, hi in zip(names, low, high, strict=True)],
        dtype=np.float64,
    )
    std = config.init_std * span
    rng = numpy_rng(config.seed, "cem", "sampling")
    num_elite = max(1, int(math.ceil(config.elite_fraction * config.population)))
    repeats = config.episodes_per_candidate
    history: list[dict[str, Any]] = []
    initial_score = math.nan
    for generation in range(config.generations):
        samples = np.clip(mean + std * rng.standard_normal((config.population, len(names))), low, high)
        if config.include_mean:
            samples[0] = mean
        members = [_vector_to_config(v, names, config.fixed, corner) for v in samples]
        leader = FeedbackLeader.population(members)
        rollout = rollout_leader(
            leader,
            follower,
            env_config,
            config.population * repeats,
            steps,
            region,
            seed=derive_seed(config.seed, "cem", "generation", generation),
        )
        scores = config.score.per_env(rollout).reshape(config.population, repeats).mean(axis=1)
        order = np.argsort(-scores, kind="stable")
        elite = samples[order[:num_elite]]
        if generation == 0:
            # The starting point: the population drawn around the initial mean (the mean itself excluded).
            initial_score = float(
                scores[1:].mean() if config.include_mean and config.population > 1 else scores.mean()
            )
        entry = {
            "generation": generation,
            "mean_score": float(scores.mean()),
            "elite_score": float(scores[order[:num_elite]].mean()),
            "best_score": float(scores[order[0]]),
            "mean_candidate_score": float(scores[0]) if config.include_mean else None,
            "mean": dict(zip(names, mean.round(4).tolist(), strict=True)),
            "std": dict(zip(names, std.round(4).tolist(), strict=True)),
        }
        history.append(entry)
        if callback is not None:
            callback(entry)
        a = config.smoothing
        mean = a * elite.mean(axis=0) + (1 - a) * mean
        std = np.maximum(a * elite.std(axis=0) + (1 - a) * std, config.min_std * span)
    learned = _vector_to_config(mean, names, config.fixed, corner)
    final_eval = evaluate_leader(
        FeedbackLeader(learned),
        follower,
        env_config,
        config.final_episodes,
        steps,
        region,
        seed=derive_seed(config.seed, "cem", "final"),
        score=config.score,
    )
    return CEMResult(
        config=learned,
        history=history,
        initial_score=initial_score,
        final_score=float(final_eval["score_mean"]),
        final_eval=final_eval,
        goal=corner,
        seed=config.seed,
        names=names,
    )


# ---------------------------------------------------------------------- REINFORCE training


class DroneTrainConfig(StrictModel):
    """REINFORCE for the :class:`DroneLeader` in a leader sim.

    Each iteration plays ``num_envs`` episodes in one batch; each episode's return is its :class:`LeaderScore`
    plus ``progress_reward`` times the goal progress made while at least ``progress_fraction`` of the team was
    with the zone (dense shaping: move toward the goal, but only with the team). The advantage is the return
    minus the batch mean, over the batch std; the loss is the summed -log pi(a) * advantage minus an entropy
    bonus.
    """

    iterations: int = Field(30, ge=1, le=100_000)
    num_envs: int = Field(16, ge=2, le=4096)
    steps: int | None = Field(None, ge=1, description="steps per episode (default: the sim's)")
    lr: float = Field(1e-2, gt=0.0)
    entropy_coef: float = Field(0.01, ge=0.0)
    progress_reward: float = Field(0.1, ge=0.0, description="per cell of goal progress made with the team")
    progress_fraction: float = Field(0.5, ge=0.0, le=1.0)
    hidden: int = Field(32, ge=1, le=1024)
    decision_every: int = Field(5, ge=1)
    temperature: float = Field(1.0, gt=0.0)
    final_episodes: int = Field(8, ge=1)
    score: LeaderScore = Field(default_factory=LeaderScore)
    seed: int = 0


@dataclass
class DroneTrainResult:
    """What :func:`train_drone_leader` learned: the leader's config (with weights) and the score history."""

    config: DroneLeaderConfig
    history: list[dict[str, Any]]
    final_eval: dict[str, Any]

    def leader(self, greedy: bool = False) -> DroneLeader:
        """The trained :class:`DroneLeader` (sampling, or greedy)."""
        return DroneLeader(self.config, greedy=greedy)


def train_drone_leader(
    sim: SimSpec | CrossingConfig | Mapping[str, Any],
    follower: FollowerSource,
    config: DroneTrainConfig | Mapping[str, Any] | None = None,
    *,
    goal: Cell | None = None,
    crossed_region: Zone | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
) -> DroneTrainResult:
    """Train a :class:`DroneLeader` with REINFORCE in a leader sim with the followers frozen.

    Args:
        sim: The leader sim (:class:`SimSpec` or game config).
        follower: The frozen followers (actor or ``factory(num_envs, seed)``).
        config: :class:`DroneTrainConfig`.
        goal: Goal corner (default: the sim's goal zone).
        crossed_region: Where eating counts as crossing (default: the goal zone).
        callback: Called with each iteration's history entry.
    """
    if config is None:
        config = DroneTrainConfig()
    elif isinstance(config, Mapping):
        config = build(DroneTrainConfig, dict(config))
    env_config, corner, region = _leader_sim(sim, goal, crossed_region)
    steps = config.steps or env_config.episode_length
    leader = DroneLeader(
        goal=corner,
        hidden=config.hidden,
        decision_every=config.decision_every,
        temperature=config.temperature,
        init_seed=derive_seed(config.seed, "drone", "init"),
    )
    optimizer = torch.optim.Adam(leader.net.parameters(), lr=config.lr)
    history: list[dict[str, Any]] = []
    E = config.num_envs
    for iteration in range(config.iterations):
        leader.record = []
        rollout = rollout_leader(
            leader,
            follower,
            env_config,
            E,
            steps,
            region,
            seed=derive_seed(config.seed, "drone", "iteration", iteration),
        )
        returns = torch.tensor(config.score.per_env(rollout), dtype=torch.float32)
        records, leader.record = leader.record, None
        features = torch.stack([f for f, _ in records])  # (T, E, 3)
        actions = torch.stack([a for _, a in records])  # (T, E)
        if config.progress_reward > 0:
            returns = returns + config.progress_reward * _progress_with_team(
                features, config.progress_fraction, leader
            )
        advantage = (returns - returns.mean()) / (returns.std() + 1e-8)
        logits = leader.net(features) / config.temperature
        log_probs = torch.log_softmax(logits, dim=-1)
        chosen = log_probs.gather(-1, actions[..., None])[..., 0]  # (T, E)
        entropy = -(log_probs.exp() * log_probs).sum(-1).mean()
        loss = -(chosen.sum(0) * advantage).mean() - config.entropy_coef * entropy
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        entry = {
            "iteration": iteration,
            "score_mean": float(config.score.per_env(rollout).mean()),
            "crossed_mean": float(rollout.crossed.mean()),
            "entropy": float(entropy.detach()),
        }
        history.append(entry)
        if callback is not None:
            callback(entry)
    weights = {k: v.tolist() for k, v in leader.net.state_dict().items()}
    trained = build(DroneLeaderConfig, {**leader.config.model_dump(), "weights": weights})
    final_eval = evaluate_leader(
        DroneLeader(trained),
        follower,
        env_config,
        config.final_episodes,
        steps,
        region,
        seed=derive_seed(config.seed, "drone", "final"),
        score=config.score,
    )
    return DroneTrainResult(config=trained, history=history, final_eval=final_eval)


def _progress_with_team(features: torch.Tensor, fraction: float, leader: DroneLeader) -> torch.Tensor:
    """Per env: cells of goal distance closed by decisions taken while enough of the team was with it."""
    assert leader.leader_map is not None
    scale = torch.tensor([leader.leader_map.width, leader.leader_map.height], dtype=torch.float32)
    distance = (features[..., :2] * scale).abs().sum(-1)  # (T, E) Manhattan cells to the goal
    progress = distance[:-1] - distance[1:]
    with_team = features[:-1, :, 2] >= fraction
    return (progress * with_team).sum(0)


__all__ = [
    "CEMConfig",
    "CEMResult",
    "DRONE_ACTION_NAMES",
    "DroneLeader",
    "DroneLeaderConfig",
    "DroneNet",
    "DroneTrainConfig",
    "DroneTrainResult",
    "FeedbackLeader",
    "FeedbackLeaderConfig",
    "FollowerFactory",
    "FollowerSource",
    "LEADER_CLASSES",
    "LEARNED_BOUNDS",
    "LeaderBase",
    "LeaderConfig",
    "LeaderMap",
    "LeaderRollout",
    "LeaderScore",
    "NoLeader",
    "PATH_SHAPES",
    "PathShape",
    "Route",
    "TrajectoryLeader",
    "TrajectoryLeaderConfig",
    "evaluate_leader",
    "follower_for",
    "followers_with_zone",
    "line_cells",
    "plan_path",
    "plan_route",
    "rollout_leader",
    "shape_via",
    "train_drone_leader",
    "train_feedback_leader",
    "waypoints_every",
]
