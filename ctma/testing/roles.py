"""Conformance of a role: it builds by id, its config is strict, and it answers the calls of its kind.

:func:`check_role` runs :func:`check_role_config` and the behaviour check of the role's kind:

* scouts (:func:`check_scout`) explore a small walled game (or the game given), and every sim they build runs
  (built through :func:`~ctma.sims.protocol.make_vec_sim`) with its zone schedule;
* followers (:func:`check_follower`) train one tiny episode in a scout's sims into a run directory, and their
  actor (after ``train``, after ``load`` and when built with ``run_dir``) returns valid actions;
* leaders (:func:`check_leader`), reset with a :class:`~ctma.roles.world.Problem` on food_d37, give zones
  inside the map frame by frame, with and without the followers' events, the same zones for the same seed,
  and one zone per env when playing several;
* strategists (:func:`check_strategist`) perceive a world model of food_d37 (its goal is (54, 4)) and choose
  a pair among their candidates, the same pair every time.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles.base import ROLE_BASES, ROLE_KINDS, Follower, Leader, PolicyChoice, Role, Scout, Strategist, make_role
from ctma.roles.world import Problem, SimSpec, WorldModel, define_problem
from ctma.sims.crossing.config import NUM_ACTIONS, CrossingConfig, Zone, check_zone
from ctma.sims.crossing.types import CrossingEvents
from ctma.sims.protocol import make_vec_sim
from ctma.sims.zones import make_schedule
from ctma.testing.base import ConformanceError, require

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
"""A 22 x 8 game with a wall and an opening between a small pile and a rich one (what scouts explore)."""

FOOD_D37_PROBLEM = Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), food_in_goal=13, map_size=(60, 20))
"""The paper's problem: bring the team to the rich pile of food_d37."""

TINY_BUDGET: dict[str, Any] = {"episodes": 1, "steps": 8, "checkpoint_every": 1}
"""Follower config fields set, where a follower's Config has them, so that training takes a moment."""

LEADER_FRAMES = 120
R = TypeVar("R", bound=Role)
UNKNOWN_FIELD = "no_such_field_xyz"


def role_ids(kinds: Iterable[str] = ROLE_KINDS) -> list[tuple[str, str]]:
    """Every registered ``(kind, id)`` of the given role kinds, for ``pytest.mark.parametrize``."""
    return [(kind, role_id) for kind in kinds for role_id in registry.ids(kind)]


def check_role(
    kind: str,
    role_id: str,
    *,
    params: Mapping[str, Any] | None = None,
    workdir: str | Path | None = None,
    game: Any = None,
) -> None:
    """Check the role registered under ``kind``/``role_id``: its config, then the behaviour of its kind.

    Args:
        kind: ``"scout"``, ``"follower"``, ``"leader"`` or ``"strategist"``.
        role_id: The registered id.
        params: Config fields the role needs beyond its defaults (for a role that documents required ones).
        workdir: Where a follower writes its tiny training run (default: a temporary folder, removed after).
        game: The game a scout explores (a game config; default :data:`SMALL_GAME`, a Crossing): a scout
            written for another game is checked on one of its own.

    Raises:
        ConformanceError: Naming the role and what it got wrong.
        ValueError: For an unknown kind, or a ``game`` for a kind other than scouts.
    """
    if kind not in ROLE_BASES:
        raise ValueError(f"unknown role kind {kind!r}; allowed: {', '.join(ROLE_KINDS)}")
    if game is not None and kind != "scout":
        raise ValueError(f"game= is for scouts (the game they explore), not for a {kind}")
    check_role_config(kind, role_id, params=params)
    if kind == "scout":
        check_scout(role_id, params=params, game=game)
    elif kind == "follower":
        check_follower(role_id, params=params, workdir=workdir)
    elif kind == "leader":
        check_leader(role_id, params=params)
    else:
        check_strategist(role_id, params=params)


