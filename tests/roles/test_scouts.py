"""Scouts: they perceive only through their sensors, their world models hold exactly what they saw, and the
sims they build are valid games."""

from __future__ import annotations

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import FOOD, WALL, CrossingVecEnv
from ctma.games.crossing.scouts import (
    CrawlerScout,
    DroneScout,
    Perception,
    SimBuildConfig,
    build_sim_specs,
    decode_observation,
    read_window,
    view_cells,
)
from ctma.games.crossing.scouts import drone as drone_module
from ctma.games.crossing.variants import make_variant
from ctma.roles.base import (
    ROLE_KINDS,
    Follower,
    Leader,
    PolicyChoice,
    Role,
    Scout,
    Strategist,
    make_role,
    register_role,
)
from ctma.roles.world import Cell, WorldModel, define_problem
from ctma.sims.grid import GridMap, load_map

PILE_1 = [(14, 5), (15, 5), (16, 5)]
PILE_2 = [
    (54, 6),
    (55, 5),
    (55, 6),
    (55, 7),
    (56, 4),
    (56, 5),
    (56, 6),
    (56, 7),
    (56, 8),
    (57, 5),
    (57, 6),
    (57, 7),
    (58, 6),
]


def true_states(grid: GridMap) -> np.ndarray:
    """The Cell code of every map cell of a game, [x, y]."""
    states = np.full((grid.width, grid.height), int(Cell.FLOOR))
    states[grid.walls] = Cell.WALL
    states[grid.apples] = Cell.APPLE
    states[grid.rivers] = Cell.RIVER
    return states


def ring_cells(width: int, height: int) -> set[tuple[int, int]]:
    return {
        (x, y)
        for x in range(-1, width + 1)
        for y in range(-1, height + 1)
        if x in (-1, width) or y in (-1, height)
    }


def explore(scout, game, seed=0):
    """Explore and return (world, perceptions, union of perceived cells)."""
    perceptions: list[Perception] = []
    world = scout.explore(game, seed=seed, observer=perceptions.append)
    seen = {(int(x), int(y)) for p in perceptions for x, y in p.cells}
    return world, perceptions, seen


def with_extra_food_outside(map_name: str, seen: set[tuple[int, int]]) -> str:
    """The map with an apple added on every on-map cell the scout never perceived (the spawn row excepted)."""
    grid = load_map(map_name)
    apples = grid.apples.copy()
    for x in range(grid.width):
        for y in range(grid.height):
            if (x, y) not in seen and not (y == 0 and x < 10) and not grid.walls[x, y]:
                apples[x, y] = True
    changed = GridMap(grid.name, grid.width, grid.height, apples, grid.walls, grid.rivers)
    assert changed.apples.sum() > grid.apples.sum()
    return changed.to_text()


# ----------------------------------------------------------------------------------------------- the registry


def test_scouts_are_registered() -> None:
    assert {"drone", "crawler"} <= set(registry.ids("scout"))
    drone = registry.make("scout", "drone", steps=7)
    assert isinstance(drone, DroneScout) and drone.config.steps == 7 and drone.id == "drone"
    crawler = make_role("scout", "crawler", {"steps": 3}, agents=[2])
    assert isinstance(crawler, CrawlerScout) and crawler.config.agents == [2]


def test_scout_configs_reject_bad_values() -> None:
    with pytest.raises(ConfigError, match="view must be odd"):
        DroneScout(view=10)
    with pytest.raises(ConfigError, match="unknown field"):
        DroneScout(altitude=3)
    with pytest.raises(ConfigError, match="distinct"):
        CrawlerScout(agents=[1, 1])
    with pytest.raises(ConfigError, match="may not set"):
        DroneScout(sims={"game": {"map": "food_d37"}})
    with pytest.raises(ConfigError, match="takes a"):
        DroneScout(CrawlerScout.Config())


def test_role_registration_helpers() -> None:
    assert ROLE_KINDS == ("scout", "follower", "leader", "strategist")
    with pytest.raises(ValueError, match="unknown role kind"):
        register_role("general", "x")
    with pytest.raises(TypeError, match="must subclass Leader"):
        register_role("leader", "not-a-leader")(DroneScout)
    with pytest.raises(ValueError, match="already registered"):
        register_role("scout", "drone")(DroneScout)
    with pytest.raises(KeyError, match="registered scout ids"):
        make_role("scout", "submarine")
    for base in (Scout, Follower, Leader, Strategist):
        with pytest.raises(TypeError):
            base()  # abstract


