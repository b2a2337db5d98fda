"""World models: recording, the border ring, persistence; favourability and goals; problems and sim specs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ctma.config import ConfigError
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import FOOD, RIVER, US, WALL
from ctma.roles.world import (
    Cell,
    Problem,
    SimSpec,
    WorldModel,
    define_problem,
    favourability,
    goal,
    goal_zone,
    open_field,
    perceived_map,
)
from ctma.sims.grid import load_map
from ctma.sims.zones import ZoneScheduleConfig

SPAWN = [(i, 0) for i in range(10)]


def record_cells(world: WorldModel, cells: dict[tuple[int, int], int], frame: int) -> None:
    world.record(np.array(list(cells), dtype=np.int64), np.array(list(cells.values()), dtype=np.uint8), frame)


def ring_world(width: int, height: int, void: int = 2) -> WorldModel:
    """A world that has seen a whole width x height floor map, its ring, and ``void`` cells of void beyond."""
    world = WorldModel(SPAWN)
    cells = {}
    for x in range(-1 - void, width + 1 + void):
        for y in range(-1 - void, height + 1 + void):
            ring = -1 <= x <= width and -1 <= y <= height and not (0 <= x < width and 0 <= y < height)
            cells[(x, y)] = WALL if ring else 0
    record_cells(world, cells, 0)
    return world


# -------------------------------------------------------------------------------------------------- recording


def test_a_new_world_knows_nothing() -> None:
    world = WorldModel(SPAWN, source="test")
    assert world.known_cells() == set()
    assert world.state_at(3, 0) is Cell.UNKNOWN
    assert world.state_at(-50, 99) is Cell.UNKNOWN  # far off the canvas
    assert world.size == (None, None)
    assert world.extent() == (10, 1)  # the spawn area at least
    with pytest.raises(ValueError, match="spawn area"):
        WorldModel([])


def test_record_sets_states_and_ignores_agent_bits() -> None:
    world = WorldModel(SPAWN)
    record_cells(world, {(0, 0): US, (1, 0): FOOD | US, (2, 0): WALL, (3, 0): RIVER, (40, 30): 0}, frame=3)
    assert world.state_at(0, 0) is Cell.FLOOR
    assert world.state_at(1, 0) is Cell.APPLE
    assert world.state_at(2, 0) is Cell.WALL
    assert world.state_at(3, 0) is Cell.RIVER
    assert world.state_at(40, 30) is Cell.FLOOR  # the canvas grew to hold it
    assert world.known_cells() == {(0, 0), (1, 0), (2, 0), (3, 0), (40, 30)}
    assert world.value_at("seen", 1, 0) == 1 and world.value_at("seen", 4, 0) == 0
    assert world.value_at("apple_first_seen", 1, 0) == 3
    assert world.frames == 3


def test_apple_cells_track_sightings_and_regrowth() -> None:
    world = WorldModel(SPAWN)
    cell = (5, 5)
    for frame, bits in [(1, 0), (2, FOOD), (4, FOOD), (6, 0), (8, 0), (20, FOOD), (21, 0), (40, FOOD)]:
        record_cells(world, {cell: bits}, frame)
    # Seen empty at frame 1 it was floor; an apple from frame 2; eaten at 6, back at 20; eaten at 21, back
    # at 40.
    assert world.state_at(*cell) is Cell.APPLE
    assert world.value_at("apple_first_seen", *cell) == 2
    assert world.value_at("apple_last_seen", *cell) == 40
    assert world.value_at("regrowths", *cell) == 2
    assert world.value_at("apple_state", *cell) == 1
    record_cells(world, {cell: 0}, 41)
    assert world.value_at("apple_state", *cell) == 0
    assert world.state_at(*cell) is Cell.APPLE  # still a food cell while eaten
    assert world.apples() == [cell]


def test_walls_and_apples_stay_when_seen_again() -> None:
    world = WorldModel(SPAWN)
    record_cells(world, {(4, 4): WALL, (6, 6): RIVER}, 0)
    record_cells(world, {(4, 4): 0, (6, 6): 0}, 1)
    assert world.state_at(4, 4) is Cell.WALL
    assert world.state_at(6, 6) is Cell.RIVER
    assert world.value_at("seen", 4, 4) == 2


def test_visits_are_counted() -> None:
    world = WorldModel(SPAWN)
    world.visit(3, 0)
    world.visit(3, 0)
    world.visit(-4, 12)
    assert world.value_at("visits", 3, 0) == 2
    assert world.value_at("visits", -4, 12) == 1
    assert world.known_cells() == set()  # visiting is not perceiving


def test_record_checks_lengths() -> None:
    with pytest.raises(ValueError, match="2 cells and 1 bit"):
        WorldModel(SPAWN).record(np.array([[0, 0], [1, 0]]), np.array([0]), 0)


# -------------------------------------------------------------------------------------------- the border ring


def test_size_is_known_once_the_ring_is_seen_to_end() -> None:
    world = ring_world(60, 20)
    assert world.size == (60, 20)
    assert world.extent() == (60, 20)
    # Void cells look like floor but lie beyond the ring; they never count as on the map.
    assert world.state_at(-3, -3) is Cell.FLOOR
    assert world.connected()[61 - world.origin[0], 5 - world.origin[1]] == False  # noqa: E712


def test_partial_ring_knowledge() -> None:
    world = WorldModel(SPAWN)
    # The north ring from x = -1 to 30, and the west ring down to y = 12, both still going on: sizes unknown.
    record_cells(world, {(x, -1): WALL for x in range(-1, 31)}, 0)
    record_cells(world, {(-1, y): WALL for y in range(-1, 13)}, 0)
    record_cells(world, {(x, y): 0 for x in range(0, 25) for y in range(0, 8)}, 0)
    assert world.size == (None, None)
    assert world.extent() == (25, 8)  # the known floor connected to the spawn area
    # Seeing the north ring end at (30, -1) with void at (31, -1) fixes the width.
    record_cells(world, {(31, -1): 0}, 1)
    assert world.size == (30, None)
    # Height from the east ring (x = 30) once the width is known.
    record_cells(world, {(30, y): WALL for y in range(0, 15)}, 2)
    record_cells(world, {(30, 15): 0}, 2)
    assert world.size == (30, 14)


def test_floor_beyond_a_seen_wall_is_not_connected() -> None:
    world = WorldModel(SPAWN)
    record_cells(world, {(x, y): 0 for x in range(0, 12) for y in range(0, 5)}, 0)
    record_cells(world, {(12, y): WALL for y in range(0, 5)}, 0)
    record_cells(world, {(x, y): 0 for x in range(13, 20) for y in range(0, 5)}, 0)
    # An interior wall or the ring? Unknown yet, so the cells beyond stay out of the extent.
    assert world.extent() == (12, 5)


# ------------------------------------------------------------------------------------------------ persistence


def test_json_round_trip(tmp_path) -> None:
    world = ring_world(12, 6)
    record_cells(world, {(3, 3): FOOD, (4, 4): RIVER, (5, 5): WALL}, 7)
    record_cells(world, {(3, 3): 0}, 9)
    world.visit(2, 2)
    path = world.save(tmp_path / "sub" / "world.json")
    assert path.exists()
    assert [p.name for p in path.parent.iterdir()] == ["world.json"]  # no temporary file left behind
    loaded = WorldModel.load(path)
    assert loaded == world
    assert loaded.source == world.source and loaded.frames == 9
    assert loaded.value_at("apple_state", 3, 3) == 0
    data = json.loads(path.read_text())
    assert data["format"] == "ctma.world_model/1"
    assert set(data["layers"]) == {
        "state",
        "seen",
        "visits",
        "apple_first_seen",
        "apple_last_seen",
        "apple_state",
        "regrowths",
    }


def test_equality_sees_differences() -> None:
    a, b = ring_world(12, 6), ring_world(12, 6)
    assert a == b
    record_cells(b, {(3, 3): FOOD}, 0)
    assert a != b


def test_load_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        WorldModel.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        WorldModel.load(bad)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something/1"}))
    with pytest.raises(ConfigError, match="not a world model"):
        WorldModel.load(other)
    data = ring_world(12, 6).to_dict()
    data["layers"]["seen"] = [[0]]
    with pytest.raises(ConfigError, match="layer 'seen' has shape"):
        WorldModel.from_dict(data)


# ---------------------------------------------------------------------------------------------- favourability


def brute_favourability(food: np.ndarray, w: int, h: int) -> np.ndarray:
    width, height = food.shape
    out = np.zeros((width, height), dtype=np.int64)
    for x in range(width):
        for y in range(height):
            out[x, y] = food[x : x + w, y : y + h].sum()
    return out


def test_favourability_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    food = rng.random((17, 9)) < 0.3
    for window in [(5, 5), (1, 1), (3, 7), (20, 20)]:
        np.testing.assert_array_equal(favourability(food, window), brute_favourability(food, *window))


def test_food_d37_goal_is_54_4() -> None:
    fav = favourability(load_map("food_d37").apples)
    assert fav.shape == (60, 20)
    assert goal(fav) == (54, 4)
    assert fav[54, 4] == 13
    assert fav[14, 1] == 3  # a window holding the whole small pile
    assert fav[59, 19] == 0  # truncated at the edge


def test_goal_ties_go_to_the_smallest_x_then_y() -> None:
    fav = np.zeros((6, 4), dtype=np.int64)
    fav[4, 0] = fav[2, 3] = fav[2, 1] = 5
    assert goal(fav) == (2, 1)
    assert goal(np.zeros((3, 3))) is None
    with pytest.raises(ValueError, match="2-D"):
        goal(np.zeros(4))


def test_favourability_errors() -> None:
    with pytest.raises(ValueError, match=">= 1"):
        favourability(np.zeros((4, 4)), (0, 5))
    with pytest.raises(ValueError, match="2-D"):
        favourability(np.zeros(4))


def test_goal_zone_stays_on_the_map() -> None:
    assert goal_zone((54, 4), (60, 20)) == ((54, 4), (5, 5))
    assert goal_zone((58, 18), (60, 20)) == ((55, 15), (5, 5))
    assert goal_zone((2, 1), (3, 2)) == ((0, 0), (3, 2))


def test_define_problem_from_a_world_model() -> None:
    world = ring_world(60, 20)
    grid = load_map("food_d37")
    record_cells(world, {cell: FOOD for cell in grid.apple_cells}, 1)
    problem = define_problem(world)
    assert problem == Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), food_in_goal=13, map_size=(60, 20))
    empty = define_problem(ring_world(20, 10))
    assert empty.goal is None and empty.goal_zone is None and empty.map_size == (20, 10)


# ----------------------------------------------------------------------------------------- sim specs and maps


def test_open_field_and_perceived_map() -> None:
    assert open_field(3, 2, apples=[(1, 1)]) == "...\n.O.\n"
    world = WorldModel([(0, 0)])
    record_cells(world, {(1, 0): WALL, (2, 0): FOOD, (0, 1): RIVER, (0, 0): 0}, 0)
    # Unknown cells become floor.
    assert perceived_map(world, 4, 2) == ".#O.\nR...\n"
    with pytest.raises(ValueError, match=">= 1"):
        open_field(0, 3)


def make_spec(**changes):
    fields = dict(
        kind="follower_static",
        name="s",
        config=CrossingConfig(map=open_field(30, 10), episode_length=300),
        zones=ZoneScheduleConfig(kind="static", zone=((20, 0), (5, 5))),
        episode_length=300,
        goal=(25, 5),
    )
    fields.update(changes)
    return SimSpec(**fields)


def test_sim_spec_builds_an_env() -> None:
    spec = make_spec()
    env = spec.make_env(3)
    assert env.target_zone(2) == ((20, 0), (5, 5))
    assert spec.schedule().zone_at(299) == ((20, 0), (5, 5))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"episode_length": 200}, "differs from config.episode_length"),
        ({"zones": ZoneScheduleConfig(kind="static", zone=((28, 0), (5, 5)))}, "outside the 30x10 map"),
        ({"goal": (30, 0)}, "off the 30x10 map"),
        ({"kind": "leader"}, "must be 'none'"),
        ({"zones": ZoneScheduleConfig(kind="none")}, "needs a 'static'"),
        ({"kind": "follower_trajectory"}, "needs a 'trajectory'"),
        ({"kind": "scout"}, "kind"),
    ],
)
def test_sim_spec_errors(changes: dict, message: str) -> None:
    with pytest.raises((ValueError, ConfigError), match=message):
        make_spec(**changes)