def check_role_config(kind: str, role_id: str, *, params: Mapping[str, Any] | None = None) -> None:
    """The role builds by id from its defaults (plus ``params``), is registered with a description and a
    strict ``Config``, and an unknown config key is a :class:`~ctma.config.ConfigError` naming the key and the
    allowed fields."""
    what = f"{kind} {role_id!r}"
    role = _build(kind, role_id, params)
    require(isinstance(role, ROLE_BASES[kind]), f"{what} built a {type(role).__name__}, not a {kind} role")
    require(role.kind == kind and type(role).id, f"{what}: {type(role).__name__} was not registered with register_role")
    require(issubclass(type(role).Config, StrictModel), f"{what}: its Config does not derive from StrictModel")
    require(isinstance(role.config, type(role).Config), f"{what}: role.config is not an instance of its Config")
    require(registry.spec(kind, role_id).description, f"{what} has no description: give the class a docstring")
    try:
        _build(kind, role_id, params, **{UNKNOWN_FIELD: 1})
    except ConfigError as error:
        message = str(error)
    else:
        raise ConformanceError(f"{what} accepted the unknown config key {UNKNOWN_FIELD!r}")
    require(f"{UNKNOWN_FIELD}: unknown field" in message, f"{what}: the error does not name the key: {message}")
    fields = sorted(type(role).Config.model_fields)
    if fields:
        allowed = f"allowed fields: {', '.join(fields)}"
        require(allowed in message, f"{what}: the error does not list the {allowed}: {message}")


def check_scout(role_id: str, *, params: Mapping[str, Any] | None = None, game: Any = None) -> None:
    """The scout explores ``game`` (default :data:`SMALL_GAME`) and builds sims (a leader sim among them) of the
    world model's size that run with their zone schedules."""
    what = f"scout {role_id!r}"
    scout = _expect(Scout, _build("scout", role_id, params), what)
    world = scout.explore(SMALL_GAME if game is None else game, seed=0)
    require(isinstance(world, WorldModel) and world.known_cells(), f"{what} perceived nothing")
    sims = scout.build_sims(world, define_problem(world))
    require(sims and all(isinstance(s, SimSpec) for s in sims), f"{what} built no SimSpec list")
    require("leader" in {s.kind for s in sims}, f"{what} built no leader sim")
    for spec in sims:
        grid = spec.config.grid
        require(
            (grid.width, grid.height) == world.extent(),
            f"{what}: the {spec.kind} sim is {grid.width}x{grid.height}, the world model {world.extent()}",
        )
        schedule = make_schedule(spec.zones, (grid.width, grid.height))
        env = make_vec_sim(spec.config, 2)
        obs = env.reset(packed=True)
        require(obs.shape[:2] == (2, spec.config.num_agents), f"{what}: the {spec.kind} sim's observations")
        for frame in range(3):
            env.set_target_zone(schedule.zone_at(frame))
            step = env.step(np.full((2, spec.config.num_agents), frame % NUM_ACTIONS))
            require(step.rewards.shape == (2, spec.config.num_agents), f"{what}: the {spec.kind} sim's rewards")


def check_follower(
    role_id: str, *, params: Mapping[str, Any] | None = None, workdir: str | Path | None = None
) -> None:
    """The follower trains a tiny episode in food_d37's sims and acts after ``train``, ``load`` and when built
    with ``run_dir``, with the calls the pipeline makes."""
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="ctma-follower-") as folder:
            _check_follower_in(role_id, params, Path(folder))
    else:
        _check_follower_in(role_id, params, Path(workdir))


