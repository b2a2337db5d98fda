"""A second game, not a Crossing map: *Gathering*, run end to end by the same CTMA pipeline.

Gathering has its own rules, observations and events, and meets the library only through the sim protocol
(:mod:`ctma.sims.protocol`):

* **Rules.** Agents move one cell north, east, south or west (actions 0..3; 4..7 stay) on a walled grid; no
  orientation, no laser, no rivers. A gem is *heavy*: it is collected at a step when at least ``quorum``
  agents stand within one cell of it (its 3x3 neighbourhood), and every one of them gets +1. A collected gem
  comes back ``regrowth`` steps later. A lone agent can never gather, so a team must arrive together, which
  is what a leader's target zone is for.
* **Observations.** A north-up ``view`` x ``view`` window centred on the agent, packed as bits per cell:
  gems, agents, walls (also beyond the map's edge), the team's target zone.
* **Events.** ``ate`` (took part in collecting a gem), ``helpers`` (how many agents that gem had),
  ``position``, ``in_target_zone``, and ``fired`` (always false: nobody can fire here; the paper's
  pacifist culture, which the pipeline's temperature baseline trains with, reads it as such).

This file registers the game (``"gathering-vec-v0"`` and its config, which declares its success metric), its
follower culture, and the roles written for it by subclassing the library's: a scout that walks the map
(``"walker"``), a follower that trains with the game's culture (``"gathering-reinforce"``) and a leader that
waits for a quorum before moving on (``"rally"``). The strategist is the built-in ``"simulate"``: it plays
every (leader, follower) pair in the sims the walker built and picks the one that gathers most.
``examples/second_game.yaml`` selects them by id; the pipeline is the built-in one::

    python examples/second_game.py --tiny                 # every step at a smoke-test budget
    ctma --plugin examples/second_game.py run examples/second_game.yaml
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, ValidationInfo, field_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel, build, coerce, config_dir, load_config
from ctma.cultures import Culture, CultureConfig, CultureParams, register_culture
from ctma.eval.leader import followers_with_zone
from ctma.games.crossing.engine import FOOD, WALL
from ctma.roles import Scout, register_role
from ctma.roles.followers import ReinforceFollower, ReinforceFollowerConfig
from ctma.roles.leaders import LeaderBase, LeaderConfig
from ctma.roles.world import Cell as Known
from ctma.roles.world import Problem, SimSpec, WorldModel, define_problem, open_field, perceived_map
from ctma.sims.paths import KnownMap, breadth_first, plan_path
from ctma.sims.protocol import SuccessMetric, Zone, make_vec_sim, register_game_config
from ctma.sims.zones import ZoneScheduleConfig

HERE = Path(__file__).resolve().parent
MAP_PATH = HERE / "maps" / "gathering.txt"
CONFIG_PATH = HERE / "second_game.yaml"
SIM_ID = "gathering-vec-v0"

GEM, AGENT, BLOCK, ZONE_BIT = 1, 2, 4, 8
"""The observation bits of a cell: a gem, an agent, a wall (or beyond the edge), the team's target zone."""
MOVES = np.array([(0, -1), (1, 0), (0, 1), (-1, 0), (0, 0), (0, 0), (0, 0), (0, 0)], dtype=np.int64)
"""Action k moves by MOVES[k]: 0 north, 1 east, 2 south, 3 west, 4..7 stay."""


# ------------------------------------------------------------------------------------------ 1. the game


@dataclass(frozen=True)
class GatheringMap:
    """A parsed map, arrays indexed ``[x, y]``."""

    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray  # the gem cells (the name the roles read food under)

    def inside(self, x: int, y: int) -> bool:
        """Whether (x, y) lies on the map."""
        return 0 <= x < self.width and 0 <= y < self.height


@lru_cache(maxsize=32)
def parse_map(text: str) -> GatheringMap:
    """The map of a text (``#`` wall, ``G`` or ``O`` gem, ``.`` floor); raises ``ValueError`` for ragged rows
    or unknown characters."""
    rows = [line for line in text.strip("\n").splitlines() if line.strip()]
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError("a gathering map needs at least one row, all rows of one length")
    unknown = set("".join(rows)) - set("#GO.")
    if unknown:
        raise ValueError(f"unknown map characters {sorted(unknown)}; allowed: '#' wall, 'G' or 'O' gem, '.' floor")
    chars = np.array([list(r) for r in rows]).T  # [x, y]
    return GatheringMap(len(rows[0]), len(rows), chars == "#", (chars == "G") | (chars == "O"))


