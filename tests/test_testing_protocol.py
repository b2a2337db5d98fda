"""ctma.testing asks what the documented protocols say, of any game: a minimal game written here and
examples/second_game.py pass every check, the Crossing still does, and each check fails, naming the problem, on
a sim, culture or role broken on purpose."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

import numpy as np
import pytest
from pydantic import Field
from support.registry_tables import PLUGIN_NAMESPACES, copy_registry_tables
from support.tiny_game import Step

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.cultures import Culture, CultureParams, register_culture
from ctma.games.crossing.engine import FOOD, WALL
from ctma.roles import Follower, Scout, Strategist, register_role
from ctma.roles.base import PolicyChoice
from ctma.roles.leaders import LeaderBase
from ctma.roles.world import Problem, SimSpec, WorldModel, define_problem, perceived_map
from ctma.sims.protocol import Zone, register_game_config
from ctma.sims.zones import ZoneScheduleConfig
from ctma.testing import (
    ConformanceError,
    check_culture,
    check_events,
    check_game_config,
    check_role,
    check_sim,
)

# ------------------------------------------------------------------------------------- a minimal game: Dots

TINY_MAP = "\n".join(["..#.....", "........", "...#....", ".....OO.", "........", "O......#"]) + "\n"
"""8 x 6: walls at (2, 0), (3, 2) and (7, 5); dots at (5, 3), (6, 3) and (0, 5)."""
MOVES = np.array([(0, 0), (0, -1), (1, 0), (0, 1), (-1, 0)], dtype=np.int64)
"""Action k moves by MOVES[k]: 0 stay, 1 north, 2 east, 3 south, 4 west (5 actions: not the Crossing's 8)."""
DOT, BLOCK = 1, 2
"""Observation bits: a dot, a wall (or beyond the edge)."""
SIM_ID = "test-dots-vec-v0"


@dataclass(frozen=True)
class DotsMap:
    """The map, arrays ``[x, y]`` (a :class:`~ctma.sims.protocol.MapLike`)."""

    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray

    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height


@lru_cache(maxsize=8)
def parse(text: str) -> DotsMap:
    chars = np.array([list(row) for row in text.strip("\n").splitlines()]).T
    return DotsMap(chars.shape[0], chars.shape[1], chars == "#", chars == "O")


class DotsConfig(StrictModel):
    """Dots: two agents walk a small walled grid and pick up dots (the GameConfig of ``test-dots-vec-v0``)."""

    vec_sim_id: ClassVar[str] = SIM_ID
    num_teams: ClassVar[int] = 1
    observation_layers: ClassVar[int] = 2
    view_width: ClassVar[int] = 3
    view_depth: ClassVar[int] = 3
    num_actions: ClassVar[int] = 5

    map: str = TINY_MAP
    num_agents: int = 2
    spawn_points: list[tuple[int, int]] = Field(default_factory=lambda: [(0, 0), (4, 5)])
    episode_length: int = Field(12, ge=1)

    @property
    def grid(self) -> DotsMap:
        return parse(self.map)

    @property
    def team_of(self) -> list[int]:
        return [0] * self.num_agents

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(int(x), int(y)) for x, y in self.spawn_points]


@dataclass
class DotsEvents:
    """The game's own events: ``bumped`` (walked into a wall) is no other game's."""

    ate: np.ndarray
    position: np.ndarray
    bumped: np.ndarray
    in_target_zone: np.ndarray

    FIELDS: ClassVar[tuple[str, ...]] = ("ate", "position", "bumped", "in_target_zone")