def test_a_new_role_is_a_subclass_and_a_registration(monkeypatch) -> None:
    # Register into a copy of the strategist table so the test entry disappears afterwards.
    registry.ids("strategist")
    monkeypatch.setitem(registry._REGISTRY, "strategist", dict(registry._REGISTRY.get("strategist", {})))

    class Fixed(Strategist):
        """Always picks the same pair."""

        class Config(StrictModel):
            leader: str = "T8"

        def perceive(self, world_model):
            return define_problem(world_model)

        def choose(self, problem):
            return PolicyChoice(self.config.leader, "followers")

    register_role("strategist", "test-fixed")(Fixed)
    strategist = registry.make("strategist", "test-fixed", leader="T7")
    assert isinstance(strategist, Role) and strategist.id == "test-fixed"
    assert registry.spec("strategist", "test-fixed").description == "Always picks the same pair."
    leader_id, follower_id = strategist.choose(None)
    assert (leader_id, follower_id) == ("T7", "followers")


# ---------------------------------------------------------------------------------------------------- sensors


@pytest.mark.parametrize("orientation", [0, 1, 2, 3])
def test_decoded_observations_match_the_map(orientation: int) -> None:
    """Decoding an engine observation with the agent's pose gives the true terrain of those cells."""
    env = CrossingVecEnv(
        1, map="food_d37", spawn_points=[(i, 0) for i in range(9)] + [(52, 7)], spawn_orientation=orientation
    )
    observation = env.reset(packed=True)[0, 9]
    x, y = env.positions[0, 9]
    cells, bits = decode_observation(observation, int(x), int(y), orientation)
    assert cells.shape == (200, 2)
    assert tuple(view_cells(int(x), int(y), orientation, 10, 20)[5, 0]) == (52, 7)  # the agent's own cell
    for (cx, cy), value in zip(cells, bits, strict=True):
        truth = read_window(env, int(cx), int(cy), 1, 1)[0, 0]
        assert value == truth, (cx, cy)


def test_read_window_reads_terrain_ring_and_void() -> None:
    env = CrossingVecEnv(1)
    window = read_window(env, 53, -3, 9, 6)  # x 53..61, y -3..2
    assert window[:, :2].sum() == 0  # rows -3, -2: void
    assert (window[:8, 2] == WALL).all() and window[8, 2] == 0  # the north ring, x 53..60; x 61 is void
    assert (window[7, 3:] == WALL).all()  # the east ring, x = 60
    assert read_window(env, 56, 4, 1, 1)[0, 0] == FOOD


# -------------------------------------------------------------------------------------------------- the drone


def test_full_drone_sweep_of_food_d37() -> None:
    world, perceptions, seen = explore(DroneScout(), CrossingConfig())
    assert world.apples() == sorted(PILE_1 + PILE_2)
    assert world.size == (60, 20)
    assert ring_cells(60, 20) <= set(world.walls())
    assert set(world.walls()) == ring_cells(60, 20)
    grid = load_map("food_d37")
    np.testing.assert_array_equal(world.layer("state", 0, 0, 60, 20), true_states(grid))
    assert world.known_cells() == seen
    assert world.frames == len(perceptions) - 1 < 200  # it lands once the map is complete
    assert define_problem(world).goal == (54, 4)


def test_drone_reads_only_its_window(monkeypatch) -> None:
    calls = []
    original = drone_module.read_window

    def spy(env, x0, y0, width, height, env_index=0):
        calls.append((x0, y0, width, height))
        return original(env, x0, y0, width, height, env_index)

    monkeypatch.setattr(drone_module, "read_window", spy)
    world, perceptions, seen = explore(DroneScout(view=7, steps=60), CrossingConfig())
    assert len(calls) == len(perceptions) == 61
    for (x0, y0, width, height), perception in zip(calls, perceptions, strict=True):
        px, py = perception.position
        assert (x0, y0, width, height) == (px - 3, py - 3, 7, 7)
        assert {(int(x), int(y)) for x, y in perception.cells} == {
            (x, y) for x in range(x0, x0 + 7) for y in range(y0, y0 + 7)
        }
    # The drone moves one cell per step.
    steps = [
        abs(a.position[0] - b.position[0]) + abs(a.position[1] - b.position[1])
        for a, b in zip(perceptions, perceptions[1:], strict=False)
    ]
    assert set(steps) == {1}
    assert world.known_cells() == seen


