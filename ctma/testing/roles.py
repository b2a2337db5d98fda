"""Conformance of a role: it builds by id, its config is strict, and it answers the calls of its kind.

Every check plays a *game under test* (a game config of the sim protocol, :mod:`ctma.sims.protocol`) and,
beyond scouts, what a *scout* perceives of it, as the pipeline does: the scout's world model, the problem
:func:`~ctma.roles.world.define_problem` sets from it, and the sims the scout builds. By default the game is
the default sim's (the Crossing on food_d37; :data:`SMALL_GAME` for scouts) and the scout ``"drone"``; a role
written for another game is checked on that game with its scout (``game=..., scout=...``), and no check asks
for a Crossing map or goal.

:func:`check_role` runs :func:`check_role_config` and the behaviour check of the role's kind:

* scouts (:func:`check_scout`) explore the game and build a list of sims, a leader sim of the world model's
  size among them; each sim's game config conforms and its sim runs (built through
  :func:`~ctma.sims.protocol.make_vec_sim`) with its zone schedule;
* followers (:func:`check_follower`) train one tiny episode in the scout's sims into a run directory, and
  their actor (after ``train``, after ``load`` and when built with ``run_dir``) returns valid actions for the
  leader sim;
* leaders (:func:`check_leader`), reset with the problem and the game, give zones on the game's map frame by
  frame, with and without the followers' events (the game's own), the same zones for the same seed, and one
  zone per env when playing several;
* strategists (:func:`check_strategist`) perceive the scout's world model as a
  :class:`~ctma.roles.world.Problem` whose goal lies on the map, and choose a pair among their candidates, the
  same pair every time (also once rebuilt from a ``state_dict``).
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
from ctma.sims.protocol import Zone, default_sim_id, game_config_class, make_vec_sim
from ctma.sims.zones import make_schedule
from ctma.testing.base import ConformanceError, action_count, call, env_row, plugin_call, require
from ctma.testing.games import default_game
from ctma.testing.sims import check_game_config

SMALL_MAP = (
    "......................\n"
    "...OO.......#.........\n"
    "............#....OOO..\n"
    "............#...OOOOO.\n"
    "............#....OOO..\n"
    "......................\n"
    "............#.........\n"
    "............#.........\n"
)
"""A 22 x 8 map with a wall and an opening between a small pile and a rich one, in the default game's map
format (``O`` food, ``#`` wall)."""


@lru_cache(maxsize=1)
def small_game() -> Any:
    """:data:`SMALL_GAME`: the default game (its config class from the registry,
    :func:`~ctma.sims.protocol.default_sim_id`) on :data:`SMALL_MAP` with 4 agents, built once, on first use."""
    return game_config_class(default_sim_id())(map=SMALL_MAP, num_agents=4)


def __getattr__(name: str) -> Any:
    """``SMALL_GAME``: what scouts explore by default, built on first use (through the registry, which loads
    the default game's plugin then)."""
    if name == "SMALL_GAME":
        return small_game()
    raise AttributeError(f"module 'ctma.testing.roles' has no attribute {name!r}")


FOOD_D37_PROBLEM = Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), food_in_goal=13, map_size=(60, 20))
"""The paper's problem: bring the team to the rich pile of food_d37 (what the drone's world model of the default
game sets)."""