class GatheringConfig(StrictModel):
    """One Gathering game (the :class:`~ctma.sims.protocol.GameConfig` of ``"gathering-vec-v0"``)."""

    vec_sim_id: ClassVar[str] = SIM_ID

    map: str = Field(..., description="the map text ('#' wall, 'G' gem, '.' floor), or a file beside the YAML")
    num_agents: int = Field(4, ge=1, le=32)
    spawn_points: list[tuple[int, int]] | None = Field(None, description="default: agent i at (i, 0)")
    view: int = Field(9, ge=5, le=31, description="side of the square view window (odd)")
    quorum: int = Field(2, ge=1, description="agents within one cell that a gem needs to be collected")
    regrowth: int = Field(10, ge=1, description="steps until a collected gem is back")
    episode_length: int = Field(200, ge=1, le=100_000)
    target_zones: list[Zone | None] | None = Field(None, description="initial target zone (one team)")

    @field_validator("map", mode="before")
    @classmethod
    def _map_file_beside_config(cls, value: Any, info: ValidationInfo) -> Any:
        # In a config file a map path is relative to the file; the text is kept, so the config holds the game.
        folder = config_dir(info)
        if folder is not None and isinstance(value, str) and "\n" not in value and (folder / value).is_file():
            return (folder / value).read_text(encoding="utf-8")
        return value

    @field_validator("map")
    @classmethod
    def _parses(cls, text: str) -> str:
        parse_map(text)
        return text

    @field_validator("view")
    @classmethod
    def _odd(cls, view: int) -> int:
        if view % 2 == 0:
            raise ValueError(f"view must be odd (the agent sits in the middle), got {view}")
        return view

    @property
    def grid(self) -> GatheringMap:
        """The parsed map."""
        return parse_map(self.map)

    @property
    def spawns(self) -> list[tuple[int, int]]:
        """Each agent's spawn cell."""
        spawns = self.spawn_points or [(i, 0) for i in range(self.num_agents)]
        if len(spawns) != self.num_agents:
            raise ConfigError(f"spawn_points has {len(spawns)} cells for {self.num_agents} agents")
        return [(int(x), int(y)) for x, y in spawns]

    num_teams: ClassVar[int] = 1
    observation_layers: ClassVar[int] = 7
    """The unpacked observation's layers (bits 4..6 stay 0): the learners size their networks by it."""
    num_actions: ClassVar[int] = 8
    """Actions 0..3 move, 4..7 stay."""

    @property
    def team_of(self) -> list[int]:
        """Every agent is on team 0."""
        return [0] * self.num_agents

    @property
    def view_width(self) -> int:
        """The view window's width (the learners size their networks by it)."""
        return self.view

    @property
    def view_depth(self) -> int:
        """The view window's height."""
        return self.view

    def success_metric(self) -> SuccessMetric:
        """Gathering's success: the agents that took part in collecting a gem in the episode (latched: each
        counts once, a count of the team)."""
        return SuccessMetric("gathered", "agents gathered", True, lambda events: events.ate)


@dataclass
class GatheringEvents:
    """Per-agent events of one step, arrays (E, N) (``position`` (E, N, 2))."""

    ate: np.ndarray
    helpers: np.ndarray
    position: np.ndarray
    in_target_zone: np.ndarray
    fired: np.ndarray

    FIELDS: ClassVar[tuple[str, ...]] = ("ate", "helpers", "position", "in_target_zone", "fired")


@dataclass
class GatheringStep:
    """What a step returns (a :class:`~ctma.sims.protocol.SimStep`)."""

    observations: np.ndarray
    rewards: np.ndarray
    events: GatheringEvents
    truncated: bool


