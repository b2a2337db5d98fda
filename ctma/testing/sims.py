"""Conformance of a sim: a game config and a batched sim of the sim protocol, or a PettingZoo env.

What the checks ask of a batched sim is what :mod:`ctma.sims.protocol` documents, and nothing more: it is built
from its game config and an env count through the registry (:func:`~ctma.sims.protocol.make_vec_sim`); it
has the :class:`~ctma.sims.protocol.VecSim` attributes; ``reset`` and ``step`` return observations
``(E, N, ...)`` (where the game declares ``observation_layers``, ``view_width`` and ``view_depth``: its
``(E, N, L, W, D)`` layers, or packed integers ``(E, N, W, D)`` whose bit k is layer k); a step (a
:class:`~ctma.sims.protocol.SimStep`) has float rewards ``(E, N)``, a bool ``truncated`` that turns true when
the game's episode length is reached, and events whose every declared field is per agent (``(E, N, ...)``),
``ate`` (bool) and ``position`` (int ``(E, N, 2)``, on the map or ``(-1, -1)``) among them; target zones are
set and read back per team and env; the same seed and actions give the same steps. The game's *own* event
fields are whatever its events declare; no field of another game is asked for.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ctma import registry
from ctma.sims.protocol import GAME_NAMESPACE, Zone, game_config_class, game_shapes, make_vec_sim
from ctma.testing.base import (
    ConformanceError,
    action_count,
    call,
    event_fields,
    plugin_call,
    require,
    require_equal,
)

UNKNOWN_KEYWORD = "no_such_option_xyz"
VEC_SIM_ATTRIBUTES = ("config", "num_envs", "num_agents", "num_teams", "width", "height")
VEC_SIM_METHODS = ("reset", "step", "set_target_zone", "target_zone")
STEP_ATTRIBUTES = ("observations", "rewards", "events", "truncated")
TRUNCATION_HORIZON = 1000
"""Episodes up to this long are played to their end, to see ``truncated`` turn true at the episode length."""


def check_sim(sim_id: str, *, cycles: int = 50, game: Any = None, num_envs: int = 2) -> None:
    """Check the sim registered under ``sim_id``.

    A sim with a registered game config (:func:`~ctma.sims.protocol.register_game_config`) is a batched sim
    of the protocol: its game config is checked (:func:`check_game_config`) and the sim is built from it as
    the library builds it, ``make_vec_sim(game, num_envs)``, and checked against
    :class:`~ctma.sims.protocol.VecSim` (see the module docstring). Any other sim is built by id from its
    registered defaults, as ``ctma.make(id)`` builds it, and must be a PettingZoo ``ParallelEnv`` (PettingZoo's
    parallel API and seed tests), an ``AECEnv`` (its API test), or a batched sim (checked as above, against its
    own ``config``); an unknown keyword given to it must be a ``ValueError`` naming the keyword.

    Args:
        sim_id: A registered sim id.
        cycles: Steps each interface test plays (a batched sim is played on to the end of an episode of up to
            :data:`TRUNCATION_HORIZON` steps).
        game: The game config a batched sim is built from (default: its config class built with its
            defaults); its ``vec_sim_id`` must be ``sim_id``.
        num_envs: Envs of the batched sim (at least 2: the checks set zones in one env and not another).

    Raises:
        ConformanceError: Naming the sim and what it got wrong (PettingZoo's own tests raise their
            ``AssertionError``).
        ValueError: For ``num_envs < 2``, a ``game`` of another sim, or a game config class with required
            fields and no ``game`` given.
    """
    if num_envs < 2:
        raise ValueError(f"check_sim needs num_envs >= 2, got {num_envs}")
    what = f"sim {sim_id!r}"
    require(registry.spec("sim", sim_id).description, f"{what} has no description: register one")
    if game is not None or sim_id in registry.ids(GAME_NAMESPACE):
        game = _game_of(sim_id, game)
        check_game_config(game)
        check_vec_sim(lambda: make_vec_sim(game, num_envs), game, what=what, cycles=cycles, num_envs=num_envs)
        return
    _check_env_by_id(sim_id, cycles, num_envs)
    _check_rejects_unknown_keyword(sim_id)


def _game_of(sim_id: str, game: Any) -> Any:
    """``game``, checked to name ``sim_id``; or the sim's registered config class built with its defaults."""
    if game is not None:
        named = getattr(game, "vec_sim_id", None)
        if named != sim_id:
            raise ValueError(f"check_sim({sim_id!r}) was given a game config of sim {named!r}")
        return game
    config_class = game_config_class(sim_id)
    try:
        return config_class()
    except Exception as error:  # noqa: BLE001 (pydantic's ValidationError, or whatever the class raises)
        raise ValueError(
            f"check_sim({sim_id!r}): {config_class.__name__}() does not build from its defaults "
            f"({_first_problem(error)}); pass game={config_class.__name__}(...)"
        ) from None