DEFAULT_SCOUT = "drone"
"""The scout whose perception of the game the follower, leader and strategist checks use by default."""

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
    scout: str | None = None,
) -> None:
    """Check the role registered under ``kind``/``role_id``: its config, then the behaviour of its kind.

    Args:
        kind: ``"scout"``, ``"follower"``, ``"leader"`` or ``"strategist"``.
        role_id: The registered id.
        params: Config fields the role needs beyond its defaults (for a role that documents required ones).
        workdir: Where a follower writes its tiny training run (default: a temporary folder, removed after).
        game: The game under test (a game config). A scout explores it (default :data:`SMALL_GAME`); the other
            kinds are checked on what ``scout`` perceives of it (default: the default game), so a game needs
            its ``scout`` named with it.
        scout: For followers, leaders and strategists: the id of the scout whose world model and sims of
            ``game`` they are checked with (default :data:`DEFAULT_SCOUT`).

    Raises:
        ConformanceError: Naming the role and what it got wrong.
        ValueError: For an unknown kind, ``scout`` given for a scout, or a ``game`` without a ``scout`` for
            another kind.
    """
    if kind not in ROLE_BASES:
        raise ValueError(f"unknown role kind {kind!r}; allowed: {', '.join(ROLE_KINDS)}")
    if kind == "scout" and scout is not None:
        raise ValueError("scout= names the scout that explores the game for the other kinds, not for a scout")
    if game is not None and scout is None and kind != "scout":
        raise ValueError(
            f"game= is for scouts (the game they explore), not for a {kind} on its own: a {kind} is checked on "
            "what a scout perceives of the game, so name that scout too (scout=ID)"
        )
    check_role_config(kind, role_id, params=params)
    if kind == "scout":
        check_scout(role_id, params=params, game=game)
    elif kind == "follower":
        check_follower(role_id, params=params, workdir=workdir, game=game, scout=scout)
    elif kind == "leader":
        check_leader(role_id, params=params, game=game, scout=scout)
    else:
        check_strategist(role_id, params=params, game=game, scout=scout)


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
    """The scout explores ``game`` (default :data:`SMALL_GAME`) and builds sims, a leader sim of the world
    model's size among them, whose game configs conform and whose sims run with their zone schedules."""
    what = f"scout {role_id!r}"
    scout = _expect(Scout, _build("scout", role_id, params), what)
    game = small_game() if game is None else game
    world = call(f"{what}: explore({type(game).__name__}, seed=0)", scout.explore, game, seed=0)
    require(isinstance(world, WorldModel), f"{what}: explore() returned a {type(world).__name__}, not a WorldModel")
    require(world.known_cells(), f"{what} perceived nothing")
    problem = define_problem(world)
    sims = call(f"{what}: build_sims(world, problem)", scout.build_sims, world, problem)
    require(
        isinstance(sims, list) and sims and all(isinstance(s, SimSpec) for s in sims),
        f"{what}: build_sims() returned {sims!r}, not a non-empty list of SimSpec",
    )
    leader_sims = [s for s in sims if s.kind == "leader"]
    require(leader_sims, f"{what} built no leader sim (kinds built: {', '.join(s.kind for s in sims)})")
    for spec in leader_sims:
        grid = spec.config.grid
        require(
            (grid.width, grid.height) == world.extent(),
            f"{what}: the leader sim {spec.name!r} is {grid.width}x{grid.height}, the world model it perceives "
            f"{world.extent()}",
        )
    for spec in sims:
        _run_sim_spec(spec, f"{what}: its {spec.kind} sim {spec.name!r}")


def _run_sim_spec(spec: SimSpec, what: str) -> None:
    """A sim a scout built: its game config conforms, and two envs play three steps with its zone schedule."""
    with plugin_call(what):
        check_game_config(spec.config)
    grid = spec.config.grid
    schedule = call(f"{what}: its zone schedule", make_schedule, spec.zones, (grid.width, grid.height))
    env = call(f"{what}: make_vec_sim", make_vec_sim, spec.config, 2)
    obs = call(f"{what}: reset()", env.reset, packed=True)
    agents = int(spec.config.num_agents)
    require(
        np.shape(obs)[:2] == (2, agents), f"{what}: observations of shape {np.shape(obs)}, expected (2, {agents}, ...)"
    )
    upto = action_count(env, spec.config)
    for frame in range(3):
        call(
            f"{what}: set_target_zone(the schedule's zone at frame {frame})",
            env.set_target_zone,
            schedule.zone_at(frame),
        )
        step = call(f"{what}: step {frame}", env.step, np.full((2, agents), frame % upto))
        require(np.shape(step.rewards) == (2, agents), f"{what}: rewards of shape {np.shape(step.rewards)}")


def check_follower(
    role_id: str,
    *,
    params: Mapping[str, Any] | None = None,
    workdir: str | Path | None = None,
    game: Any = None,
    scout: str | None = None,
) -> None:
    """The follower trains a tiny episode in the sims ``scout`` builds of ``game`` (default: the drone's of the
    default game) and acts after ``train``, ``load`` and when built with ``run_dir``, with the calls the
    pipeline makes."""
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="ctma-follower-") as folder:
            _check_follower_in(role_id, params, Path(folder), game, scout)
    else:
        _check_follower_in(role_id, params, Path(workdir), game, scout)