class DotsVecEnv:
    """The batched Dots (a :class:`~ctma.sims.protocol.VecSim`); each method is a hook a broken variant
    overrides."""

    def __init__(self, num_envs: int, config: DotsConfig) -> None:
        self.config = config
        self.num_envs, self.num_agents, self.num_teams = int(num_envs), config.num_agents, 1
        grid = config.grid
        self.width, self.height = grid.width, grid.height
        self._dots = np.argwhere(grid.apples)
        self._zones = np.zeros((self.num_envs, 4), dtype=np.int64)
        self.reset()

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        self.positions = np.broadcast_to(np.array(self.config.spawns), (self.num_envs, self.num_agents, 2)).copy()
        self._timers = np.zeros((self.num_envs, len(self._dots)), dtype=np.int64)
        self.frame = 0
        return self.observe(packed)

    def step(self, actions: np.ndarray, packed: bool = False) -> Step:
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, self.num_agents) or actions.min() < 0 or actions.max() > 4:
            raise ValueError(f"actions must be ints 0..4 of shape {(self.num_envs, self.num_agents)}")
        target = self.positions + MOVES[actions]
        x, y = target[..., 0], target[..., 1]
        off = (x < 0) | (x >= self.width) | (y < 0) | (y >= self.height)
        target = np.where(off[..., None], self.positions, target)
        bumped = off | self.config.grid.walls[target[..., 0], target[..., 1]]
        self.positions = np.where(bumped[..., None], self.positions, target)
        self._timers = np.maximum(self._timers - 1, 0)
        on = (self.positions[:, :, None, :] == self._dots[None, None]).all(-1) & (self._timers == 0)[:, None, :]
        self._timers[on.any(axis=1)] = 3
        ate = on.any(axis=2)
        x0, y0, w, h = (self._zones[:, k, None] for k in range(4))
        px, py = self.positions[..., 0], self.positions[..., 1]
        in_zone = (w > 0) & (px >= x0) & (px < x0 + w) & (py >= y0) & (py < y0 + h)
        self.frame += 1
        events = DotsEvents(ate, self.positions.copy(), bumped, in_zone)
        return Step(self.observe(packed), ate.astype(np.float32), events, self.frame >= self.config.episode_length)

    def set_target_zone(self, zone: Zone | None, team: int = 0, envs: Any = None) -> None:
        row = np.zeros(4, dtype=np.int64) if zone is None else np.array([*zone[0], *zone[1]], dtype=np.int64)
        self._zones[slice(None) if envs is None else envs] = row

    def target_zone(self, env_index: int = 0, team: int = 0) -> Zone | None:
        x, y, w, h = (int(v) for v in self._zones[env_index])
        return None if w == 0 else ((x, y), (w, h))

    def observe(self, packed: bool) -> np.ndarray:
        grid = np.where(self.config.grid.walls, BLOCK, 0).astype(np.uint8)[None].repeat(self.num_envs, axis=0)
        e, d = np.nonzero(self._timers == 0)
        grid[e, self._dots[d, 0], self._dots[d, 1]] |= DOT
        padded = np.pad(grid, ((0, 0), (1, 1), (1, 1)), constant_values=BLOCK)
        xs = self.positions[..., 0, None] + np.arange(3)
        ys = self.positions[..., 1, None] + np.arange(3)
        obs = padded[np.arange(self.num_envs)[:, None, None, None], xs[:, :, :, None], ys[:, :, None, :]]
        if packed:
            return obs
        return ((obs[:, :, None] >> np.arange(2, dtype=np.uint8)[None, None, :, None, None]) & 1).astype(np.uint8)


class Careful(Culture):
    """Dots' culture: a penalty for every bump into a wall (its own event field) and a bonus in the zone."""

    name = "test_careful"

    class Config(CultureParams):
        bump_penalty: float = -0.5
        target_reward: float = 1.0

    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        return self.config.bump_penalty * events.bumped + self.config.target_reward * events.in_target_zone


class SurveyorConfig(StrictModel):
    """Nothing to set."""


class Surveyor(Scout):
    """Walks agent 0 along rows 1 and 4 (its 3 x 3 view covers the map), recording what it sees."""

    Config = SurveyorConfig
    ROUTE: ClassVar[list[int]] = [3] + [2] * 7 + [3] * 3 + [4] * 7

    def explore(self, game: Any, seed: int | None = None, *, observer: Any = None) -> WorldModel:
        if not isinstance(game, DotsConfig):
            raise ConfigError(f"the surveyor explores Dots, got {type(game).__name__}")
        sim = DotsVecEnv(1, game)
        obs = sim.reset(packed=True)
        world = WorldModel(game.spawns, source=self.id)
        span = np.arange(-1, 2)
        for frame, move in enumerate([*self.ROUTE, None]):
            x, y = (int(v) for v in sim.positions[0, 0])
            cells = np.stack(np.meshgrid(x + span, y + span, indexing="ij"), axis=-1).reshape(-1, 2)
            seen = obs[0, 0].reshape(-1)
            world.record(
                cells, (np.where(seen & BLOCK, WALL, 0) | np.where(seen & DOT, FOOD, 0)).astype(np.uint8), frame
            )
            world.visit(x, y)
            if move is None:
                break
            actions = np.zeros((1, game.num_agents), dtype=np.int64)
            actions[0, 0] = move
            obs = sim.step(actions, packed=True).observations
        return world

    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        problem = problem or define_problem(world_model)
        width, height = world_model.extent()
        game = DotsConfig(map=perceived_map(world_model, width, height))
        return [
            SimSpec(
                kind="follower_static",
                name="dots_static",
                config=game,
                episode_length=game.episode_length,
                zones=ZoneScheduleConfig(kind="static", zone=problem.goal_zone),
                goal=problem.goal,
                goal_zone=problem.goal_zone,
            ),
            SimSpec(
                kind="leader",
                name="dots_leader",
                config=game,
                episode_length=game.episode_length,
                goal=problem.goal,
                goal_zone=problem.goal_zone,
            ),
        ]