def _first_problem(error: Exception) -> str:
    """One line of what went wrong: pydantic's first field error (``map: Field required``), else the message."""
    errors = getattr(error, "errors", None)
    if callable(errors):
        first = errors()[0]
        return f"{'.'.join(str(part) for part in first['loc'])}: {first['msg']}"
    return str(error).splitlines()[0] if str(error) else type(error).__name__


def check_game_config(game: Any) -> None:
    """Check a game config against :class:`~ctma.sims.protocol.GameConfig`.

    It names a registered batched sim (``vec_sim_id``); its ``grid`` has an int ``width`` and ``height`` and
    bool ``[x, y]`` arrays ``walls`` and ``apples`` of that size; ``num_agents`` and ``num_teams`` are ints
    >= 1; ``team_of`` gives every agent a team below ``num_teams``; ``spawns`` gives every agent a cell on the
    map; ``episode_length`` is an int >= 1; and it declares the shapes a learner sizes its networks by
    (``observation_layers``, ``view_width``, ``view_depth``, ``num_actions``), within the bounds of
    :func:`~ctma.sims.protocol.game_shapes`.

    Raises:
        ConformanceError: Naming the config class and what it got wrong.
    """
    what = f"game config {type(game).__name__}"
    sim_id = getattr(game, "vec_sim_id", None)
    require(isinstance(sim_id, str), f"{what} has no vec_sim_id string naming its batched sim")
    require(sim_id in registry.ids("sim"), f"{what} names the sim {sim_id!r}, which is not registered")
    grid = call(f"{what}.grid", getattr, game, "grid")
    width, height = getattr(grid, "width", None), getattr(grid, "height", None)
    require(_is_count(width) and _is_count(height), f"{what}: grid.width and grid.height must be ints >= 1, "
            f"got {width!r} and {height!r}")
    for layer in ("walls", "apples"):
        cells = np.asarray(getattr(grid, layer, None))
        require(cells.dtype == np.bool_ and cells.shape == (width, height),
                f"{what}: grid.{layer} must be a bool [x, y] array of shape {(width, height)}, "
                f"got {cells.dtype} {cells.shape}")
    agents, teams = getattr(game, "num_agents", None), getattr(game, "num_teams", None)
    require(_is_count(agents), f"{what}: num_agents must be an int >= 1, got {agents!r}")
    require(_is_count(teams), f"{what}: num_teams must be an int >= 1, got {teams!r}")
    agents, teams = int(agents or 0), int(teams or 0)  # counts, checked just above
    team_of = list(call(f"{what}.team_of", getattr, game, "team_of"))
    require(len(team_of) == agents and all(0 <= int(t) < teams for t in team_of),
            f"{what}: team_of must give each of the {agents} agents a team in 0..{teams - 1}, got {team_of}")
    spawns = [tuple(cell) for cell in call(f"{what}.spawns", getattr, game, "spawns")]
    require(len(spawns) == agents, f"{what}: spawns has {len(spawns)} cells for {agents} agents")
    off = [cell for cell in spawns if not (0 <= cell[0] < width and 0 <= cell[1] < height)]
    require(not off, f"{what}: spawn cells {off} are off the {width}x{height} map")
    length = getattr(game, "episode_length", None)
    require(_is_count(length), f"{what}: episode_length must be an int >= 1, got {length!r}")
    try:  # the shapes a learner sizes its networks by, read and bounded as the learner reads them
        game_shapes(game)
    except ValueError as error:
        raise ConformanceError(f"{what}: {error}") from None