class GatheringVecEnv:
    """The batched Gathering: ``num_envs`` envs of ``config.num_agents`` agents (a
    :class:`~ctma.sims.protocol.VecSim`)."""

    num_teams = 1

    def __init__(self, num_envs: int, config: GatheringConfig) -> None:
        self.config = config
        self.num_envs = int(num_envs)
        self.num_agents = config.num_agents
        grid = config.grid
        self.width, self.height = grid.width, grid.height
        self._walls = grid.walls
        self._gems = np.argwhere(grid.apples)  # (G, 2)
        spawns = np.array(config.spawns, dtype=np.int64)
        if not all(grid.inside(x, y) and not grid.walls[x, y] for x, y in spawns):
            raise ConfigError(f"every spawn cell must be a floor cell of the map, got {spawns.tolist()}")
        self._spawns = spawns
        self._zones = np.zeros((self.num_envs, 4), dtype=np.int64)
        for zone in (config.target_zones or [])[:1]:
            if zone is not None:
                self.set_target_zone(zone)
        self.reset()

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        """Every agent back on its spawn cell, every gem available; the game has no randomness."""
        del seed
        self.positions = np.broadcast_to(self._spawns, (self.num_envs, self.num_agents, 2)).copy()
        self._timers = np.zeros((self.num_envs, len(self._gems)), dtype=np.int64)
        self.frame = 0
        return self._observe(packed)

    def step(self, actions: np.ndarray, packed: bool = False) -> GatheringStep:
        """Move, then collect the gems that have a quorum around them."""
        actions = np.asarray(actions, dtype=np.int64)
        if actions.shape != (self.num_envs, self.num_agents) or actions.min() < 0 or actions.max() > 7:
            raise ValueError(f"actions must be ints 0..7 of shape {(self.num_envs, self.num_agents)}")
        target = self.positions + MOVES[actions]
        target[..., 0] = np.clip(target[..., 0], 0, self.width - 1)
        target[..., 1] = np.clip(target[..., 1], 0, self.height - 1)
        blocked = self._walls[target[..., 0], target[..., 1]]
        self.positions = np.where(blocked[..., None], self.positions, target)
        self._timers = np.maximum(self._timers - 1, 0)
        offset = np.abs(self.positions[:, :, None, :] - self._gems[None, None])  # (E, N, G, 2)
        near = offset.max(axis=-1) <= 1
        collected = (self._timers == 0) & (near.sum(axis=1) >= self.config.quorum)  # (E, G)
        share = near & collected[:, None, :]
        self._timers[collected] = self.config.regrowth
        rewards = share.sum(axis=2).astype(np.float32)
        helpers = np.where(share, near.sum(axis=1)[:, None, :], 0).max(axis=2)
        self.frame += 1
        x0, y0, w, h = (self._zones[:, k, None] for k in range(4))
        px, py = self.positions[..., 0], self.positions[..., 1]
        in_zone = (w > 0) & (px >= x0) & (px < x0 + w) & (py >= y0) & (py < y0 + h)
        events = GatheringEvents(
            ate=rewards > 0,
            helpers=helpers,
            position=self.positions.copy(),
            in_target_zone=in_zone,
            fired=np.zeros_like(in_zone),
        )
        return GatheringStep(self._observe(packed), rewards, events, self.frame >= self.config.episode_length)

    def set_target_zone(self, zone: Zone | None, team: int = 0, envs: Any = None) -> None:
        """Set (or clear) the team's zone in some envs (``None``: all)."""
        if team != 0:
            raise ValueError(f"gathering has one team (0), got team {team}")
        row = np.zeros(4, dtype=np.int64)
        if zone is not None:
            (x, y), (w, h) = zone
            if w < 1 or h < 1 or x < 0 or y < 0 or x + w > self.width or y + h > self.height:
                raise ValueError(f"target zone {zone} does not lie on the {self.width}x{self.height} map")
            row[:] = (x, y, w, h)
        self._zones[slice(None) if envs is None else envs] = row

    def target_zone(self, env_index: int = 0, team: int = 0) -> Zone | None:
        """The zone set in env ``env_index``."""
        x, y, w, h = (int(v) for v in self._zones[env_index])
        return None if w == 0 else ((x, y), (w, h))

    def cells(self, env_index: int = 0) -> np.ndarray:
        """Uint8 ``[x, y]`` bits of every cell of one env (what a view window crops)."""
        return self._grid()[env_index]

    def _grid(self) -> np.ndarray:
        grid = np.where(self._walls, BLOCK, 0).astype(np.uint8)[None].repeat(self.num_envs, axis=0)
        available = self._timers == 0
        e, g = np.nonzero(available)
        grid[e, self._gems[g, 0], self._gems[g, 1]] |= GEM
        e, n = np.indices((self.num_envs, self.num_agents)).reshape(2, -1)
        grid[e, self.positions[e, n, 0], self.positions[e, n, 1]] |= AGENT
        xs, ys = np.arange(self.width), np.arange(self.height)
        for env in range(self.num_envs):
            x, y, w, h = self._zones[env]
            if w:
                inside = ((xs >= x) & (xs < x + w))[:, None] & ((ys >= y) & (ys < y + h))[None, :]
                grid[env][inside] |= ZONE_BIT
        return grid

    def _observe(self, packed: bool) -> np.ndarray:
        r = self.config.view // 2
        padded = np.pad(self._grid(), ((0, 0), (r, r), (r, r)), constant_values=BLOCK)
        span = np.arange(self.config.view)
        xs = self.positions[..., 0, None] + span  # (E, N, V): padded column of each window column
        ys = self.positions[..., 1, None] + span
        e = np.arange(self.num_envs)[:, None, None, None]
        obs = padded[e, xs[:, :, :, None], ys[:, :, None, :]]  # (E, N, V, V)
        if packed:
            return obs
        return ((obs[:, :, None] >> np.arange(7, dtype=np.uint8)[None, None, :, None, None]) & 1).astype(np.uint8)