def test_drone_with_a_small_budget_knows_only_what_it_saw() -> None:
    world, _, seen = explore(DroneScout(steps=30), CrossingConfig())
    assert world.known_cells() == seen
    assert world.apples() == PILE_1
    assert all(world.state_at(*cell) is Cell.UNKNOWN for cell in PILE_2)
    assert world.size == (None, None)


def test_drone_does_not_peek() -> None:
    _, _, seen = explore(DroneScout(steps=30), CrossingConfig())
    world_a = DroneScout(steps=30).explore(CrossingConfig())
    world_b = DroneScout(steps=30).explore(CrossingConfig(map=with_extra_food_outside("food_d37", seen)))
    assert world_a == world_b


def test_drone_sweeps_variants_exactly() -> None:
    for name in ("barrier_east", "walled_south_east", "near_spawn"):
        variant = make_variant(name)
        world = DroneScout().explore(variant.config())
        grid = load_map(variant.map_text)
        assert world.size == (60, 20)
        np.testing.assert_array_equal(world.layer("state", 0, 0, 60, 20), true_states(grid))


def test_drone_accepts_an_engine_and_a_mapping() -> None:
    env = CrossingVecEnv(2, map="variant_near_spawn")
    from_env = DroneScout(steps=40).explore(env)
    from_mapping = DroneScout(steps=40).explore({"map": "variant_near_spawn"})
    assert from_env == from_mapping
    with pytest.raises(ConfigError, match="explores a CrossingConfig"):
        DroneScout().explore("food_d37")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="team 1 out of range"):
        DroneScout(team=1).explore(CrossingConfig())


# ------------------------------------------------------------------------------------------------ the crawler


def test_crawler_with_a_small_budget_knows_pile_1_only() -> None:
    world, perceptions, seen = explore(CrawlerScout(steps=40), CrossingConfig())
    assert world.frames == 40
    assert world.known_cells() == seen
    assert world.apples() == PILE_1
    assert all(world.state_at(*cell) is Cell.UNKNOWN for cell in PILE_2)
    assert world.size == (None, 20)  # it has seen the west ring end, not the north ring's
    grid = load_map("food_d37")
    truth = true_states(grid)
    state = world.layer("state", 0, 0, 60, 20)
    known = state != Cell.UNKNOWN
    np.testing.assert_array_equal(state[known], truth[known])
    # Every perception is one agent's 10x20 view box from its pose.
    for perception in perceptions:
        assert perception.agent == 0
        x, y = perception.position
        expected = view_cells(x, y, perception.orientation, 10, 20).reshape(-1, 2)
        np.testing.assert_array_equal(perception.cells, expected)


def test_crawler_explores_food_d37_completely() -> None:
    world, _, seen = explore(CrawlerScout(steps=400), CrossingConfig(), seed=3)
    assert world.frames < 400  # it stopped with nothing left to see
    assert world.known_cells() == seen
    assert world.size == (60, 20)
    assert world.apples() == sorted(PILE_1 + PILE_2)
    assert set(world.walls()) == ring_cells(60, 20)
    np.testing.assert_array_equal(world.layer("state", 0, 0, 60, 20), true_states(load_map("food_d37")))
    assert world.value_at("visits", 0, 0) >= 1


def test_crawler_does_not_peek() -> None:
    _, _, seen = explore(CrawlerScout(steps=40), CrossingConfig())
    world_a = CrawlerScout(steps=40).explore(CrossingConfig())
    world_b = CrawlerScout(steps=40).explore(CrossingConfig(map=with_extra_food_outside("food_d37", seen)))
    assert world_a == world_b


def test_crawler_is_deterministic_per_seed() -> None:
    a = CrawlerScout(steps=60).explore(CrossingConfig(), seed=5)
    b = CrawlerScout(steps=60).explore(CrossingConfig(), seed=5)
    assert a == b


