"""Built-in scouts: a drone that flies a lawn-mower sweep, and a crawler that walks the game's own agents.

Both perceive the actual game only through a sensor and record it into a
:class:`~ctma.roles.world.WorldModel`:

* :class:`DroneScout` (``"drone"``) flies over the map (it never touches the game) and each step reads the
  square window of cells around itself from the true game state (:func:`read_window`) and nothing else. It
  launches from the team's spawn area and sweeps lanes east and west, moving one cell per step, until the
  border ring is closed and every cell inside it has been seen, or its step budget runs out.
* :class:`CrawlerScout` (``"crawler"``) plays the game with one or more of the team's agents (the others stay
  put) and learns only from their 7-layer observations, decoded back to map cells from each agent's pose
  (:func:`view_cells`). Its policy is greedy coverage: take the single action (a move or a turn) whose next
  view holds the most unknown cells; when none shows anything new, walk the shortest known path to the nearest
  cell from which something unknown can be seen. Walking onto apples eats them, so it also sees them regrow.

The scouts share :func:`build_sim_specs`, which turns a world model into follower and leader sims.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel, build
from ctma.roles.base import GameLike, Scout, register_role
from ctma.roles.world import (
    DEFAULT_WINDOW,
    Cell,
    Problem,
    SimSpec,
    WorldModel,
    define_problem,
    goal_zone,
    open_field,
    perceived_map,
)
from ctma.sims.crossing.config import (
    BACKWARD,
    FORWARD,
    NOOP,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    STEP_RIGHT,
    CrossingConfig,
)
from ctma.sims.crossing.engine import FOOD, RIVER, US, WALL, CrossingVecEnv
from ctma.sims.zones import ZoneScheduleConfig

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


# ------------------------------------------------------------------------------------------------------- sims


class SimBuildConfig(StrictModel):
    """How a scout turns a world model into sims (defaults: the paper's zones and durations).

    Zone positions are offsets from the north-west corner of the team's spawn area, which is map (0, 0) in the
    paper, so the defaults give the paper's static zones (20, 0), (20, 1), (20, 2) and trajectories starting
    at (15, 0), like T5-T8.
    """

    zone_size: tuple[int, int] = Field(DEFAULT_WINDOW, description="(w, h) of every zone")
    static_zones: list[tuple[int, int]] = Field(
        [(20, 0), (20, 1), (20, 2)],
        description="static zone corners, offsets from the spawn area's NW corner",
    )
    static_length: int = Field(300, ge=1, description="episode length of the static follower sims")
    trajectory_start: tuple[int, int] = Field(
        (15, 0), description="first waypoint, offset from the spawn NW corner"
    )
    trajectory_waypoints: list[int] = Field(
        [3, 4], description="waypoint counts of the trajectories to the goal (3 like T8, 4 like T7)"
    )
    waypoint_duration: int = Field(100, ge=1, description="steps per waypoint (the paper's pace)")
    last_stop: int = Field(
        300, ge=1, description="steps from the last switch to the end (paper training: ~300)"
    )
    follower_food: Literal["none", "seen"] = Field(
        "none", description="apples in follower sims: none or those seen"
    )
    leader_length: int = Field(500, ge=1, description="episode length of the leader sim")
    game: dict[str, Any] = Field(
        default_factory=dict, description="other CrossingConfig fields for every sim (e.g. rules, view sizes)"
    )

    @field_validator("trajectory_waypoints")
    @classmethod
    def _positive_counts(cls, counts: list[int]) -> list[int]:
        if any(n < 1 for n in counts):
            raise ValueError(f"waypoint counts must be >= 1, got {counts}")
        return counts

    @field_validator("game")
    @classmethod
    def _no_owned_fields(cls, game: dict[str, Any]) -> dict[str, Any]:
        owned = sorted({"map", "num_agents", "spawn_points", "episode_length", "target_zones"} & set(game))
        if owned:
            raise ValueError(f"game may not set {owned}: the sim builder sets them from the world model")
        return game


def build_sim_specs(
    world_model: WorldModel, problem: Problem | None = None, config: SimBuildConfig | None = None
) -> list[SimSpec]:
    """Sims built only from what a world model holds.

    * ``follower_static`` — an open field of the discovered size (:meth:`WorldModel.extent`) with one static
      zone per :attr:`SimBuildConfig.static_zones`.
    * ``follower_trajectory`` — the same field with a zone moving in a straight line of waypoints from
      :attr:`SimBuildConfig.trajectory_start` to the goal zone, one sim per waypoint count (none without a
      goal).
    * ``leader`` — the perceived map (walls and apples where seen, unknown cells as floor), no zone schedule
      and the problem's goal.

    Every sim spawns the world model's spawn area (one agent per cell, in order).

    Args:
        world_model: What a scout perceived.
        problem: The problem to configure the sims for (default :func:`define_problem` of ``world_model``).
        config: How to build them (default :class:`SimBuildConfig`).

    Returns:
        The sim specs, static ones first, then trajectories, then the leader sim.

    Raises:
        ConfigError: If ``config.game`` holds an invalid CrossingConfig field.
    """
    config = config or SimBuildConfig()
    problem = problem or define_problem(world_model)
    extent = world_model.extent()
    spawn = list(world_model.spawn)
    corner = (min(x for x, _ in spawn), min(y for _, y in spawn))
    field_apples = world_model.apples() if config.follower_food == "seen" else []
    field_map = open_field(
        *extent, apples=[(x, y) for x, y in field_apples if x < extent[0] and y < extent[1]]
    )

    def game(map_text: str, length: int) -> CrossingConfig:
        fields = {
            **config.game,
            "map": map_text,
            "num_agents": len(spawn),
            "spawn_points": spawn,
            "episode_length": length,
        }
        return build(CrossingConfig, fields)

    def zone_at(offset: tuple[int, int]) -> tuple[int, int]:
        return goal_zone((corner[0] + offset[0], corner[1] + offset[1]), extent, config.zone_size)[0]

    specs: list[SimSpec] = []
    zone_size = goal_zone((0, 0), extent, config.zone_size)[1]  # shrunk on a field smaller than a zone
    static_seen: list[tuple[int, int]] = []
    for offset in config.static_zones:
        where = zone_at(offset)
        if where in static_seen:
            continue  # two offsets clamped onto the same zone on a small field
        static_seen.append(where)
        label = f"static_{len(static_seen)}"  # not "s1": that names the paper's preset zone
        specs.append(
            SimSpec(
                kind="follower_static",
                name=f"follower_{label}",
                config=game(field_map, config.static_length),
                zones=ZoneScheduleConfig(
                    kind="static", name=label, zone=(where, zone_size), length=config.static_length
                ),
                episode_length=config.static_length,
                goal=problem.goal,
                goal_zone=problem.goal_zone,
                description=f"open {extent[0]}x{extent[1]} field, static zone at {where}",
            )
        )

    if problem.goal_zone is not None:
        start = zone_at(config.trajectory_start)
        end = goal_zone(problem.goal_zone[0], extent, config.zone_size)[0]
        for count in config.trajectory_waypoints:
            waypoints = _straight_waypoints(start, end, count)
            length = config.waypoint_duration * (count - 1) + config.last_stop
            specs.append(
                SimSpec(
                    kind="follower_trajectory",
                    name=f"follower_trajectory_{count}",
                    config=game(field_map, length),
                    zones=ZoneScheduleConfig(
                        kind="trajectory",
                        name=f"to_goal_{count}",
                        waypoints=waypoints,
                        durations=[config.waypoint_duration] * count,
                        size=zone_size,
                        mode="train",
                        length=length,
                    ),
                    episode_length=length,
                    goal=problem.goal,
                    goal_zone=problem.goal_zone,
                    description=f"open field, {count} waypoints from {start} to the goal zone at {end}",
                )
            )

    specs.append(
        SimSpec(
            kind="leader",
            name="leader",
            config=game(perceived_map(world_model, *extent), config.leader_length),
            zones=ZoneScheduleConfig(kind="none", length=config.leader_length),
            episode_length=config.leader_length,
            goal=problem.goal,
            goal_zone=problem.goal_zone,
            description=f"perceived {extent[0]}x{extent[1]} map: {len(world_model.apples())} apples seen, "
            f"unknown cells as floor",
        )
    )
    return specs


def _straight_waypoints(start: tuple[int, int], end: tuple[int, int], count: int) -> list[tuple[int, int]]:
    """``count`` waypoints evenly spaced from ``start`` to ``end`` (just ``end`` when count is 1)."""
    if count == 1:
        return [end]
    return [
        (
            round(start[0] + (end[0] - start[0]) * k / (count - 1)),
            round(start[1] + (end[1] - start[1]) * k / (count - 1)),
        )
        for k in range(count)
    ]


# ------------------------------------------------------------------------------------------ shared scout base


class CrossingScout(Scout):
    """A scout of the Crossing: shared game handling and :func:`build_sim_specs`."""

    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        """Sims from :func:`build_sim_specs` with this scout's ``sims`` config (the defaults without one)."""
        return build_sim_specs(world_model, problem, getattr(self.config, "sims", None))

    @staticmethod
    def _game_env(game: GameLike) -> CrossingVecEnv:
        """The engine to explore (env 0 of a given one, else a new one-env engine), freshly reset."""
        if isinstance(game, CrossingVecEnv):
            env = game
        elif isinstance(game, CrossingConfig):
            env = CrossingVecEnv(1, config=game)
        elif isinstance(game, Mapping):
            env = CrossingVecEnv(1, config=build(CrossingConfig, dict(game)))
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


# -------------------------------------------------------------------------------------------------- the drone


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


# ------------------------------------------------------------------------------------------------ the crawler


@register_role("scout", "crawler")
class CrawlerScout(CrossingScout):
    """Explores by playing: drives some of the team's agents with a greedy coverage policy.

    The crawlers perceive only their own observations (the game's view box, decoded with their pose) and know
    their own pose (read from the engine as proprioception). Other agents of the game take NOOP. Each step,
    each crawler in turn takes the move or turn whose next view holds the most unknown cells of interest
    (cells on the map side of the border ring: x, y >= -1, and up to the ring once the size is known); cells
    another crawler will see this step do not count twice. With nothing new in reach of one action it walks,
    by the shortest path over known walkable cells, towards the nearest cell from which something unknown can
    be seen; it avoids cells where it sees a teammate. Ties are broken at random from ``seed``. It stops when
    no crawler has anything left to see or the step budget runs out.
    """

    class Config(StrictModel):
        """Parameters of :class:`CrawlerScout`."""

        steps: int = Field(400, ge=0, le=1_000_000, description="steps of the game to play")
        agents: list[int] = Field([0], min_length=1, description="the game agents that crawl (one team)")
        stop_when_complete: bool = Field(
            True,
            description="stop once nothing is left to see; else turn on the spot, watching, until `steps`",
        )
        sims: SimBuildConfig = Field(default_factory=SimBuildConfig)

        @field_validator("agents")
        @classmethod
        def _distinct(cls, agents: list[int]) -> list[int]:
            if len(set(agents)) != len(agents) or min(agents) < 0:
                raise ValueError(f"agents must be distinct indices >= 0, got {agents}")
            return agents

    def explore(
        self, game: GameLike, seed: int | None = None, *, observer: Observer | None = None
    ) -> WorldModel:
        """Crawl the game; see :meth:`Scout.explore`."""
        config = self.config
        env = self._game_env(game)
        agents = list(config.agents)
        if max(agents) >= env.num_agents:
            raise ConfigError(f"crawler agents {agents} out of range 0..{env.num_agents - 1}")
        teams = {env.config.team_of[i] for i in agents}
        if len(teams) != 1:
            raise ConfigError(
                f"crawler agents {agents} belong to several teams {sorted(teams)}; use one team"
            )
        spawn = self._team_spawn(env, teams.pop())
        world = WorldModel(spawn, source=f"scout:{self.id or type(self).__name__}")
        from ctma.seeding import (
            numpy_rng,
        )  # here, not at the top: ctma.seeding imports torch, and the registry
        # imports this module whenever it loads the built-in roles

        rng = numpy_rng(0 if seed is None else seed, "scout", "crawler")
        planner = _CoveragePlanner(env.config.view_width, env.config.view_depth)
        observations = env.reset(packed=True)[0]
        self._perceive(env, world, agents, observations, 0, observer)
        actions = np.full((env.num_envs, env.num_agents), NOOP, dtype=np.int64)
        for _ in range(config.steps):
            poses = self._poses(env, agents)
            chosen = planner.plan(world, poses, self._teammates(agents, poses, observations), rng)
            if all(action is None for action in chosen) and config.stop_when_complete:
                break
            # A crawler with nothing left to see keeps turning on the spot: it watches food regrow around it.
            actions[0, agents] = [ROTATE_RIGHT if action is None else action for action in chosen]
            observations = env.step(actions, packed=True).observations[0]
            self._perceive(env, world, agents, observations, env.frame, observer)
        return world

    @staticmethod
    def _poses(env: CrossingVecEnv, agents: Sequence[int]) -> list[tuple[int, int, int] | None]:
        """Each crawler's (x, y, orientation) from proprioception, or None while it is tagged out."""
        positions, orientations = env.positions[0], env.orientations[0]
        return [
            None
            if positions[i, 0] < 0
            else (int(positions[i, 0]), int(positions[i, 1]), int(orientations[i]))
            for i in agents
        ]

    @staticmethod
    def _teammates(
        agents: Sequence[int], poses: Sequence[tuple[int, int, int] | None], observations: np.ndarray
    ) -> set[tuple[int, int]]:
        """Cells where the crawlers see a teammate now (their observations' US layer), their own excluded."""
        seen: set[tuple[int, int]] = set()
        for agent, pose in zip(agents, poses, strict=True):
            if pose is None:
                continue
            cells = view_cells(pose[0], pose[1], pose[2], *observations[agent].shape)
            mask = (observations[agent] & np.uint8(US)) != 0
            seen.update((int(cx), int(cy)) for cx, cy in cells[mask])
        return seen - {(p[0], p[1]) for p in poses if p is not None}

    def _perceive(
        self,
        env: CrossingVecEnv,
        world: WorldModel,
        agents: Sequence[int],
        observations: np.ndarray,
        frame: int,
        observer: Observer | None,
    ) -> None:
        """Record each crawler's observation, decoded with its pose."""
        for agent, pose in zip(agents, self._poses(env, agents), strict=True):
            if pose is None:
                continue  # a tagged agent's observation is all zeros: nothing was seen
            x, y, orientation = pose
            cells, bits = decode_observation(observations[agent], x, y, orientation)
            world.record(cells, bits, frame)
            world.visit(x, y)
            if observer is not None:
                observer(Perception(frame, cells, bits, (x, y), orientation, agent))


class _CoveragePlanner:
    """Greedy coverage over a world model: information gain of each action, then shortest paths."""

    def __init__(self, view_width: int, view_depth: int) -> None:
        self.view_width = view_width
        self.view_depth = view_depth
        self.rects = view_rects(view_width, view_depth)

    def plan(
        self,
        world: WorldModel,
        poses: Sequence[tuple[int, int, int] | None],
        teammates: set[tuple[int, int]],
        rng: np.random.Generator,
    ) -> list[int | None]:
        """One action per crawler (None: nothing left to see, or tagged out).

        Args:
            world: What is known so far.
            poses: Each crawler's (x, y, orientation), None while tagged out.
            teammates: Cells where the crawlers currently see a teammate (to be walked around).
            rng: Tie-breaking.
        """
        box_x0, box_y0, interest = self._interest(world)
        walkable = world.connected()
        ox, oy = world.origin
        # Earlier crawlers move first (index order), so a later one must avoid where they are going.
        claimed: set[tuple[int, int]] = set()
        actions: list[int | None] = []
        for pose in poses:
            if pose is None:
                actions.append(None)
                continue
            gains = self._gains(interest)
            others = {(p[0], p[1]) for p in poses if p is not None and p != pose}
            blocked = (teammates | others | claimed) - {(pose[0], pose[1])}
            action, next_pose = self._choose(pose, gains, (box_x0, box_y0), walkable, (ox, oy), blocked, rng)
            actions.append(action)
            if next_pose is not None:
                claimed.add((next_pose[0], next_pose[1]))
                # Cells this crawler will see next step are not worth another crawler's step.
                x0, x1, y0, y1 = self._rect(next_pose)
                interest[
                    max(x0 - box_x0, 0) : max(x1 - box_x0 + 1, 0),
                    max(y0 - box_y0, 0) : max(y1 - box_y0 + 1, 0),
                ] = False
        return actions

    def _interest(self, world: WorldModel) -> tuple[int, int, np.ndarray]:
        """(x0, y0, bool [x, y]): unknown cells worth seeing, over a box from the ring's north-west corner."""
        width, height = world.size
        reach = world.connected()
        ox, oy = world.origin
        cells = np.argwhere(reach)
        far_x = int(cells[:, 0].max()) + ox if len(cells) else max(x for x, _ in world.spawn)
        far_y = int(cells[:, 1].max()) + oy if len(cells) else max(y for _, y in world.spawn)
        reach_out = max(self.view_width, self.view_depth)
        x1 = width if width is not None else far_x + reach_out
        y1 = height if height is not None else far_y + reach_out
        box_w, box_h = x1 + 2, y1 + 2  # from -1 to x1, y1 inclusive
        state = world.layer("state", -1, -1, box_w, box_h)
        return -1, -1, state == Cell.UNKNOWN

    def _gains(self, interest: np.ndarray) -> np.ndarray:
        """Int (4, box_w, box_h): interesting cells in the view box of each orientation from each box cell."""
        box_w, box_h = interest.shape
        table = np.zeros((box_w + 1, box_h + 1), dtype=np.int64)
        table[1:, 1:] = interest.cumsum(axis=0).cumsum(axis=1)
        xs = np.arange(box_w)[:, None]
        ys = np.arange(box_h)[None, :]
        gains = np.empty((4, box_w, box_h), dtype=np.int64)
        for o, (dx0, dx1, dy0, dy1) in enumerate(self.rects):
            a0 = np.clip(xs + dx0, 0, box_w)
            a1 = np.clip(xs + dx1 + 1, 0, box_w)
            b0 = np.clip(ys + dy0, 0, box_h)
            b1 = np.clip(ys + dy1 + 1, 0, box_h)
            gains[o] = table[a1, b1] - table[a0, b1] - table[a1, b0] + table[a0, b0]
        return gains

    def _choose(
        self,
        pose: tuple[int, int, int],
        gains: np.ndarray,
        box_origin: tuple[int, int],
        walkable: np.ndarray,
        canvas_origin: tuple[int, int],
        blocked: set[tuple[int, int]],
        rng: np.random.Generator,
    ) -> tuple[int | None, tuple[int, int, int] | None]:
        """The action for one crawler and its pose after the action (None when it has nothing to do)."""
        x, y, o = pose
        bx, by = box_origin
        box_w, box_h = gains.shape[1:]

        def gain(cx: int, cy: int, orientation: int) -> int:
            ix, iy = cx - bx, cy - by
            return int(gains[orientation, ix, iy]) if 0 <= ix < box_w and 0 <= iy < box_h else 0

        def free(cx: int, cy: int) -> bool:
            ix, iy = cx - canvas_origin[0], cy - canvas_origin[1]
            inside = 0 <= ix < walkable.shape[0] and 0 <= iy < walkable.shape[1]
            return inside and bool(walkable[ix, iy]) and (cx, cy) not in blocked

        options: list[tuple[int, int, tuple[int, int, int]]] = [
            (gain(x, y, (o + 1) % 4), ROTATE_RIGHT, (x, y, (o + 1) % 4)),
            (gain(x, y, (o + 3) % 4), ROTATE_LEFT, (x, y, (o + 3) % 4)),
        ]
        for action in (FORWARD, STEP_RIGHT, BACKWARD, STEP_LEFT):
            dx, dy = DIRECTION_STEPS[(action + o) % 4]
            if free(x + dx, y + dy):
                options.append((gain(x + dx, y + dy, o), action, (x + dx, y + dy, o)))
        best = max(value for value, _, _ in options)
        if best > 0:
            ties = [option for option in options if option[0] == best]
            _, action, next_pose = ties[int(rng.integers(len(ties)))]
            return action, next_pose
        return self._walk_to_frontier(pose, gains, box_origin, free, rng)

    def _walk_to_frontier(
        self,
        pose: tuple[int, int, int],
        gains: np.ndarray,
        box_origin: tuple[int, int],
        free: Callable[[int, int], bool],
        rng: np.random.Generator,
    ) -> tuple[int | None, tuple[int, int, int] | None]:
        """First step of the shortest known path to the nearest cell with something unknown in view."""
        x, y, o = pose
        bx, by = box_origin
        best_view = gains.max(axis=0)
        box_w, box_h = best_view.shape
        parents: dict[tuple[int, int], tuple[int, int] | None] = {(x, y): None}
        queue = deque([(x, y)])
        target = None
        while queue:
            cx, cy = queue.popleft()
            ix, iy = cx - bx, cy - by
            if 0 <= ix < box_w and 0 <= iy < box_h and best_view[ix, iy] > 0:
                target = (cx, cy)
                break
            for d in rng.permutation(4):
                dx, dy = DIRECTION_STEPS[d]
                nxt = (cx + dx, cy + dy)
                if nxt not in parents and free(*nxt):
                    parents[nxt] = (cx, cy)
                    queue.append(nxt)
        if target is None:
            return None, None
        if target == (x, y):
            # Something unknown lies behind: turn towards the orientation that sees most.
            facing = int(np.argmax(gains[:, x - bx, y - by]))
            action = ROTATE_RIGHT if (facing - o) % 4 in (1, 2) else ROTATE_LEFT
            return action, (x, y, (o + (1 if action == ROTATE_RIGHT else 3)) % 4)
        step = target
        while parents[step] != (x, y):
            step = parents[step]  # type: ignore[assignment]
        direction = DIRECTION_STEPS.index((step[0] - x, step[1] - y))
        return (direction - o) % 4, (step[0], step[1], o)

    def _rect(self, pose: tuple[int, int, int]) -> tuple[int, int, int, int]:
        """Map rectangle (x0, x1, y0, y1), inclusive, of the view from ``pose``."""
        x, y, o = pose
        dx0, dx1, dy0, dy1 = self.rects[o]
        return x + dx0, x + dx1, y + dy0, y + dy1


__all__ = [
    "DIRECTION_STEPS",
    "TERRAIN_BITS",
    "CrawlerScout",
    "CrossingScout",
    "DroneScout",
    "Perception",
    "SimBuildConfig",
    "build_sim_specs",
    "decode_observation",
    "read_window",
    "view_cells",
    "view_rects",
]