def check_vec_sim(
    make: Callable[[], Any], game: Any, *, what: str = "the sim", cycles: int = 50, num_envs: int = 2
) -> None:
    """Check the batched sims that ``make()`` builds (each a fresh one of ``game``, ``num_envs`` envs).

    See the module docstring for what is asked; :func:`check_sim` calls this on a registered sim.

    Raises:
        ConformanceError: Starting with ``what`` and saying what is wrong.
    """
    first, second, zones = (call(f"{what}: building it", make) for _ in range(3))
    _check_attributes(first, game, what, num_envs)
    envs, agents = num_envs, int(game.num_agents)
    shapes = declared_shapes(first, game)
    unpacked = call(f"{what}: reset(seed=0, packed=False)", first.reset, seed=0, packed=False)
    _check_observations(unpacked, (envs, agents), f"{what}: reset(seed=0, packed=False)", shapes, packed=False)
    obs = call(f"{what}: reset(seed=0, packed=True)", first.reset, seed=0, packed=True)
    _check_observations(obs, (envs, agents), f"{what}: reset(seed=0, packed=True)", shapes, packed=True)
    if shapes is not None and obs.ndim == 4:  # bits of one integer per cell: bit k must be layer k
        layers = (obs[:, :, None] >> np.arange(shapes[0])[None, None, :, None, None]) & 1
        require_equal(layers, unpacked, f"{what}: reset(seed=0, packed=True)'s bit k is not layer k of "
                      "reset(seed=0, packed=False)'s observations")
    again = call(f"{what}: reset(seed=0, packed=True)", second.reset, seed=0, packed=True)
    require_equal(obs, again, f"{what}: reset(seed=0) of two sims of one game gave other observations")
    _check_zones(zones, game, what)

    rng = np.random.default_rng(0)
    actions_upto = action_count(first, game)
    length = int(game.episode_length)
    steps = max(cycles, length) if length <= TRUNCATION_HORIZON else cycles
    for frame in range(steps):
        actions = rng.integers(0, actions_upto, (envs, agents))
        packed = frame % 2 == 0
        done = f"{what}: step {frame} after reset"
        step = call(f"{done} (step(actions, packed={packed}))", first.step, actions, packed=packed)
        twin = call(f"{done} (step(actions, packed={packed}))", second.step, actions, packed=packed)
        _check_step(step, (envs, agents), game, done, shapes, packed)
        require(bool(step.truncated) == (frame + 1 >= length),
                f"{done}: truncated is {step.truncated} with episode_length {length}: it must turn true at the "
                "step that reaches the episode length, and not before")
        require_equal(step.observations, twin.observations, f"{done}: the same seed and actions gave other "
                      "observations")
        require_equal(step.rewards, twin.rewards, f"{done}: the same seed and actions gave other rewards")
        for name in event_fields(step.events):
            require_equal(getattr(step.events, name), getattr(twin.events, name),
                          f"{done}: the same seed and actions gave another events.{name}")
        if step.truncated:
            break


def _check_attributes(sim: Any, game: Any, what: str, num_envs: int) -> None:
    """The :class:`~ctma.sims.protocol.VecSim` attributes, consistent with the game it was built from."""
    missing = [name for name in VEC_SIM_ATTRIBUTES if not hasattr(sim, name)]
    missing += [f"{name}()" for name in VEC_SIM_METHODS if not callable(getattr(sim, name, None))]
    require(not missing, f"{what} built a {type(sim).__name__} without {', '.join(missing)} (see VecSim)")
    grid = game.grid
    expected = {"num_envs": num_envs, "num_agents": game.num_agents, "num_teams": game.num_teams,
                "width": grid.width, "height": grid.height}
    for name, value in expected.items():
        require(getattr(sim, name) == value, f"{what}: {name} is {getattr(sim, name)!r}, its game's is {value!r}")


def declared_shapes(sim: Any, game: Any) -> tuple[int, int, int] | None:
    """``(observation_layers, view_width, view_depth)`` where the sim or its game config declares all three
    (:class:`~ctma.sims.protocol.GameConfig`), else ``None`` (then observations are checked as ``(E, N, ...)``
    only)."""
    found = []
    for name in ("observation_layers", "view_width", "view_depth"):
        value: Any = next((getattr(s, name) for s in (sim, game) if hasattr(s, name)), None)
        if not _is_count(value):
            return None
        found.append(int(value))
    return found[0], found[1], found[2]