def test_crawler_sees_regrowth() -> None:
    # A one-row corridor: the crawler must walk over the apple at (20, 0) (eating it) to see the east end,
    # then turns on the spot and sees it grow back.
    game = CrossingConfig(map="." * 20 + "O" + "." * 24 + "\n")
    world = CrawlerScout(steps=60, agents=[9], stop_when_complete=False).explore(game)
    assert world.frames == 60
    assert world.size == (45, 1)
    assert world.apples() == [(20, 0)]
    regrowths = world.layer("regrowths", 0, 0, 45, 1)
    assert regrowths[20, 0] == 1 and regrowths.sum() == 1
    assert world.value_at("apple_first_seen", 20, 0) == 1
    assert world.value_at("apple_state", 20, 0) == 1


def test_several_crawlers_share_one_world_model() -> None:
    variant = make_variant("walled_east")
    world, perceptions, seen = explore(CrawlerScout(steps=300, agents=[0, 9]), variant.config())
    assert {p.agent for p in perceptions} == {0, 9}
    assert world.known_cells() == seen
    np.testing.assert_array_equal(world.layer("state", 0, 0, 60, 20), true_states(load_map(variant.map_text)))


def test_crawler_agent_errors() -> None:
    with pytest.raises(ConfigError, match="out of range"):
        CrawlerScout(agents=[10]).explore(CrossingConfig())
    with pytest.raises(ConfigError, match="several teams"):
        CrawlerScout(agents=[0, 1]).explore(CrossingConfig(teams=[0, 1] + [0] * 8))


# ------------------------------------------------------------------------------------------------------- sims


def step_through(spec, steps: int = 4) -> None:
    env = spec.make_env(2)
    schedule = spec.schedule()
    for frame in range(steps):
        env.set_target_zone(schedule.zone_at(frame))
        env.step(np.full((2, env.num_agents), 7))


def test_sims_from_a_full_sweep() -> None:
    scout = DroneScout()
    world = scout.explore(CrossingConfig())
    sims = scout.build_sims(world)
    assert [s.kind for s in sims] == ["follower_static"] * 3 + ["follower_trajectory"] * 2 + ["leader"]
    assert len({s.name for s in sims}) == len(sims)
    for spec in sims:
        step_through(spec)
        assert spec.goal == (54, 4) and spec.goal_zone == ((54, 4), (5, 5))
        assert spec.config.spawns == [(i, 0) for i in range(10)]
        grid = spec.config.grid
        assert (grid.width, grid.height) == (60, 20)
        if spec.kind != "leader":
            assert not grid.apples.any() and not grid.walls.any()  # an empty open field
    assert [s.zones.zone for s in sims[:3]] == [((20, 0), (5, 5)), ((20, 1), (5, 5)), ((20, 2), (5, 5))]
    assert [s.episode_length for s in sims] == [300, 300, 300, 500, 600, 500]
    trajectory = sims[3].zones
    assert trajectory.waypoints == [(15, 0), (34, 2), (54, 4)] and trajectory.durations == [100, 100, 100]
    assert sims[4].zones.waypoints[0] == (15, 0) and sims[4].zones.waypoints[-1] == (54, 4)
    leader = sims[-1]
    assert leader.zones.kind == "none"
    assert leader.config.grid.to_text() == load_map("food_d37").to_text()


def test_sims_use_only_what_was_perceived() -> None:
    scout = CrawlerScout(steps=40)
    world = scout.explore(CrossingConfig())
    sims = scout.build_sims(world)
    width, height = world.extent()
    assert (width, height) == (34, 20)
    for spec in sims:
        step_through(spec)
        assert (spec.config.grid.width, spec.config.grid.height) == (width, height)
        assert spec.goal == (12, 1)  # the best window of what it knows: pile 1
    leader_grid = sims[-1].config.grid
    assert leader_grid.apple_cells == PILE_1


def test_sims_of_a_walled_variant_keep_its_walls() -> None:
    variant = make_variant("walled_east")
    world = DroneScout().explore(variant.config())
    leader = build_sim_specs(world)[-1]
    assert leader.config.grid.to_text() == variant.map_text
    step_through(leader)