registry.register("sim", SIM_ID, GatheringVecEnv, description="Gathering: heavy gems need a quorum (batched)")
register_game_config(GatheringConfig, description="Gathering (examples/second_game.py)")


# ---------------------------------------------------------------------------------------- 2. the culture


class GatheringFollowerCulture(Culture):
    """The follower culture of Gathering: ``target_reward`` per step inside the target zone (its parameters are
    the fields of :class:`GatheringFollowerCulture.Config`)."""

    name = "gathering_follower"

    class Config(CultureParams):
        target_reward: float = Field(1.0, description="reward per step in the target zone")

    config: Config

    def reward(self, events: GatheringEvents, env_rewards: np.ndarray) -> np.ndarray:
        return self.config.target_reward * np.asarray(events.in_target_zone, dtype=np.float32)


register_culture("gathering_follower", GatheringFollowerCulture)


# ------------------------------------------------------------------------------------------- 3. the roles


class WalkerScoutConfig(StrictModel):
    """The walker's budget and the sims it builds."""

    steps: int = Field(400, ge=1, description="exploration steps")
    follower_length: int = Field(120, ge=10, description="steps of a follower sim episode")
    leader_length: int = Field(200, ge=10, description="steps of a leader sim episode")
    step_cells: int = Field(4, ge=1, description="follower trajectory: cells between waypoints")