def _check_observations(
    obs: Any, leading: tuple[int, int], what: str, shapes: tuple[int, int, int] | None = None, packed: bool = True
) -> None:
    """Observations ``(E, N, ...)`` of numbers; with declared shapes ``(L, W, D)``, unpacked ones are
    ``(E, N, L, W, D)`` and packed ones those or integers ``(E, N, W, D)`` below ``2**L``."""
    require(isinstance(obs, np.ndarray), f"{what} returned a {type(obs).__name__}, not a numpy array")
    require(obs.shape[:2] == leading, f"{what}: observations of shape {obs.shape}, expected {leading} + (...)")
    require(np.issubdtype(obs.dtype, np.number) or obs.dtype == np.bool_,
            f"{what}: observations of dtype {obs.dtype}, not numbers")
    if shapes is None:
        return
    layers, width, depth = shapes
    full = (*leading, layers, width, depth)
    if not packed or obs.shape != (*leading, width, depth):
        require(obs.shape == full, f"{what}: observations of shape {obs.shape}; the game declares "
                f"{layers} layers of a {width}x{depth} view: {full}" + ("" if not packed else
                f" unpacked or {(*leading, width, depth)} packed"))
        return
    require(np.issubdtype(obs.dtype, np.integer), f"{what}: packed observations of dtype {obs.dtype}, not integers")
    require(obs.min(initial=0) >= 0 and int(obs.max(initial=0)) < 2**layers,
            f"{what}: packed observations hold {int(obs.max(initial=0))}, beyond the {layers} bits of the layers "
            "the game declares")


def _check_step(
    step: Any, leading: tuple[int, int], game: Any, what: str, shapes: tuple[int, int, int] | None = None,
    packed: bool = True,
) -> None:
    """One :class:`~ctma.sims.protocol.SimStep`: its attributes, shapes and dtypes, and its events."""
    missing = [name for name in STEP_ATTRIBUTES if not hasattr(step, name)]
    require(not missing, f"{what} returned a {type(step).__name__} without {', '.join(missing)} (see SimStep)")
    _check_observations(step.observations, leading, what, shapes, packed)
    rewards = step.rewards
    require(isinstance(rewards, np.ndarray) and rewards.shape == leading and np.issubdtype(rewards.dtype, np.floating),
            f"{what}: rewards must be a float array of shape {leading}, got {_described(rewards)}")
    require(isinstance(step.truncated, (bool, np.bool_)), f"{what}: truncated is a {type(step.truncated).__name__}, "
            "not a bool")
    check_events(step.events, leading, (game.grid.width, game.grid.height), what)


def check_events(events: Any, leading: tuple[int, ...], map_size: tuple[int, int], what: str = "events") -> None:
    """Check one step's events against :class:`~ctma.sims.protocol.SimEvents`.

    Every field the events declare (``FIELDS``, or a dataclass's or named tuple's fields) is a per-agent array
    with the leading shape ``leading`` (``(E, N)``, or ``(N,)`` for one env); ``ate`` is bool; ``position``
    is int ``leading + (2,)``, each cell on the ``map_size`` map or ``(-1, -1)`` (out of play).

    Raises:
        ConformanceError: Starting with ``what``.
    """
    fields = event_fields(events)
    missing = [name for name in ("ate", "position") if name not in fields or not hasattr(events, name)]
    require(not missing, f"{what}: events ({type(events).__name__}) declare no {' or '.join(missing)}: every game "
            f"reports ate and position (see SimEvents); declared: {', '.join(fields) or 'none'}")
    for name in fields:
        value = getattr(events, name, None)
        require(isinstance(value, np.ndarray) and value.shape[: len(leading)] == leading,
                f"{what}: events.{name} must be a per-agent array of shape {leading} + (...), got {_described(value)}")
    require(events.ate.dtype == np.bool_, f"{what}: events.ate must be bool, got {events.ate.dtype}")
    position = events.position
    require(position.shape == (*leading, 2) and np.issubdtype(position.dtype, np.integer),
            f"{what}: events.position must be int of shape {(*leading, 2)}, got {_described(position)}")
    width, height = map_size
    x, y = position[..., 0], position[..., 1]
    out = (x == -1) & (y == -1)
    off = ~out & ((x < 0) | (x >= width) | (y < 0) | (y >= height))
    if off.any():
        cell = tuple(int(v) for v in position[tuple(np.argwhere(off)[0])])
        raise ConformanceError(
            f"{what}: events.position holds {cell}, off the {width}x{height} map (out of play is (-1, -1))"
        )