def _check_follower_in(role_id: str, params: Mapping[str, Any] | None, workdir: Path) -> None:
    what = f"follower {role_id!r}"
    fields = type(_build("follower", role_id, params)).Config.model_fields
    tiny = {**{k: v for k, v in TINY_BUDGET.items() if k in fields}, **(params or {})}
    follower = _expect(Follower, _build("follower", role_id, tiny), what)
    sims = food_d37_sims()
    from ctma.roles.scripted import ScriptedFollower

    if isinstance(follower, ScriptedFollower):
        _check_scripted_follower(follower, sims, what)
        return
    run_dir = workdir / "run"
    # The pipeline's call: train(sims, seed=..., run_dir=..., resume=...).
    summary = follower.train(sims, seed=0, run_dir=run_dir, resume=False)
    require(isinstance(summary, dict), f"{what}: train() returned a {type(summary).__name__}, not a dict")
    require(run_dir.is_dir(), f"{what}: train() wrote no run directory at {run_dir}")

    game = next(s for s in sims if s.kind == "leader").config
    obs = make_vec_sim(game, 2).reset(packed=True)
    _require_actions(follower.actor(seed=0)(obs), (2, game.num_agents), f"{what} after train()")
    # The pipeline reloads a trained follower with load(run_dir), and the strategist builds one with run_dir.
    again = _build("follower", role_id, tiny)
    load = getattr(again, "load", None)
    if not callable(load):
        raise ConformanceError(f"{what} has no load(run_dir)")
    _require_actions(load(run_dir).actor(seed=0)(obs), (2, game.num_agents), f"{what} after load()")
    from_params = _expect(Follower, _build("follower", role_id, tiny, run_dir=str(run_dir)), what)
    _require_actions(from_params.actor(seed=1)(obs), (2, game.num_agents), f"{what} built with run_dir")


def _check_scripted_follower(follower: Any, sims: Any, what: str) -> None:
    """A scripted follower trains nothing (and says so) and acts the same for the same seed."""
    summary = follower.train(sims, seed=0)
    require(isinstance(summary, dict) and summary.get("trained") is False,
            f"{what}: a scripted follower's train() must return a dict with trained=False, got {summary!r}")
    game = next(s for s in sims if s.kind == "leader").config
    obs = make_vec_sim(game, 2).reset(packed=True)
    first = follower.actor(config=game, seed=3)(obs)
    _require_actions(first, (2, game.num_agents), what)
    again = follower.actor(config=game, seed=3)(obs)
    require(bool((first == again).all()), f"{what}: the same seed gave other actions")


def check_leader(role_id: str, *, params: Mapping[str, Any] | None = None) -> None:
    """The leader plays food_d37 with random followers: zones inside the map, the same for the same seed, with
    and without events, and one zone per env when it plays three envs at once."""
    what = f"leader {role_id!r}"
    with_events = _leader_zones(_leader(role_id, params), with_events=True, seed=0)
    without = _leader_zones(_leader(role_id, params), with_events=False, seed=0)
    require(
        _leader_zones(_leader(role_id, params), with_events=False, seed=0) == without,
        f"{what} gave other zones for the same seed",
    )
    if role_id != "none":
        require(any(z is not None for z in with_events + without), f"{what} never shows a zone")
    _check_batched_leader(_leader(role_id, params), what)


def _leader(role_id: str, params: Mapping[str, Any] | None) -> Leader:
    return _expect(Leader, _build("leader", role_id, params), f"leader {role_id!r}")


def _leader_zones(leader: Leader, with_events: bool, seed: int) -> list[Zone | None]:
    """The zones of one food_d37 episode of ``LEADER_FRAMES`` frames, the followers acting at random."""
    game = CrossingConfig()
    leader.reset(FOOD_D37_PROBLEM, seed=seed)
    env = make_vec_sim(game, 1)
    env.reset()
    rng = np.random.default_rng(seed)
    perception, zones = None, []
    for frame in range(LEADER_FRAMES):
        zone = leader.zone(frame, perception)
        _require_zone(zone, f"leader {leader.id!r} at frame {frame}")
        zones.append(zone)
        env.set_target_zone(zone)
        step = env.step(rng.integers(0, NUM_ACTIONS, (1, game.num_agents)))
        if with_events:
            perception = CrossingEvents(**{k: getattr(step.events, k)[0] for k in CrossingEvents.FIELDS})
    return zones