@register_role("scout", "walker")
class WalkerScout(Scout):
    """Walks agent 0 to the nearest cell next to the unknown, again and again, seeing its view window.

    It perceives only through agent 0's observations (bits: gem, wall) and its own position. Beyond the map's
    edge reads as wall, so it never walks off the map; the world model's extent is the walkable area it found.
    """

    Config = WalkerScoutConfig

    def explore(self, game: Any, seed: int | None = None, *, observer: Any = None) -> WorldModel:
        """Explore ``game`` (a :class:`GatheringConfig` or its fields) for ``steps`` steps."""
        config = coerce(GatheringConfig, game, what="the walker scout's game")
        sim = make_vec_sim(config, 1)
        obs = sim.reset(packed=True)
        world = WorldModel(config.spawns, source=self.id)
        r = config.view // 2
        span = np.arange(-r, r + 1)
        for frame in range(self.config.steps + 1):
            x, y = (int(v) for v in sim.positions[0, 0])
            cells = np.stack(np.meshgrid(x + span, y + span, indexing="ij"), axis=-1).reshape(-1, 2)
            seen = obs[0, 0].reshape(-1)
            bits = np.where(seen & BLOCK, WALL, 0) | np.where(seen & GEM, FOOD, 0)
            world.record(cells, bits.astype(np.uint8), frame)
            world.visit(x, y)
            if observer is not None:
                observer((frame, (x, y)))
            if frame == self.config.steps:
                break
            move = self._next_move(world, (x, y))
            if move is None:
                break  # everything reachable has been seen
            actions = np.full((1, config.num_agents), 4)
            actions[0, 0] = move
            obs = sim.step(actions, packed=True).observations
        return world

    @staticmethod
    def _next_move(world: WorldModel, here: tuple[int, int]) -> int | None:
        """The first move on a shortest known-floor path to a cell with an unknown neighbour."""

        def state(cell: tuple[int, int]) -> Known:
            return world.state_at(*cell)

        def frontier(cell: tuple[int, int]) -> bool:
            x, y = cell
            return any(state(n) == Known.UNKNOWN for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)))

        search = breadth_first([here], lambda c: state(c) in (Known.FLOOR, Known.APPLE), frontier)
        if search.goal is None or search.goal == here:
            return None
        step = search.path_to(search.goal)[1]
        delta = (step[0] - here[0], step[1] - here[1])
        return [tuple(m) for m in MOVES[:4]].index(delta)

    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        """Two follower sims on an open field of the perceived size (a static zone at the goal, a zone moving
        from the spawn to it) and the leader sim on the perceived map."""
        problem = problem or define_problem(world_model)
        if problem.goal_zone is None:
            raise ConfigError("the walker saw no gems: there is no goal to build sims for")
        width, height = world_model.extent()
        spawns = world_model.spawn
        goal = problem.goal_zone[0]
        start = (min(max(spawns[0][0], 0), width - 5), min(max(spawns[0][1], 0), height - 5))
        field_map = open_field(width, height, world_model.apples())

        def game(text: str, length: int) -> GatheringConfig:
            return GatheringConfig(map=text, num_agents=len(spawns), spawn_points=spawns, episode_length=length)

        path = plan_path(start, goal, KnownMap.open_field(width, height), (5, 5))
        waypoints = list(dict.fromkeys(path[:: self.config.step_cells] + [goal]))
        hold = max(1, self.config.follower_length // (2 * len(waypoints)))
        durations = [hold] * (len(waypoints) - 1) + [self.config.follower_length]
        f_len, l_len = self.config.follower_length, self.config.leader_length
        return [
            SimSpec(kind="follower_static", name="field_static", config=game(field_map, f_len),
                    zones=ZoneScheduleConfig(kind="static", zone=problem.goal_zone), episode_length=f_len,
                    goal=problem.goal, goal_zone=problem.goal_zone, description="open field, zone on the goal"),
            SimSpec(kind="follower_trajectory", name="field_trajectory", config=game(field_map, f_len),
                    zones=ZoneScheduleConfig(kind="trajectory", waypoints=waypoints, durations=durations,
                                             rule="exact", name="to-goal"),
                    episode_length=f_len, goal=problem.goal, goal_zone=problem.goal_zone,
                    description="open field, zone from the spawn to the goal"),
            SimSpec(kind="leader", name="leader", config=game(perceived_map(world_model, width, height), l_len),
                    episode_length=l_len, goal=problem.goal, goal_zone=problem.goal_zone,
                    description="the perceived map"),
        ]


class GatheringFollowerConfig(ReinforceFollowerConfig):
    """The paper's follower training, with Gathering's follower culture and both follower sims."""

    culture: CultureConfig = Field(
        default_factory=lambda: CultureConfig(id="gathering_follower"), description="the follower culture"
    )


@register_role("follower", "gathering-reinforce")
class GatheringFollower(ReinforceFollower):
    """The built-in REINFORCE follower, trained with Gathering's culture and evaluated without a zone.

    The training runs' default evaluation protocol is the paper's trajectories on the 60x20 Crossing; a
    Gathering map is smaller, so the run evaluates the baseline protocol instead.
    """

    Config = GatheringFollowerConfig

    def train_config(self, sims: Sequence[SimSpec], seed: int = 0, name: str = "followers") -> Any:
        """The built-in follower's training config, evaluated by the baseline protocol in its region."""
        config = super().train_config(sims, seed, name)
        goal_zone = next((s.goal_zone for s in sims if s.goal_zone is not None), None)
        region = goal_zone or config.crossed_region
        evaluation = {"kind": "baseline", "episodes": 2, "steps": 50, "crossed_region": region}
        return build(type(config), {**config.model_dump(), "crossed_region": region, "evaluation": evaluation})


class RallyLeaderConfig(LeaderConfig):
    """Where the rally leader starts and how many followers it waits for."""

    quorum: float = Field(0.5, ge=0.0, le=1.0, description="fraction of the team to wait for at each cell")
    max_wait: int = Field(30, ge=1, description="steps before it moves on anyway")
    near_radius: int = Field(1, ge=0, description="followers this close to the zone count as with it")


@register_role("leader", "rally")
class RallyLeader(LeaderBase):
    """Moves the zone one cell along its path to the goal whenever enough of the team is with it.

    Written on the public leader hooks: :meth:`begin_episodes` plans the path and puts every env's zone on
    the spawn; :meth:`plan_zones` advances each env's zone when a ``quorum`` of the team (or ``max_wait``
    steps) allows. Heavy gems need company, so arriving together is what scores.
    """

    Config = RallyLeaderConfig
    closed_loop = True

    def begin_episodes(self) -> None:
        """Plan the path from the spawn to the goal; every env's zone starts on the spawn."""
        assert self.leader_map is not None
        size = self.zone_size
        start = self.leader_map.spawn_corner(size)
        self.path = np.array(plan_path(start, self.goal_corner(), self.leader_map, size), dtype=np.int64)
        self.index = np.zeros(self.num_envs, dtype=np.int64)
        self.waited = np.zeros(self.num_envs, dtype=np.int64)

    def _rows(self) -> np.ndarray:
        corners = self.path[self.index]
        sizes = np.tile(np.array(self.zone_size, dtype=np.int64), (self.num_envs, 1))
        return np.concatenate([corners, sizes], axis=1)

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """Advance the envs whose zone has a quorum with it (or waited ``max_wait`` steps) by one cell."""
        if events is not None:
            with_zone = followers_with_zone(self._rows(), events, self.config.near_radius)
            team = np.asarray(getattr(events, "position", events)).shape[1]  # events, or positions (E, N, 2)
            self.waited += 1
            move = (with_zone >= self.config.quorum * team) | (self.waited >= self.config.max_wait)
            move &= self.index < len(self.path) - 1
            self.index = np.where(move, self.index + 1, self.index)
            self.waited[move] = 0
        return self._rows()


# ----------------------------------------------------------------------------------------- 4. the pipeline

TINY_OVERRIDES: list[str] = [
    "scout.params.steps=150",
    "followers.0.params.episodes=2",
    "followers.0.params.checkpoint_every=1",
    "strategist.train.episodes=1",
    "strategist.train.steps=30",
    "leader_eval_episodes=1",
    "baseline={episodes: 2, steps: 20, t0: 1.0}",
    "evaluation={episodes: 2, steps: 40, gif: false}",
]
"""``--tiny``: every step at a smoke-test budget."""


def load_pipeline_config(path: Path = CONFIG_PATH, overrides: Sequence[str] = ()) -> Any:
    """The pipeline config of ``path`` with ``key=value`` overrides (``game.map`` is read beside the file).

    Raises:
        ConfigError: For an invalid config.
    """
    from ctma.pipeline import PipelineConfig

    return load_config(PipelineConfig, path, list(overrides))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the pipeline of ``examples/second_game.yaml``; return 0 on success, 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiny", action="store_true", help="every step at a smoke-test budget")
    parser.add_argument("--out", help="the run directory (default: runs/<name>, or runs/<name>_tiny)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)

    import torch

    from ctma.commands.run import run_pipeline

    torch.set_num_threads(1)
    try:
        config = load_pipeline_config(CONFIG_PATH, (TINY_OVERRIDES if args.tiny else []) + args.overrides)
        out = Path(args.out) if args.out else Path("runs") / (config.name + ("_tiny" if args.tiny else ""))
        run_pipeline(config, out, None)
    except (ConfigError, ValueError, KeyError, FileNotFoundError) as error:
        print(f"second_game: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