def _check_follower_in(
    role_id: str, params: Mapping[str, Any] | None, workdir: Path, game: Any, scout: str | None
) -> None:
    what = f"follower {role_id!r}"
    fields = type(_build("follower", role_id, params)).Config.model_fields
    tiny = {**{k: v for k, v in TINY_BUDGET.items() if k in fields}, **(params or {})}
    follower = _expect(Follower, _build("follower", role_id, tiny), what)
    sims = perceived_sims(game, scout)
    leader_sims = [s for s in sims if s.kind == "leader"]
    require(leader_sims, f"the scout {scout or DEFAULT_SCOUT!r} built no leader sim to act in")
    play = leader_sims[0].config
    from ctma.roles.scripted import ScriptedFollower

    if isinstance(follower, ScriptedFollower):
        _check_scripted_follower(follower, sims, play, what)
        return
    run_dir = workdir / "run"
    # The pipeline's call: train(sims, seed=..., run_dir=..., resume=...).
    summary = call(
        f"{what}: train(sims, seed=0, run_dir=..., resume=False)",
        follower.train,
        sims,
        seed=0,
        run_dir=run_dir,
        resume=False,
    )
    require(isinstance(summary, Mapping), f"{what}: train() returned a {type(summary).__name__}, not a mapping")
    require(run_dir.is_dir(), f"{what}: train() wrote no run directory at {run_dir}")

    env = make_vec_sim(play, 2)
    obs = env.reset(packed=True)
    shape, upto = (2, int(play.num_agents)), action_count(env, play)
    _require_actions(
        call(f"{what}: actor(seed=0) after train()", lambda: follower.actor(seed=0)(obs)),
        shape,
        upto,
        f"{what} after train()",
    )
    # The pipeline reloads a trained follower with load(run_dir), and the strategist builds one with run_dir.
    again = _build("follower", role_id, tiny)
    load = getattr(again, "load", None)
    if not callable(load):
        raise ConformanceError(f"{what} has no load(run_dir)")
    _require_actions(
        call(f"{what}: load(run_dir).actor(seed=0)", lambda: load(run_dir).actor(seed=0)(obs)),
        shape,
        upto,
        f"{what} after load()",
    )
    from_params = _expect(Follower, _build("follower", role_id, tiny, run_dir=str(run_dir)), what)
    _require_actions(
        call(f"{what}: actor(seed=1) built with run_dir", lambda: from_params.actor(seed=1)(obs)),
        shape,
        upto,
        f"{what} built with run_dir",
    )


def _check_scripted_follower(follower: Any, sims: Any, play: Any, what: str) -> None:
    """A scripted follower trains nothing (and says so) and acts the same for the same seed."""
    summary = follower.train(sims, seed=0)
    require(
        isinstance(summary, dict) and summary.get("trained") is False,
        f"{what}: a scripted follower's train() must return a dict with trained=False, got {summary!r}",
    )
    env = make_vec_sim(play, 2)
    obs = env.reset(packed=True)
    shape, upto = (2, int(play.num_agents)), action_count(env, play)
    first = call(f"{what}: actor(config=..., seed=3)", lambda: follower.actor(config=play, seed=3)(obs))
    _require_actions(first, shape, upto, what)
    again = follower.actor(config=play, seed=3)(obs)
    require(bool((np.asarray(first) == np.asarray(again)).all()), f"{what}: the same seed gave other actions")


def check_leader(
    role_id: str, *, params: Mapping[str, Any] | None = None, game: Any = None, scout: str | None = None
) -> None:
    """The leader, reset with the problem of what ``scout`` perceives of ``game`` (default: the drone's of the
    default game) and with the game, plays it with random followers: zones on the map, the same for the same
    seed, with and without the game's events, and one zone per env when it plays three envs at once."""
    what = f"leader {role_id!r}"
    game = default_game() if game is None else game
    problem = define_problem(perceived_world(game, scout))
    for with_events in (False, True):  # the game and the followers' random actions are seeded: same events
        zones = _leader_zones(_leader(role_id, params), game, problem, with_events=with_events, seed=0)
        again = _leader_zones(_leader(role_id, params), game, problem, with_events=with_events, seed=0)
        fed = "fed the same events" if with_events else "without events"
        require(zones == again, f"{what} gave other zones for the same seed ({fed})")
    _check_batched_leader(_leader(role_id, params), game, problem, what)