def _check_zones(sim: Any, game: Any, what: str) -> None:
    """Target zones are set per team and per env (an int, a list, or all) and read back, then cleared."""
    grid = game.grid
    zone: Zone = ((0, 0), (min(2, grid.width), min(2, grid.height)))
    last = sim.num_envs - 1
    call(f"{what}: reset()", sim.reset)
    for team in range(int(game.num_teams)):
        done = f"{what}: set_target_zone({zone}, team={team}"
        call(f"{done}, envs=[{last}])", sim.set_target_zone, zone, team=team, envs=[last])
        require(_zone(sim, last, team, what) == zone and _zone(sim, 0, team, what) != zone,
                f"{done}, envs=[{last}]) must set env {last}'s zone only: target_zone() reads "
                f"{_zone(sim, 0, team, what)} in env 0 and {_zone(sim, last, team, what)} in env {last}")
        call(f"{what}: set_target_zone(None, team={team}, envs={last})", sim.set_target_zone, None, team=team,
             envs=last)
        require(_zone(sim, last, team, what) is None, f"{what}: set_target_zone(None, envs={last}) did not clear "
                f"env {last}'s zone: target_zone() reads {_zone(sim, last, team, what)}")
        call(f"{done})", sim.set_target_zone, zone, team=team)
        read = [_zone(sim, env, team, what) for env in range(sim.num_envs)]
        require(read == [zone] * sim.num_envs, f"{done}) (envs=None: all) left the zones {read}")
    call(f"{what}: step() with target zones set", sim.step,
         np.zeros((sim.num_envs, int(game.num_agents)), dtype=np.int64))
    for team in range(int(game.num_teams)):
        call(f"{what}: set_target_zone(None, team={team})", sim.set_target_zone, None, team=team)
        read = [_zone(sim, env, team, what) for env in range(sim.num_envs)]
        require(read == [None] * sim.num_envs, f"{what}: set_target_zone(None, team={team}) left the zones {read}")


def _zone(sim: Any, env: int, team: int, what: str) -> Zone | None:
    """``sim.target_zone(env, team)`` as plain int tuples (any sequence type reads alike), or ``None``."""
    with plugin_call(f"{what}: target_zone({env}, team={team})"):
        zone = sim.target_zone(env, team=team)
        if zone is None:
            return None
        (x, y), (w, h) = zone
        return (int(x), int(y)), (int(w), int(h))
    raise AssertionError("unreachable")  # pragma: no cover


def _check_env_by_id(sim_id: str, cycles: int, num_envs: int) -> None:
    """A sim without a registered game config, built as ``ctma.make(id)`` builds it."""
    from pettingzoo import AECEnv, ParallelEnv
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

    what = f"sim {sim_id!r}"
    env = call(f"{what}: building it from its registered defaults", registry.make, "sim", sim_id)
    if isinstance(env, ParallelEnv):
        parallel_api_test(env, num_cycles=cycles)
        parallel_seed_test(lambda: registry.make("sim", sim_id), num_cycles=cycles)
    elif isinstance(env, AECEnv):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Observation numpy array is all zeros")
            api_test(env, num_cycles=cycles)
    elif all(hasattr(env, name) for name in ("num_envs", "config", "reset", "step")):
        game = env.config
        check_game_config(game)
        check_vec_sim(lambda: registry.make("sim", sim_id, num_envs=num_envs), game, what=what, cycles=cycles,
                      num_envs=num_envs)
    else:
        raise ConformanceError(
            f"{what} built a {type(env).__name__}: not a PettingZoo env nor a batched sim (see VecSim); a batched "
            "sim registers its game config with register_game_config"
        )


def _check_rejects_unknown_keyword(sim_id: str) -> None:
    """``ctma.make(id, no_such_option=...)`` must say which keyword it does not know."""
    try:
        registry.make("sim", sim_id, **{UNKNOWN_KEYWORD: 1})
    except ValueError as error:
        require(UNKNOWN_KEYWORD in str(error), f"sim {sim_id!r}: the error {error!r} does not name the keyword")
        return
    except TypeError as error:
        raise ConformanceError(
            f"sim {sim_id!r}: an unknown keyword raised TypeError ({error}); raise a ValueError naming it"
        ) from None
    raise ConformanceError(f"sim {sim_id!r} accepted the unknown keyword {UNKNOWN_KEYWORD!r}")


def _is_count(value: Any) -> bool:
    return bool(isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1)


def _described(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"{value.dtype} {value.shape}"
    return type(value).__name__