class WandererConfig(StrictModel):
    """Where a trained wanderer's run is (the pipeline builds one with ``run_dir``)."""

    run_dir: str | None = None


class Wanderer(Follower):
    """Acts at random among the actions of the game it trained in; its run directory says how many."""

    Config = WandererConfig
    config: WandererConfig

    def __init__(self, config: Any = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.actions = 0
        if self.config.run_dir is not None:
            self.load(self.config.run_dir)

    def train(self, sims: Any, *, seed: int = 0, run_dir: Any = None, resume: bool = False, **options: Any) -> Any:
        self.actions = int(sims[0].config.num_actions)
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        (Path(run_dir) / "run.json").write_text(json.dumps({"actions": self.actions}))
        return {"trained": True}

    def load(self, run_dir: Any) -> Wanderer:
        self.actions = json.loads((Path(run_dir) / "run.json").read_text())["actions"]
        return self

    def actor(self, *, seed: int = 0, **options: Any) -> Callable[[np.ndarray], np.ndarray]:
        rng = np.random.default_rng(seed)
        return lambda obs: rng.integers(0, self.actions, np.shape(obs)[:2])


@pytest.fixture
def tables(monkeypatch: pytest.MonkeyPatch) -> None:
    """Copies of the registry's tables: whatever a test registers vanishes after it."""
    copy_registry_tables(monkeypatch, PLUGIN_NAMESPACES)


@pytest.fixture
def dots(tables: None) -> DotsConfig:
    """The Dots game registered with its culture, scout and follower; its config."""
    registry.register("sim", SIM_ID, DotsVecEnv, description="Dots (a test game)")
    register_game_config(DotsConfig, description="Dots")
    register_culture("test_careful", Careful)
    register_role("scout", "test-surveyor")(Surveyor)
    register_role("follower", "test-wanderer")(Wanderer)
    return DotsConfig()


def test_a_minimal_game_passes_every_check(dots: DotsConfig) -> None:
    check_game_config(dots)
    check_sim(SIM_ID)  # its config builds from its defaults
    check_sim(SIM_ID, game=DotsConfig(episode_length=30), num_envs=3)
    check_culture("test_careful", game=dots, params={"bump_penalty": -2.0})  # fed Dots' steps: its own fields
    check_role("scout", "test-surveyor", game=dots)
    for kind, role_id in [
        ("follower", "test-wanderer"),
        ("leader", "none"),
        ("leader", "test-rally"),
        ("strategist", "fixed"),
    ]:
        if role_id == "test-rally":
            register_role("leader", "test-rally")(StepLeader)
        check_role(kind, role_id, game=dots, scout="test-surveyor")


class StepLeader(LeaderBase):
    """Puts a 2 x 2 zone on the goal's corner (a leader written on the public hooks for small maps)."""

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        assert self.leader_map is not None  # prepare() read the game's map
        x, y = self.goal_corner()
        width, height = self.leader_map.width, self.leader_map.height
        x, y = min(x, width - 2), min(y, height - 2)
        return np.tile(np.array([x, y, 2, 2], dtype=np.int64), (self.num_envs, 1))


def test_the_culture_check_feeds_the_game_under_tests_events(dots: DotsConfig) -> None:
    """Each culture reads its own game's fields: Dots has no `fired`, the Crossing no `bumped`."""
    check_culture("pacifist")  # on the Crossing, its game
    with pytest.raises(
        ConformanceError,
        match=r"culture 'test_careful' on CrossingConfig's steps, step 0 .*raised "
        r"AttributeError: .*'bumped'",
    ):
        check_culture("test_careful")  # the default game is the Crossing
    with pytest.raises(
        ConformanceError,
        match=r"culture 'pacifist' on DotsConfig's steps, step 0 .*raised "
        r"AttributeError: .*'fired'",
    ):
        check_culture("pacifist", game=dots)


# ------------------------------------------------------------------------------------------- examples' games


def test_the_second_game_passes_every_check(gathering: ModuleType) -> None:
    game = gathering.load_pipeline_config().game
    check_sim(gathering.SIM_ID, game=game)
    with pytest.raises(
        ValueError,
        match=r"GatheringConfig\(\) does not build from its defaults \(map: Field "
        r"required\); pass game=GatheringConfig",
    ):
        check_sim(gathering.SIM_ID)
    for culture_id in ("gathering_follower", "pacifist"):  # pacifist: the pipeline's baseline trains with it
        check_culture(culture_id, game=game)
    check_role("scout", "walker", game=game)
    for kind, role_id in [
        ("follower", "gathering-reinforce"),
        ("leader", "rally"),
        ("leader", "none"),
        ("leader", "goal-straight"),
        ("strategist", "simulate"),
    ]:
        check_role(kind, role_id, game=game, scout="walker")


def test_the_crossing_still_passes(tables: None) -> None:
    check_sim("crossing-vec-v0")
    check_culture("pacifist_follower")
    check_role("leader", "goal-straight")
    check_role("strategist", "fixed")


# ------------------------------------------------------------------------------------- broken sims are caught


def broken_sim(name: str, **hooks: Callable[..., Any]) -> str:
    """Register a Dots whose methods ``hooks`` replace (each a deliberate violation); its sim id."""
    sim_id = f"test-broken-{name}-v0"

    class Config(DotsConfig):
        vec_sim_id: ClassVar[str] = sim_id

    broken = type(f"Broken{name.title()}", (DotsVecEnv,), dict(hooks))
    registry.register("sim", sim_id, broken, description=f"Dots, broken: {name}")
    register_game_config(Config)
    return sim_id


def _events_without_ate(self: DotsVecEnv, actions: np.ndarray, packed: bool = False) -> Any:
    step = DotsVecEnv.step(self, actions, packed)

    @dataclass
    class NoAte:
        position: np.ndarray
        bumped: np.ndarray

    step.events = NoAte(step.events.position, step.events.bumped)  # type: ignore[assignment]
    return step


def _edit_step(edit: Callable[[Step, DotsVecEnv], None]) -> Callable[..., Step]:
    def step(self: DotsVecEnv, actions: np.ndarray, packed: bool = False) -> Step:
        result = DotsVecEnv.step(self, actions, packed)
        edit(result, self)
        return result

    return step


def _set(attribute: str, value: Callable[[Step, DotsVecEnv], Any]) -> Callable[[Step, DotsVecEnv], None]:
    return lambda step, sim: setattr(step, attribute, value(step, sim))


def _set_event(field: str, value: Callable[[Step], Any]) -> Callable[[Step, DotsVecEnv], None]:
    return lambda step, sim: setattr(step.events, field, value(step))


def _zone_everywhere(self: DotsVecEnv, zone: Any, team: int = 0, envs: Any = None) -> None:
    DotsVecEnv.set_target_zone(self, zone, team)  # ignores `envs`


def _zone_never_cleared(self: DotsVecEnv, zone: Any, team: int = 0, envs: Any = None) -> None:
    if zone is not None:
        DotsVecEnv.set_target_zone(self, zone, team, envs)


def _three_agents(self: DotsVecEnv, num_envs: int, config: DotsConfig) -> None:
    DotsVecEnv.__init__(self, num_envs, config)
    self.num_agents = 3


BROKEN_SIMS: dict[str, tuple[dict[str, Callable[..., Any]], str]] = {
    "no-ate": (
        {"step": _events_without_ate},
        r"events \(NoAte\) declare no ate: every game reports ate and "
        r"position \(see SimEvents\); declared: position, bumped",
    ),
    "own-field-per-env": (
        {"step": _edit_step(_set_event("bumped", lambda s: s.events.bumped.any(axis=1)))},
        r"events.bumped must be a per-agent array of shape \(2, 2\) \+ \(...\), got bool \(2,\)",
    ),
    "ate-counts": (
        {"step": _edit_step(_set_event("ate", lambda s: s.events.ate.astype(np.int64)))},
        "events.ate must be bool, got int64",
    ),
    "position-off-map": (
        {"step": _edit_step(_set_event("position", lambda s: s.events.position + 8))},
        r"events.position holds \(8, 8\), off the 8x6 map \(out of play is \(-1, -1\)\)",
    ),
    "int-rewards": (
        {"step": _edit_step(_set("rewards", lambda s, sim: s.rewards.astype(np.int64)))},
        r"rewards must be a float array of shape \(2, 2\), got int64 \(2, 2\)",
    ),
    "team-rewards": (
        {"step": _edit_step(_set("rewards", lambda s, sim: s.rewards.sum(axis=1)))},
        r"rewards must be a float array of shape \(2, 2\), got float32 \(2,\)",
    ),
    "never-truncated": (
        {"step": _edit_step(_set("truncated", lambda s, sim: False))},
        "step 11 after reset: truncated is False with episode_length 12: it must turn true",
    ),
    "truncated-early": (
        {"step": _edit_step(_set("truncated", lambda s, sim: sim.frame >= 5))},
        "step 4 after reset: truncated is True with episode_length 12",
    ),
    "truncated-int": (
        {"step": _edit_step(_set("truncated", lambda s, sim: int(s.truncated)))},
        "truncated is a int, not a bool",
    ),
    "random": (
        {"step": _edit_step(_set("rewards", lambda s, sim: s.rewards + np.random.default_rng().random()))},
        "step 0 after reset: the same seed and actions gave other rewards",
    ),  # an unseeded stream
    "zone-everywhere": (
        {"set_target_zone": _zone_everywhere},
        r"set_target_zone\(\(\(0, 0\), \(2, 2\)\), team=0, envs=\[1\]\) must set env 1's zone only",
    ),
    "zone-sticks": (
        {"set_target_zone": _zone_never_cleared},
        r"set_target_zone\(None, envs=1\) did not clear env 1's zone",
    ),
    "packed-bits": (
        {"observe": lambda self, packed: DotsVecEnv.observe(self, packed) ^ (1 if not packed else 0)},
        r"bit k is not layer k",
    ),
    "view": (
        {"observe": lambda self, packed: DotsVecEnv.observe(self, packed)[..., :2]},
        r"observations of shape \(2, 2, 2, 3, 2\); the game declares 2 layers of a 3x3 view",
    ),
    "crashes": (
        {"step": _edit_step(lambda s, sim: 1 / 0 if sim.frame == 7 else None)},
        r"step 6 after reset \(step\(actions, packed=True\)\) raised ZeroDivisionError",
    ),
    "no-zone-getter": ({"target_zone": None}, r"built a BrokenNo-Zone-Getter without target_zone\(\) \(see VecSim\)"),
    "agents": ({"__init__": _three_agents}, "num_agents is 3, its game's is 2"),
}


@pytest.mark.parametrize("name", sorted(BROKEN_SIMS))
def test_the_sim_check_catches_a_broken_sim(tables: None, name: str) -> None:
    hooks, message = BROKEN_SIMS[name]
    sim_id = broken_sim(name, **hooks)
    with pytest.raises(ConformanceError, match=rf"sim {sim_id!r}: .*{message}|sim {sim_id!r} {message}"):
        check_sim(sim_id)


class BadTeams(DotsConfig):
    vec_sim_id: ClassVar[str] = SIM_ID

    @property
    def team_of(self) -> list[int]:
        return [0]


class OneAction(DotsConfig):
    vec_sim_id: ClassVar[str] = SIM_ID
    num_actions: ClassVar[int] = 1


class BadLength(DotsConfig):
    vec_sim_id: ClassVar[str] = SIM_ID
    episode_length: int = 0


@pytest.mark.parametrize(
    ("game", "message"),
    [
        (BadTeams(), r"team_of must give each of the 2 agents a team in 0..0, got \[0\]"),
        (DotsConfig(spawn_points=[(0, 0), (8, 0)]), r"spawn cells \[\(8, 0\)\] are off the 8x6 map"),
        (BadLength.model_construct(), "episode_length must be an int >= 1, got 0"),
        (OneAction(), r"OneAction declares num_actions = 1: it must be an integer >= 2"),
    ],
)
def test_the_game_config_check_catches_a_broken_config(dots: DotsConfig, game: DotsConfig, message: str) -> None:
    with pytest.raises(ConformanceError, match=rf"game config {type(game).__name__}: {message}"):
        check_game_config(game)


def test_a_config_of_an_unregistered_sim_fails(tables: None) -> None:
    with pytest.raises(
        ConformanceError, match="game config DotsConfig names the sim 'test-dots-vec-v0', which is not registered"
    ):
        check_game_config(DotsConfig())


def test_check_sim_refuses_bad_arguments(dots: DotsConfig) -> None:
    with pytest.raises(ValueError, match="check_sim needs num_envs >= 2, got 1"):
        check_sim(SIM_ID, num_envs=1)
    with pytest.raises(
        ValueError,
        match=r"check_sim\('crossing-vec-v0'\) was given a game config of sim "
        r"'test-dots-vec-v0'",
    ):
        check_sim("crossing-vec-v0", game=dots)


def test_check_events_reads_one_envs_events() -> None:
    events = DotsEvents(np.zeros(2, bool), np.array([[0, 0], [-1, -1]]), np.zeros(2, bool), np.zeros(2, bool))
    check_events(events, (2,), (8, 6))
    events.position = np.array([[0, 0], [-1, 3]])
    with pytest.raises(ConformanceError, match=r"events: events.position holds \(-1, 3\), off the 8x6 map"):
        check_events(events, (2,), (8, 6))


# ---------------------------------------------------------------------------------- broken cultures are caught


def _plain(function: Callable[[Any, np.ndarray], Any]) -> Callable[..., Any]:
    """A culture factory that is not a Culture subclass: nothing casts or checks its result."""
    return lambda: function


class _Remembers(Careful):
    def __init__(self, config: Any = None, **params: Any) -> None:
        super().__init__(config, **params)
        self.calls = 0

    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.full(env_rewards.shape, float(self.calls))


class _TooMany(Careful):
    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        return np.zeros(env_rewards.shape[-1] + 1)


def _scribbles(events: Any, rewards: np.ndarray) -> np.ndarray:
    events.bumped[...] = True
    return np.zeros(rewards.shape, np.float32)


def _pays_itself(events: Any, rewards: np.ndarray) -> np.ndarray:
    rewards += 1
    return np.zeros(rewards.shape, np.float32)


def _envs_leak(events: Any, rewards: np.ndarray) -> np.ndarray:
    bumped = np.asarray(events.bumped, np.float32)
    return bumped + bumped.reshape(-1, bumped.shape[-1]).sum(axis=0)


BROKEN_CULTURES: dict[str, tuple[Callable[..., Any], str]] = {
    "float64": (_plain(lambda events, rewards: np.zeros(rewards.shape)), "it returned dtype float64, expected float32"),
    "list": (_plain(lambda events, rewards: [0.0] * rewards.shape[-1]), "it returned a list, not a numpy array"),
    "team-sum": (
        _plain(lambda events, rewards: np.zeros(rewards.shape[:-1], np.float32)),
        r"it returned shape \(5,\), expected \(5, 2\)",
    ),
    "too-many": (
        _TooMany,
        r"raised ValueError: culture 'test_careful' returned shape \(3,\), expected the env "
        r"rewards' shape \(5, 2\)",
    ),
    "remembers": (_Remembers, "it gave two results for the same step"),
    "scribbles": (_plain(_scribbles), "it changed events.bumped"),
    "pays-itself": (_plain(_pays_itself), "it changed the env rewards it was given"),
    "envs-leak": (_plain(_envs_leak), r"env \d alone gives another result than its row of the batch"),
}


@pytest.mark.parametrize("name", sorted(BROKEN_CULTURES))
def test_the_culture_check_catches_a_broken_culture(dots: DotsConfig, name: str) -> None:
    entry, message = BROKEN_CULTURES[name]
    register_culture(f"test_{name}", entry, description=name)
    with pytest.raises(ConformanceError, match=rf"culture 'test_{name}' on DotsConfig's steps, step \d+.*{message}"):
        check_culture(f"test_{name}", game=dots)


def test_check_culture_refuses_teams_of_another_game(dots: DotsConfig) -> None:
    with pytest.raises(ValueError, match="teams has 4 entries; the game DotsConfig has 2 agents"):
        check_culture("test_careful", game=dots, teams=(0, 1, 0, 1))


# ------------------------------------------------------------------------------------- broken roles are caught


def _register(kind: str, role_id: str, base: type, **methods: Any) -> None:
    register_role(kind, role_id)(type(role_id.title().replace("-", ""), (base,), {"__doc__": role_id, **methods}))


def _rows(leader: Any, row: tuple[int, int, int, int]) -> np.ndarray:
    return np.tile(np.array(row, dtype=np.int64), (leader.num_envs, 1))


def _jumpy(self: Any, frame: int, events: Any) -> np.ndarray:
    return _rows(self, (0, 0, 2, 2) if frame < 5 else (7, 5, 2, 2))


def _random_zone(self: Any, frame: int, events: Any) -> np.ndarray:
    return _rows(self, (int(np.random.default_rng().integers(0, 6)), 0, 2, 2))  # unseeded


class _Fixed(Strategist):
    """A strategist of one pair."""

    def perceive(self, world_model: WorldModel) -> Problem:
        return define_problem(world_model)

    def choose(self, problem: Problem) -> PolicyChoice:
        return PolicyChoice("none", "test-wanderer")


BROKEN_ROLES: dict[str, tuple[str, type, dict[str, Any], str]] = {
    "leader-off-map": (
        "leader",
        LeaderBase,
        {"plan_zones": _jumpy},
        r"at frame 5: zone \(\(7, 5\), \(2, 2\)\) is outside the 8x6 map",
    ),
    "leader-random": ("leader", LeaderBase, {"plan_zones": _random_zone}, "gave other zones for the same seed"),
    "leader-rows": (
        "leader",
        LeaderBase,
        {"plan_zones": lambda self, frame, events: np.zeros((1, 3), np.int64)},
        r"zone\(0, ...\) raised ValueError: .*plan_zones\(\) returned shape \(1, 3\), expected \(1, 4\)",
    ),
    "strategist-goal": (
        "strategist",
        _Fixed,
        {"perceive": lambda self, world: Problem(goal=(9, 0))},
        r"perceived the goal \(9, 0\), off the 8x6 map",
    ),
    "strategist-type": (
        "strategist",
        _Fixed,
        {"choose": lambda self, problem: ("none", "test-wanderer")},
        "choose\\(\\) returned a tuple",
    ),
    "strategist-fickle": (
        "strategist",
        _Fixed,
        {"choose": lambda self, problem: PolicyChoice(str(np.random.default_rng().random()), "x")},
        "chose another pair for the same problem",
    ),
    "follower-actions": (
        "follower",
        Wanderer,
        {"actor": lambda self, **options: lambda obs: np.full(obs.shape[:2], 7)},
        r"after train\(\): actions outside 0..4",
    ),
    "follower-no-run": (
        "follower",
        Wanderer,
        {"train": lambda self, sims, **options: {"trained": True}},
        "train\\(\\) wrote no run directory",
    ),
    "scout-no-leader-sim": (
        "scout",
        Surveyor,
        {"build_sims": lambda self, world, problem=None: Surveyor.build_sims(self, world, problem)[:1]},
        r"built no leader sim \(kinds built: follower_static\)",
    ),
}


@pytest.mark.parametrize("name", sorted(BROKEN_ROLES))
def test_the_role_check_catches_a_broken_role(dots: DotsConfig, name: str) -> None:
    kind, base, methods, message = BROKEN_ROLES[name]
    role_id = f"test-{name}"
    _register(kind, role_id, base, **methods)
    with pytest.raises(ConformanceError, match=rf"^{kind} {role_id!r}.*{message}"):
        check_role(kind, role_id, game=dots, **({} if kind == "scout" else {"scout": "test-surveyor"}))


def test_check_role_wants_the_scout_of_another_game(dots: DotsConfig) -> None:
    with pytest.raises(ValueError, match=r"game= is for scouts .*not for a leader on its own: .*scout=ID"):
        check_role("leader", "none", game=dots)
    with pytest.raises(ValueError, match="scout= names the scout that explores the game for the other kinds"):
        check_role("scout", "test-surveyor", scout="test-surveyor")
    with pytest.raises(ConfigError, match="the surveyor explores Dots, got CrossingConfig"):
        check_role("leader", "none", game=None, scout="test-surveyor")  # the default game is not Dots