def _leader(role_id: str, params: Mapping[str, Any] | None) -> Leader:
    return _expect(Leader, _build("leader", role_id, params), f"leader {role_id!r}")


def _leader_zones(leader: Leader, game: Any, problem: Problem, with_events: bool, seed: int) -> list[Zone | None]:
    """The zones of one episode of up to ``LEADER_FRAMES`` frames of ``game``, the followers acting at random,
    through the single-episode interface (``zone(frame, perception)``, one env's events)."""
    what = f"leader {leader.id!r}"
    call(
        f"{what}: reset(problem, num_envs=1, seed={seed}, env_config=game)",
        leader.reset,
        problem,
        num_envs=1,
        seed=seed,
        env_config=game,
    )
    env = make_vec_sim(game, 1)
    env.reset(seed=seed)
    size = (game.grid.width, game.grid.height)
    rng = np.random.default_rng(seed)
    upto = action_count(env, game)
    perception, zones = None, []
    for frame in range(min(LEADER_FRAMES, int(game.episode_length))):
        zone = call(f"{what}: zone({frame}, ...)", leader.zone, frame, perception)
        _require_zone(zone, size, f"{what} at frame {frame}")
        zones.append(zone)
        env.set_target_zone(zone)
        step = env.step(rng.integers(0, upto, (1, int(game.num_agents))))
        if with_events:
            perception = env_row(step.events, 0)
        if step.truncated:
            break
    return zones


def _check_batched_leader(leader: Leader, game: Any, problem: Problem, what: str) -> None:
    """Three envs side by side (what evaluation and the strategist use): one zone per env, fed the game's
    batched events."""
    call(
        f"{what}: reset(problem, num_envs=3, seed=0, env_config=game)",
        leader.reset,
        problem,
        num_envs=3,
        seed=0,
        env_config=game,
    )
    env = make_vec_sim(game, 3)
    env.reset(seed=0)
    size = (game.grid.width, game.grid.height)
    upto = action_count(env, game)
    events = None
    for frame in range(min(20, int(game.episode_length))):
        zones = call(f"{what}: zones({frame}, events) of 3 envs", leader.zones, frame, events)
        require(len(zones) == 3, f"{what} playing 3 envs gave {len(zones)} zones at frame {frame}")
        for e, zone in enumerate(zones):
            _require_zone(zone, size, f"{what}, env {e} at frame {frame}")
            env.set_target_zone(zone, envs=e)
        step = env.step(np.full((3, int(game.num_agents)), frame % upto))
        events = step.events
        if step.truncated:
            break


def check_strategist(
    role_id: str, *, params: Mapping[str, Any] | None = None, game: Any = None, scout: str | None = None
) -> None:
    """The strategist perceives what ``scout`` perceived of ``game`` (default: the drone's world model of the
    default game) as a :class:`~ctma.roles.world.Problem` whose goal and goal zone lie on the map, and chooses
    the same candidate pair every time, among its ``pairs()`` where it has them; one with a ``state_dict`` is
    rebuilt by id from it and chooses the same pair."""
    what = f"strategist {role_id!r}"
    game = default_game() if game is None else game
    strategist = _expect(Strategist, _build("strategist", role_id, params), what)
    problem = call(f"{what}: perceive(world)", strategist.perceive, perceived_world(game, scout))
    require(isinstance(problem, Problem), f"{what}: perceive() returned a {type(problem).__name__}, not a Problem")
    width, height = game.grid.width, game.grid.height
    if problem.goal is not None:
        x, y = problem.goal
        require(
            0 <= x < width and 0 <= y < height,
            f"{what} perceived the goal {problem.goal}, off the {width}x{height} map",
        )
    _require_zone(problem.goal_zone, (width, height), f"{what}: the perceived goal_zone")
    choice = call(f"{what}: choose(problem)", strategist.choose, problem)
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