def test_sim_build_options() -> None:
    world = DroneScout().explore(CrossingConfig())
    config = SimBuildConfig(
        static_zones=[(58, 0), (59, 0)],
        trajectory_waypoints=[2],
        follower_food="seen",
        game={"rules": "clean"},
    )
    sims = build_sim_specs(world, config=config)
    # Both offsets clamp onto the same zone at the east edge: one static sim.
    assert [s.kind for s in sims] == ["follower_static", "follower_trajectory", "leader"]
    assert sims[0].zones.zone == ((55, 0), (5, 5))
    assert sims[1].zones.waypoints == [(15, 0), (54, 4)] and sims[1].episode_length == 400
    assert sims[0].config.grid.apples.sum() == 16 and sims[0].config.rules == "clean"
    with pytest.raises(ConfigError, match=r"game: rules: Input should be 'paper' or 'clean'"):
        build(SimBuildConfig, {"game": {"rules": "sloppy"}})  # checked with the config, before any sim is built


def test_harvest_sims_park_the_zone_on_the_goal() -> None:
    """A harvest sim is the perceived map (food and all) with the zone moved straight to the goal zone at
    harvest_pace steps per waypoint and parked there until the episode ends."""
    world = DroneScout().explore(CrossingConfig())
    sims = build_sim_specs(world, config=SimBuildConfig(harvest_waypoints=[3, 1], harvest_pace=40))
    harvest = [s for s in sims if s.kind == "follower_harvest"]
    assert [s.name for s in harvest] == ["follower_harvest_3", "follower_harvest_1"]
    three, one = harvest
    assert three.config.grid.to_text() == load_map("food_d37").to_text()  # the drone saw everything
    assert three.zones.waypoints == [(15, 0), (34, 2), (54, 4)] and three.zones.durations == [40, 40, 420]
    assert one.zones.waypoints == [(54, 4)] and one.zones.durations == [500]
    schedule = three.schedule()
    assert schedule.zone_at(0) == ((15, 0), (5, 5)) and schedule.zone_at(40) == ((34, 2), (5, 5))
    assert all(schedule.zone_at(t) == ((54, 4), (5, 5)) for t in (80, 300, 499))
    step_through(three)
    with pytest.raises(ConfigError, match="reaches the goal after harvest_length"):
        build(SimBuildConfig, {"harvest_waypoints": [3], "harvest_pace": 300, "harvest_length": 500})


def test_no_food_means_no_trajectories() -> None:
    world = WorldModel([(i, 0) for i in range(10)])
    world.record(np.array([[x, y] for x in range(12) for y in range(4)]), np.zeros(48, dtype=np.uint8), 0)
    sims = build_sim_specs(world)
    assert [s.kind for s in sims] == ["follower_static"] * 1 + ["leader"]
    assert sims[-1].goal is None
    assert sims[0].zones.zone == ((7, 0), (5, 4))  # shrunk and shifted onto the 12x4 field


def test_sim_specs_survive_json() -> None:
    world = DroneScout().explore(CrossingConfig())
    for spec in build_sim_specs(world):
        back = type(spec).model_validate_json(spec.model_dump_json())
        assert back.model_dump() == spec.model_dump()


# --------------------------------------------------------------------------------- conformance of every scout


@pytest.mark.parametrize("scout_id", registry.ids("scout"))
def test_every_registered_scout_conforms(scout_id: str) -> None:
    """Any registered scout: its world model holds exactly what it perceived, and its sims run."""
    scout = registry.make("scout", scout_id)
    assert isinstance(scout, Scout) and scout.id == scout_id
    world, perceptions, seen = explore(scout, CrossingConfig(map="variant_barrier_east"), seed=1)
    assert isinstance(world, WorldModel) and perceptions
    assert world.known_cells() == seen
    grid = load_map("variant_barrier_east")
    state = world.layer("state", 0, 0, grid.width, grid.height)
    known = state != Cell.UNKNOWN
    np.testing.assert_array_equal(state[known], true_states(grid)[known])
    again = scout.explore(CrossingConfig(map="variant_barrier_east"), seed=1)
    assert again == world  # deterministic per seed
    sims = scout.build_sims(world)
    assert sims and sims[-1].kind == "leader"
    for spec in sims:
        step_through(spec, steps=2)
