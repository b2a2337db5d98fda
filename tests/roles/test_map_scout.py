"""The game-free scout ``map-reader`` (:mod:`ctma.roles.map_scout`): it reads a grid game's map into a world
model and builds the follower and leader sims as copies of the game, on a game defined here and on PettingZoo
SISL's pursuit (examples/pursuit).

The test game, *Field*, is a 12x8 map given as text: a wall column at x = 6 (rows 0..5), food on the 3x3 block
x 8..10, y 2..4 and one apple at (1, 7); its two agents spawn at (1, 1) and (3, 1).
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from pydantic import Field

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles.capabilities import check_pairing, role_requirements
from ctma.roles.map_scout import MapReaderScout
from ctma.roles.world import Cell, define_problem
from ctma.sims.protocol import register_game_config

ROOT = Path(__file__).resolve().parents[2]
FIELD = [
    "......#.....",
    "......#.....",
    "......#.OOO.",
    "......#.OOO.",
    "......#.OOO.",
    "......#.....",
    "............",
    ".O..........",
]
SPAWNS = [(1, 1), (3, 1)]


@dataclass(frozen=True)
class FieldMap:
    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray


class FieldConfig(StrictModel):
    """Field: a map given as text rows (``#`` wall, ``O`` food); ``speed`` stands for a rule a sim may change."""

    vec_sim_id: ClassVar[str] = "test-field-v0"
    num_teams: ClassVar[int] = 1

    rows: list[str] = Field(default_factory=lambda: list(FIELD))
    speed: int = Field(1, ge=1)
    rules: dict[str, int] = Field(default_factory=lambda: {"regrow": 0, "vision": 3})
    episode_length: int = Field(50, ge=1)

    @property
    def grid(self) -> FieldMap:
        cells = np.array([list(row) for row in self.rows]).T  # [x, y]
        return FieldMap(cells.shape[0], cells.shape[1], cells == "#", cells == "O")

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return list(SPAWNS)

    @property
    def num_agents(self) -> int:
        return len(SPAWNS)


class MaplessConfig(StrictModel):
    """A game that offers no map."""

    vec_sim_id: ClassVar[str] = "test-mapless-v0"
    episode_length: int = 10


@pytest.fixture(autouse=True)
def _field(monkeypatch: pytest.MonkeyPatch) -> None:
    """The test games, registered for each test only."""
    registry.namespaces()
    for namespace in ("sim", "game", "scout", "strategist"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    register_game_config(FieldConfig, description="test field")


def scout(**params: Any) -> MapReaderScout:
    made = registry.make("scout", "map-reader", **params)
    assert isinstance(made, MapReaderScout)
    return made


def test_the_world_model_holds_the_map_cell_for_cell_and_the_spawns() -> None:
    game, seen = FieldConfig(), []
    world = scout().explore(game, seed=0, observer=seen.append)
    assert world.extent() == (12, 8) and world.spawn == SPAWNS and world.source == "map-reader"
    expected = {"#": Cell.WALL, "O": Cell.APPLE, ".": Cell.FLOOR}
    for y, row in enumerate(FIELD):
        for x, char in enumerate(row):
            assert world.state_at(x, y) == expected[char], (x, y)
    assert sorted(world.apples()) == sorted([(x, y) for x in (8, 9, 10) for y in (2, 3, 4)] + [(1, 7)])
    assert len(world.walls()) == 6
    assert len(seen) == 1 and len(seen[0].cells) == 12 * 8
    assert (seen[0].bits == 2).sum() == 6 and (seen[0].bits == 1).sum() == 10 and (seen[0].bits == 0).sum() == 80


def test_the_sims_are_copies_of_the_game_with_zones_to_the_richest_food() -> None:
    reader = scout(follower_length=40, leader_length=60, step_cells=2, game={"speed": 3, "rules": {"vision": 5}})
    world = reader.explore(FieldConfig(), seed=0)
    problem = define_problem(world)
    (gx, gy), (gw, gh) = problem.goal_zone
    assert gx <= 8 and gy <= 2 and gx + gw >= 11 and gy + gh >= 5  # the zone holds all 9 cells of the block
    sims = reader.build_sims(world, problem)
    assert [(s.kind, s.name, s.episode_length) for s in sims] == [
        ("follower_static", "goal_static", 40),
        ("follower_trajectory", "to_goal", 40),
        ("leader", "leader", 60),
    ]
    for sim in sims:
        assert isinstance(sim.config, FieldConfig) and sim.config.rows == FIELD
        assert sim.config.episode_length == sim.episode_length
        assert sim.config.speed == 3 and sim.config.rules == {"regrow": 0, "vision": 5}  # merged one level deep
        assert sim.goal == problem.goal and sim.goal_zone == problem.goal_zone
    static, moving, leader = (s.zones for s in sims)
    assert static.kind == "static" and static.zone == problem.goal_zone and leader.kind == "none"
    assert moving.kind == "trajectory" and moving.rule == "exact" and tuple(moving.size) == (gw, gh)
    waypoints = moving.waypoints
    assert waypoints[0] == (0, 0)  # a 5x5 zone centred on the spawns' centre (2, 1), moved onto the map
    assert waypoints[-1] == (gx, gy) and len(set(waypoints)) == len(waypoints)
    steps = [max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(waypoints, waypoints[1:], strict=False)]
    assert all(1 <= step <= 2 for step in steps)  # a waypoint at most every step_cells cells
    assert moving.durations[-1] == 40 and sum(moving.durations[:-1]) <= 20  # at the goal by half the episode


def test_it_needs_a_map_and_refuses_what_it_cannot_build_in_one_line() -> None:
    reader = scout()
    assert role_requirements(reader) == {"grid": ""}
    with pytest.raises(
        ConfigError, match=r"needs .grid. \(a discrete grid map\), which game .test-mapless-v0. does not"
    ):
        check_pairing("scout", "scout", "map-reader", "map-reader", reader, MaplessConfig(), registry.make)
    with pytest.raises(ConfigError, match="'test-mapless-v0' has none"):
        reader.explore(MaplessConfig())
    with pytest.raises(ConfigError, match=r"call explore\(\) first"):
        scout().build_sims(scout().explore(FieldConfig()))
    starved = FieldConfig(rows=[row.replace("O", ".") for row in FIELD])
    with pytest.raises(ConfigError, match="no food on the map"):
        reader.build_sims(reader.explore(starved))
    with pytest.raises(ConfigError, match=r"speed: Input should be greater than or equal to 1") as error:
        slow = scout(game={"speed": 0})
        slow.build_sims(slow.explore(FieldConfig()))
    assert "\n" not in str(error.value)
    with pytest.raises(ConfigError, match=r"game may not set \['episode_length'\]"):
        scout(game={"episode_length": 5})


def test_the_scouts_of_pursuit_read_its_obstacle_and_evaders(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pettingzoo.sisl")
    for namespace in ("culture", "follower", "leader"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    spec = importlib.util.spec_from_file_location("pursuit_plugin", ROOT / "examples" / "pursuit" / "pursuit.py")
    assert spec is not None and spec.loader is not None
    pursuit = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "pursuit_plugin", pursuit)
    spec.loader.exec_module(pursuit)
    from ctma.sims.protocol import make_vec_sim

    game = pursuit.PursuitConfig(env_kwargs={"n_evaders": 12}, episode_length=30)
    reader = scout(follower_length=20, leader_length=25, game={"env_kwargs": {"max_cycles": 100}})
    world = reader.explore(game, seed=0)
    raw = game.grid
    assert len(world.walls()) == int(raw.walls.sum()) == 63  # pursuit's centre obstacle
    assert sorted(world.apples()) == sorted(map(tuple, np.argwhere(raw.apples & ~raw.walls).tolist()))
    assert world.spawn == game.spawns and world.extent() == (16, 16)
    sims = reader.build_sims(world)
    assert [s.config.env_kwargs for s in sims] == [{"n_evaders": 12, "max_cycles": 100}] * 3
    leader = next(s for s in sims if s.kind == "leader")
    assert type(leader.config) is pursuit.PursuitConfig and leader.config.episode_length == 25
    sim = make_vec_sim(leader.config, 2)
    sim.reset(seed=0)
    step = sim.step(np.zeros((2, 8), dtype=np.int64))
    assert step.observations.shape == (2, 8, 4, 7, 7)