# ------------------------------------------------------------------------------------------ what a scout saw


def perceived_world(game: Any = None, scout: str | None = None) -> WorldModel:
    """The world model ``scout`` (default :data:`DEFAULT_SCOUT`) perceives of ``game`` (default: the default
    game; that pair is built once per process).

    Raises:
        ConformanceError: If the scout fails on the game or returns no world model.
    """
    if game is None and scout in (None, DEFAULT_SCOUT):
        return food_d37_world()
    game = default_game() if game is None else game
    scout_id = scout or DEFAULT_SCOUT
    explorer = _expect(Scout, make_role("scout", scout_id), f"scout {scout_id!r}")
    world = call(f"scout {scout_id!r}: explore({type(game).__name__}, seed=0)", explorer.explore, game, seed=0)
    require(isinstance(world, WorldModel), f"scout {scout_id!r}: explore() returned a {type(world).__name__}")
    return world


def perceived_sims(game: Any = None, scout: str | None = None) -> list[SimSpec]:
    """The sims ``scout`` builds of what it perceives of ``game``, for the problem it sets (defaults as
    :func:`perceived_world`)."""
    if game is None and scout in (None, DEFAULT_SCOUT):
        return food_d37_sims()
    scout_id = scout or DEFAULT_SCOUT
    world = perceived_world(game, scout_id)
    explorer = _expect(Scout, make_role("scout", scout_id), f"scout {scout_id!r}")
    return list(call(f"scout {scout_id!r}: build_sims()", explorer.build_sims, world, define_problem(world)))


@lru_cache(maxsize=1)
def food_d37_world() -> WorldModel:
    """The drone's world model of the default game (food_d37, complete), built once per process."""
    return _default_scout().explore(default_game(), seed=0)


@lru_cache(maxsize=1)
def _food_d37_sims() -> tuple[SimSpec, ...]:
    world = food_d37_world()
    return tuple(_default_scout().build_sims(world, define_problem(world)))


def _default_scout() -> Scout:
    """The scout :data:`DEFAULT_SCOUT`, built through the registry with its defaults."""
    return _expect(Scout, make_role("scout", DEFAULT_SCOUT), f"scout {DEFAULT_SCOUT!r}")


def food_d37_sims() -> list[SimSpec]:
    """The drone's sims of the default game for the problem it sets, built once per process."""
    return list(_food_d37_sims())


def _build(kind: str, role_id: str, params: Mapping[str, Any] | None, **extra: Any) -> Role:
    return make_role(kind, role_id, {**(params or {}), **extra})


def _expect(base: type[R], role: Role, what: str) -> R:
    """``role`` as an instance of ``base``, or a :class:`ConformanceError` naming what it is instead."""
    if not isinstance(role, base):
        raise ConformanceError(f"{what} built a {type(role).__name__}, not a {base.__name__}")
    return role


def _require_zone(zone: Any, map_size: tuple[int, int], what: str) -> None:
    """``zone`` is ``None`` or ``((x, y), (w, h))``, non-empty and on the ``map_size`` map."""
    if zone is None:
        return
    width, height = map_size
    try:
        (x, y), (w, h) = zone
    except (TypeError, ValueError):
        raise ConformanceError(f"{what}: zone {zone!r} is not ((x, y), (w, h))") from None
    require(w >= 1 and h >= 1, f"{what}: zone {zone!r} is empty (width and height must be >= 1)")
    require(
        x >= 0 and y >= 0 and x + w <= width and y + h <= height,
        f"{what}: zone {zone!r} is outside the {width}x{height} map",
    )


def _require_actions(actions: Any, shape: tuple[int, int], upto: int, what: str) -> None:
    actions = np.asarray(actions)
    require(actions.shape == shape, f"{what}: actions of shape {actions.shape}, expected {shape}")
    require(np.issubdtype(actions.dtype, np.integer), f"{what}: actions of dtype {actions.dtype}, not integers")
    require(((actions >= 0) & (actions < upto)).all(), f"{what}: actions outside 0..{upto - 1}")