def _check_batched_leader(leader: Leader, what: str) -> None:
    """Three envs side by side (what evaluation and the strategist use): one zone per env."""
    if not hasattr(leader, "zones"):
        return
    game = CrossingConfig()
    leader.reset(FOOD_D37_PROBLEM, num_envs=3, seed=0, env_config=game)
    env = make_vec_sim(game, 3)
    env.reset()
    events = None
    for frame in range(20):
        zones = leader.zones(frame, events)
        require(len(zones) == 3, f"{what} playing 3 envs gave {len(zones)} zones at frame {frame}")
        for e, zone in enumerate(zones):
            _require_zone(zone, f"{what}, env {e} at frame {frame}")
            env.set_target_zone(zone, envs=e)
        events = env.step(np.full((3, game.num_agents), frame % NUM_ACTIONS)).events


def check_strategist(role_id: str, *, params: Mapping[str, Any] | None = None) -> None:
    """The strategist perceives food_d37's goal and chooses the same candidate pair every time; one with a
    ``state_dict`` is rebuilt by id from it and chooses the same pair."""
    what = f"strategist {role_id!r}"
    strategist = _expect(Strategist, _build("strategist", role_id, params), what)
    problem = strategist.perceive(food_d37_world())
    require(isinstance(problem, Problem), f"{what}: perceive() returned a {type(problem).__name__}")
    require(problem.goal == (54, 4), f"{what} perceived the goal {problem.goal}, food_d37's is (54, 4)")
    choice = strategist.choose(problem)
    require(isinstance(choice, PolicyChoice), f"{what}: choose() returned a {type(choice).__name__}")
    require(choice == strategist.choose(problem), f"{what} chose another pair for the same problem")
    pairs = getattr(strategist, "pairs", None)
    if callable(pairs):  # the pipeline's strategists choose among candidate pairs
        require(choice in pairs(), f"{what} chose {choice}, which is not among its pairs()")
    state_dict = getattr(strategist, "state_dict", None)
    if callable(state_dict):  # ... and are stored as {"id", "config"} and rebuilt by id
        data = state_dict()
        rebuilt = _expect(Strategist, make_role("strategist", data["id"], data["config"]), f"{what} rebuilt")
        require(rebuilt.choose(problem) == choice, f"{what} rebuilt from its state_dict chose another pair")


@lru_cache(maxsize=1)
def food_d37_world() -> WorldModel:
    """A complete world model of food_d37 (the drone's sweep), built once per process."""
    from ctma.roles.scouts import DroneScout

    return DroneScout().explore(CrossingConfig(), seed=0)


@lru_cache(maxsize=1)
def _food_d37_sims() -> tuple[SimSpec, ...]:
    from ctma.roles.scouts import DroneScout

    world = food_d37_world()
    return tuple(DroneScout().build_sims(world, define_problem(world)))


def food_d37_sims() -> list[SimSpec]:
    """The drone's sims of food_d37 for the paper's problem, built once per process."""
    return list(_food_d37_sims())


def _build(kind: str, role_id: str, params: Mapping[str, Any] | None, **extra: Any) -> Role:
    return make_role(kind, role_id, {**(params or {}), **extra})


def _expect(base: type[R], role: Role, what: str) -> R:
    """``role`` as an instance of ``base``, or a :class:`ConformanceError` naming what it is instead."""
    if not isinstance(role, base):
        raise ConformanceError(f"{what} built a {type(role).__name__}, not a {base.__name__}")
    return role


def _require_zone(zone: Zone | None, what: str) -> None:
    if zone is None:
        return
    try:
        check_zone(zone, 60, 20, what="zone")
    except ValueError as error:
        raise ConformanceError(f"{what}: {error}") from None


def _require_actions(actions: Any, shape: tuple[int, int], what: str) -> None:
    actions = np.asarray(actions)
    require(actions.shape == shape, f"{what}: actions of shape {actions.shape}, expected {shape}")
    require(np.issubdtype(actions.dtype, np.integer), f"{what}: actions of dtype {actions.dtype}, not integers")
    require(((actions >= 0) & (actions < NUM_ACTIONS)).all(), f"{what}: actions outside 0..{NUM_ACTIONS - 1}")
