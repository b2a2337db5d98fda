"""Conformance of every registered role: a new role is tested by registering it.

Each test is parametrised over ``ctma.registry.ids(kind)`` for the role kinds scout, follower, leader and
strategist, so a role registered (``@register_role``) by a module imported before collection is checked
without a new test. Every role:

* builds by id with its registered defaults (plus the params listed in :data:`REQUIRED`, for a role that
  documents required ones), is an instance of its kind's base class, and carries its ``id`` and ``kind``;
* has a ``Config`` that is a strict model: an unknown key is a :class:`ConfigError` naming the key and the
  allowed fields;
* passes one behaviour check of its kind, with the calls the pipeline makes:

  - scouts explore a small walled game, and every sim they build runs as a ``CrossingVecEnv`` with its zone
    schedule (``test_scouts.py::test_every_registered_scout_conforms`` also checks that the world model
    holds exactly what was perceived);
  - followers train one tiny episode in a scout's sims into a run directory, and their actor (after
    ``train``, after ``load`` and when built with ``run_dir``) returns valid actions;
  - leaders, reset with a :class:`Problem` on food_d37, give zones inside the map frame by frame, with and
    without the followers' events, the same zones for the same seed;
  - strategists perceive a world model (the food_d37 goal is (54, 4)) and choose a pair among their
    candidates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles.base import ROLE_BASES, Follower, Leader, PolicyChoice, Role, Scout, Strategist, make_role
from ctma.roles.scouts import DroneScout
from ctma.roles.world import Problem, SimSpec, WorldModel, define_problem
from ctma.sims.crossing.config import NUM_ACTIONS, CrossingConfig, Zone, check_zone
from ctma.sims.crossing.engine import CrossingVecEnv
from ctma.sims.crossing.types import CrossingEvents
from ctma.sims.zones import make_schedule

ROLE_IDS: list[tuple[str, str]] = [(kind, id) for kind in ROLE_BASES for id in registry.ids(kind)]

REQUIRED: dict[tuple[str, str], dict[str, Any]] = {}
"""Params a role documents as required, by (kind, id); the built-in roles all build from their defaults."""

TINY_BUDGET: dict[str, Any] = {"episodes": 1, "steps": 8, "checkpoint_every": 1}
"""Follower config fields set, where a follower's Config has them, so that training takes a moment."""

SMALL_GAME = CrossingConfig(
    map="\n".join(
        [
            "......................",
            "...OO.......#.........",
            "............#....OOO..",
            "............#...OOOOO.",
            "............#....OOO..",
            "......................",
            "............#.........",
            "............#.........",
        ]
    )
    + "\n",
    num_agents=4,
)
"""A 22 x 8 game with a wall and an opening between a small pile and a rich one."""

FOOD_D37_PROBLEM = Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), food_in_goal=13, map_size=(60, 20))

LEADER_FRAMES = 120


def build(kind: str, role_id: str, **params: Any) -> Role:
    """The role by id with its required params and ``params``."""
    return make_role(kind, role_id, {**REQUIRED.get((kind, role_id), {}), **params})


def ids_of(kind: str) -> list[str]:
    return registry.ids(kind)


@pytest.fixture(scope="module")
def food_d37_world() -> WorldModel:
    """A complete world model of food_d37 (the drone's sweep)."""
    return DroneScout().explore(CrossingConfig(), seed=0)


@pytest.fixture(scope="module")
def food_d37_sims(food_d37_world: WorldModel) -> list[SimSpec]:
    return DroneScout().build_sims(food_d37_world, define_problem(food_d37_world))


def assert_valid_zone(zone: Zone | None, width: int, height: int) -> None:
    if zone is not None:
        check_zone(zone, width, height, what="leader zone")


def assert_valid_actions(actions: Any, shape: tuple[int, int]) -> None:
    actions = np.asarray(actions)
    assert actions.shape == shape and np.issubdtype(actions.dtype, np.integer)
    assert ((actions >= 0) & (actions < NUM_ACTIONS)).all()


# ------------------------------------------------------------------------------------------ every role


@pytest.mark.parametrize(("kind", "role_id"), ROLE_IDS)
def test_every_role_builds_from_its_defaults(kind: str, role_id: str) -> None:
    role = build(kind, role_id)
    assert isinstance(role, ROLE_BASES[kind]) and isinstance(role, Role)
    assert role.kind == kind and type(role).id, f"{type(role).__name__} was not registered with register_role"
    assert isinstance(role.config, type(role).Config) and issubclass(type(role).Config, StrictModel)
    assert registry.spec(kind, role_id).description, "give the role a docstring or a description"


@pytest.mark.parametrize(("kind", "role_id"), ROLE_IDS)
def test_every_role_config_rejects_unknown_keys(kind: str, role_id: str) -> None:
    with pytest.raises(ConfigError) as error:
        build(kind, role_id, no_such_field_xyz=1)
    message = str(error.value)
    assert "no_such_field_xyz: unknown field" in message
    fields = sorted(type(build(kind, role_id)).Config.model_fields)
    if fields:
        assert f"allowed fields: {', '.join(fields)}" in message


# ------------------------------------------------------------------------------------------ scouts


@pytest.mark.parametrize("scout_id", ids_of("scout"))
def test_every_scout_builds_sims_that_run(scout_id: str) -> None:
    scout = build("scout", scout_id)
    assert isinstance(scout, Scout)
    world = scout.explore(SMALL_GAME, seed=0)
    assert isinstance(world, WorldModel) and world.known_cells()
    sims = scout.build_sims(world, define_problem(world))
    assert sims and all(isinstance(s, SimSpec) for s in sims)
    assert {s.kind for s in sims} >= {"leader"}
    for spec in sims:
        grid = spec.config.grid
        assert (grid.width, grid.height) == world.extent()
        schedule = make_schedule(spec.zones, (grid.width, grid.height))
        env = CrossingVecEnv(2, config=spec.config)
        obs = env.reset(packed=True)
        assert obs.shape[:2] == (2, spec.config.num_agents)
        for frame in range(3):
            env.set_target_zone(schedule.zone_at(frame))
            step = env.step(np.full((2, spec.config.num_agents), frame % NUM_ACTIONS))
            assert step.rewards.shape == (2, spec.config.num_agents)


# ------------------------------------------------------------------------------------------ followers


@pytest.mark.parametrize("follower_id", ids_of("follower"))
def test_every_follower_trains_a_tiny_episode_and_acts(
    follower_id: str, food_d37_sims: list[SimSpec], tmp_path: Path
) -> None:
    fields = type(build("follower", follower_id)).Config.model_fields
    tiny = {k: v for k, v in TINY_BUDGET.items() if k in fields}
    follower = build("follower", follower_id, **tiny)
    assert isinstance(follower, Follower)
    run_dir = tmp_path / "run"
    # The pipeline's call: train(sims, seed=..., run_dir=..., resume=...).
    summary = follower.train(food_d37_sims, seed=0, run_dir=run_dir, resume=False)
    assert isinstance(summary, dict) and run_dir.is_dir()

    game = next(s for s in food_d37_sims if s.kind == "leader").config
    obs = CrossingVecEnv(2, config=game).reset(packed=True)
    assert_valid_actions(follower.actor(seed=0)(obs), (2, game.num_agents))
    # The pipeline reloads a trained follower with load(run_dir), and the strategist builds one with run_dir.
    again = build("follower", follower_id, **tiny).load(run_dir)
    assert_valid_actions(again.actor(seed=0)(obs), (2, game.num_agents))
    from_params = build("follower", follower_id, **tiny, run_dir=str(run_dir))
    assert_valid_actions(from_params.actor(seed=1)(obs), (2, game.num_agents))


# ------------------------------------------------------------------------------------------ leaders


def _leader_zones(leader: Leader, with_events: bool, seed: int) -> list[Zone | None]:
    """The zones of one food_d37 episode of ``LEADER_FRAMES`` frames, the followers acting at random."""
    game = CrossingConfig()
    leader.reset(FOOD_D37_PROBLEM, seed=seed)
    env = CrossingVecEnv(1, config=game)
    env.reset()
    rng = np.random.default_rng(seed)
    perception, zones = None, []
    for frame in range(LEADER_FRAMES):
        zone = leader.zone(frame, perception)
        assert_valid_zone(zone, 60, 20)
        zones.append(zone)
        env.set_target_zone(zone)
        step = env.step(rng.integers(0, NUM_ACTIONS, (1, game.num_agents)))
        if with_events:
            perception = CrossingEvents(**{k: getattr(step.events, k)[0] for k in CrossingEvents.FIELDS})
    return zones


@pytest.mark.parametrize("leader_id", ids_of("leader"))
def test_every_leader_gives_zones_inside_the_map(leader_id: str) -> None:
    leader = build("leader", leader_id)
    assert isinstance(leader, Leader)
    with_events = _leader_zones(leader, with_events=True, seed=0)
    without = _leader_zones(build("leader", leader_id), with_events=False, seed=0)
    assert _leader_zones(build("leader", leader_id), with_events=False, seed=0) == without
    if leader_id != "none":
        assert any(z is not None for z in with_events + without), "a leader shows a zone at some frame"


@pytest.mark.parametrize("leader_id", ids_of("leader"))
def test_every_batched_leader_plays_several_envs(leader_id: str) -> None:
    """Leaders with the batched interface (what evaluation and the strategist use) give one zone per env."""
    leader = build("leader", leader_id)
    if not hasattr(leader, "zones"):
        pytest.skip("not a batched leader")
    game = CrossingConfig()
    leader.reset(FOOD_D37_PROBLEM, num_envs=3, seed=0, env_config=game)
    env = CrossingVecEnv(3, config=game)
    env.reset()
    events = None
    for frame in range(20):
        zones = leader.zones(frame, events)
        assert len(zones) == 3
        for e, zone in enumerate(zones):
            assert_valid_zone(zone, 60, 20)
            env.set_target_zone(zone, envs=e)
        events = env.step(np.full((3, game.num_agents), frame % NUM_ACTIONS)).events


# ------------------------------------------------------------------------------------------ strategists


@pytest.mark.parametrize("strategist_id", ids_of("strategist"))
def test_every_strategist_perceives_and_chooses_a_candidate(
    strategist_id: str, food_d37_world: WorldModel
) -> None:
    strategist = build("strategist", strategist_id)
    assert isinstance(strategist, Strategist)
    problem = strategist.perceive(food_d37_world)
    assert isinstance(problem, Problem) and problem.goal == (54, 4)
    choice = strategist.choose(problem)
    assert isinstance(choice, PolicyChoice) and choice == strategist.choose(problem)
    if hasattr(strategist, "pairs"):  # the pipeline's strategists choose among candidate pairs
        assert choice in strategist.pairs()
    if hasattr(strategist, "state_dict"):  # ... and are stored as {"id", "config"} and rebuilt by id
        data = strategist.state_dict()
        assert make_role("strategist", data["id"], data["config"]).choose(problem) == choice
