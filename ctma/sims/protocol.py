"""The sim protocol: what roles, learners, cultures and evaluation see of a game.

Everything above :mod:`ctma.sims` (the roles, :mod:`ctma.learn`, :mod:`ctma.cultures`, :mod:`ctma.eval`, the
pipeline) talks to a game through the types of this module, never through one game's classes:

* :class:`VecSim` — a batched game: ``E`` envs of ``N`` agents stepped together. ``reset`` and ``step`` return
  observations ``(E, N, ...)``; a step gives rewards ``(E, N)``, the step's *events* and whether the episode
  ended. Each team has a *target zone*, the leader's signal to its followers: ``set_target_zone``.
* :class:`SimStep` and :class:`SimEvents` — a step's result and the per-agent events every game reports
  (``ate`` and ``position``, the ones the metrics and the leaders' perception read). A game adds its own event
  fields; a culture written for that game reads them.
* :class:`GameConfig` — a game's config: the registry id of its batched sim (:attr:`GameConfig.vec_sim_id`),
  its map (``grid``: walls and food, arrays ``[x, y]``), agents, teams and spawn cells, and the shapes a learner
  sizes its networks by: ``observation_layers``, ``view_width`` x ``view_depth`` and ``num_actions``
  (:func:`game_shapes` reads and checks them; each game declares its own, the library has no default).
* :func:`make_vec_sim` — builds a config's batched sim through :mod:`ctma.registry`, so that code above the
  sims never names a game's engine class.
* :class:`SuccessMetric` — what a game counts as its team's success, the number its evaluations and reports
  print beside food per agent (the Crossing's: agents crossed). A game config declares it with a method
  ``success_metric(self) -> SuccessMetric``; :func:`success_metric` reads it (a game that declares none gets
  :data:`FOOD_EATEN`, the protocol's ``ate`` summed over the episode).
* :data:`Actor` — how a policy drives a sim: ``actor(observations) -> actions (E, N) int``.
* Episodes that end early: every episode of a batched sim has the config's ``episode_length``; a game whose
  agents leave play sooner pads their steps with zero observations and rewards, false events and position
  ``(-1, -1)`` until the next reset (:mod:`ctma.sims.pettingzoo` does so for any PettingZoo env).
* Zone rows: an int ``(x, y, w, h)`` row per env (``w = 0``: no zone) is how leaders hand out zones
  (:func:`zone_of_row`, :func:`row_of_zone`).

* The default game — the one a config that names no ``sim`` plays — is the one a plugin declares
  (:func:`set_default_game`, or ``register_game_config(..., default=True)``); this module names none.
* Shapes are checked when a game registers (:func:`register_game_config`, :func:`check_declared_game`): a game
  whose declared shapes, agents, teams, spawns or success metric contradict each other, or its sim's, is refused
  there in one line, not at its first use.

The Crossing (:mod:`ctma.games.crossing`) is one implementation, the default game its plugin declares;
examples/second_game.py is another, with its own rules, observations and events.
"""

from __future__ import annotations

import inspect
import keyword
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ctma import registry

Cell = tuple[int, int]
"""A map cell ``(x, y)``: x the column (0 west), y the row (0 north)."""
Zone = tuple[tuple[int, int], tuple[int, int]]
"""A zone ``((x, y), (w, h))``: its north-west corner and size, in map coordinates."""

Actor = Callable[[np.ndarray], np.ndarray]
"""``actor(observations (E, N, ...)) -> actions (E, N) int``: how a policy drives a batched sim."""


@runtime_checkable
class SimEvents(Protocol):
    """The per-agent events of one step that every game reports (arrays ``(E, N)``, positions ``(E, N, 2)``).

    Attributes:
        ate: Bool: the agent collected food this step (the metrics count these).
        position: Int map ``(x, y)`` of the agent this step, ``(-1, -1)`` while it is out of play.
    """

    ate: np.ndarray
    position: np.ndarray


@runtime_checkable
class SimStep(Protocol):
    """What one step of a batched sim returns.

    Attributes:
        observations: The next observations ``(E, N, ...)``.
        rewards: Float ``(E, N)`` env rewards (a culture adds its own terms on top).
        events: The step's :class:`SimEvents` (and the game's own fields).
        truncated: Whether this step reached the episode length.
    """

    observations: np.ndarray
    rewards: np.ndarray
    events: Any
    truncated: bool


class MapLike(Protocol):
    """A game's map as the roles see it: its size, walls and food, arrays indexed ``[x, y]``."""

    @property
    def width(self) -> int: ...

    @property
    def height(self) -> int: ...

    @property
    def walls(self) -> np.ndarray:
        """Bool ``[x, y]``: wall cells."""
        ...

    @property
    def apples(self) -> np.ndarray:
        """Bool ``[x, y]``: cells that start with food."""
        ...


@runtime_checkable
class GameConfig(Protocol):
    """What the layers above the sims read of a game's config.

    Attributes:
        vec_sim_id: The ``"sim"`` registry id of the game's batched sim (built by :func:`make_vec_sim`).
        grid: The map.
        num_agents: Agents per env.
        num_teams: Teams per env.
        team_of: The team of each agent.
        spawns: The spawn cell of each agent.
        episode_length: Steps per episode.
        observation_layers: Layers of an agent's observation (L >= 1). A sim's ``packed=True`` observations
            are ``(E, N, W, D)`` integers with bit k = layer k (uint8 up to 8 layers, int16 / int32 / int64
            beyond), or the unpacked ``(E, N, L, W, D)`` layers; ``packed=False`` gives the unpacked ones.
        view_width: Cells across an agent's view (W >= 1; the paper's network takes W >= 3).
        view_depth: Cells along an agent's view (D >= 1; the paper's network takes D >= 3).
        num_actions: Actions per agent (A >= 2): a step takes ints ``0..A-1``.
    """

    vec_sim_id: ClassVar[str]

    @property
    def grid(self) -> MapLike: ...

    @property
    def num_agents(self) -> int: ...

    @property
    def num_teams(self) -> int: ...

    @property
    def team_of(self) -> Sequence[int]: ...

    @property
    def spawns(self) -> Sequence[Cell]: ...

    @property
    def episode_length(self) -> int: ...

    @property
    def observation_layers(self) -> int: ...

    @property
    def view_width(self) -> int: ...

    @property
    def view_depth(self) -> int: ...

    @property
    def num_actions(self) -> int: ...


@dataclass(frozen=True)
class GameShapes:
    """The shapes a game declares, as a learner reads them (:func:`game_shapes`).

    Attributes:
        observation_layers: L, layers per observation cell.
        view_width: W, cells across an agent's view.
        view_depth: D, cells along it.
        num_actions: A, actions per agent.
        num_agents: N, agents per env.
        num_teams: Teams per env.
    """

    observation_layers: int
    view_width: int
    view_depth: int
    num_actions: int
    num_agents: int
    num_teams: int


# (attribute, the smallest value a game may declare, what it is): the bounds of :func:`game_shapes`.
_SHAPE_BOUNDS = (
    ("observation_layers", 1, "layers per observation cell"),
    ("view_width", 1, "cells across an agent's view"),
    ("view_depth", 1, "cells along an agent's view"),
    ("num_actions", 2, "actions per agent: a policy needs a choice"),
    ("num_agents", 1, "agents per env"),
    ("num_teams", 1, "teams per env"),
)


def game_shapes(game: Any) -> GameShapes:
    """The shapes ``game`` declares: a :class:`GameConfig`, or a :class:`VecSim` (its own attributes first, then
    its ``config``'s), checked.

    This is how :mod:`ctma.learn` sizes its networks, so a game's plugin declares its shapes on its config and
    overrides nothing in the learner.

    Raises:
        ValueError: In one line naming the game, the attribute and what is allowed, if one is missing, not an
            integer or out of bounds (0 layers, a negative view, 1 action...).
    """
    config = getattr(game, "config", None)
    sources = [game] if config is None else [game, config]
    name = type(config if config is not None else game).__name__
    values: dict[str, int] = {}
    for attribute, low, what in _SHAPE_BOUNDS:
        source = next((s for s in sources if hasattr(s, attribute)), None)
        if source is None:
            raise ValueError(
                f"{name} does not declare {attribute} ({what}): a game config declares observation_layers, "
                "view_width, view_depth and num_actions (see ctma.sims.protocol.GameConfig)"
            )
        value = getattr(source, attribute)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} declares {attribute} = {value!r}: it must be an integer >= {low} ({what})")
        values[attribute] = int(value)
    return GameShapes(**values)


@runtime_checkable
class VecSim(Protocol):
    """A batched game: ``num_envs`` envs of ``num_agents`` agents stepped together.

    Attributes:
        config: The game's config (a :class:`GameConfig`).
        num_envs: E.
        num_agents: N.
        num_teams: Teams per env.
        width: Map columns.
        height: Map rows.
    """

    config: Any
    num_envs: int
    num_agents: int
    num_teams: int
    width: int
    height: int

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        """Start a new episode in every env; return the first observations ``(E, N, ...)`` (for ``packed``, as
        :class:`GameConfig` says: bits of one integer per cell, or the unpacked layers)."""
        ...

    def step(self, actions: np.ndarray, packed: bool = False) -> SimStep:
        """Take one step with int actions ``(E, N)``."""
        ...

    def set_target_zone(
        self, zone: Zone | None, team: int = 0, envs: int | Sequence[int] | np.ndarray | None = None
    ) -> None:
        """Set (or clear) a team's target zone in some envs (``None``: all); it takes effect at the next step."""
        ...

    def target_zone(self, env_index: int = 0, team: int = 0) -> Zone | None:
        """The target zone set for ``team`` in env ``env_index``."""
        ...


def make_vec_sim(config: GameConfig, num_envs: int) -> VecSim:
    """The batched sim of ``config``, built through the registry under ``config.vec_sim_id``.

    Args:
        config: A game config (e.g. a :class:`~ctma.games.crossing.config.CrossingConfig`).
        num_envs: Envs stepped together.

    Raises:
        TypeError: If ``config`` names no batched sim (it has no ``vec_sim_id``).
        KeyError: If the id is not registered (listing the registered sims).
    """
    sim_id = getattr(config, "vec_sim_id", None)
    if not isinstance(sim_id, str):
        raise TypeError(
            f"{type(config).__name__} is not a game config: it names no batched sim (a `vec_sim_id` class "
            "attribute holding a registered 'sim' id)"
        )
    return registry.make("sim", sim_id, num_envs=int(num_envs), config=config)


# ---------------------------------------------------------------------- game configs in other configs

GAME_NAMESPACE = "game"
"""The registry namespace of game config classes, by the id of their batched sim."""
SIM_KEY = "sim"
"""The key naming a game's batched sim in a game config mapping (absent: the default game)."""
DEFAULT_GAME_NAMESPACE = "default-game"
"""The registry namespace holding the one claim of a default game (:func:`set_default_game`), under the id
:data:`DEFAULT_GAME_ID`: making it gives the default game's config class."""
DEFAULT_GAME_ID = "default"


def register_game_config(
    config_class: type, *, description: str = "", override: bool = False, default: bool = False
) -> type:
    """Register a game config class under its ``vec_sim_id``, so configs that hold a game can name it.

    A pipeline, training or sim config holding a game (:data:`ctma.sims.games.AnyGameConfig`) reads
    ``{sim: ID, ...}`` as the game config class registered under ``ID``; without a ``sim`` key, as the default
    game's config (:func:`default_sim_id`).

    The class is checked before it is registered (:func:`check_declared_game`), so a plugin declaring
    inconsistent shapes is refused while it loads, in one line, and registers nothing.

    Args:
        config_class: The game config class (a :class:`GameConfig`).
        description: One line shown by listings and error messages.
        override: Replace a game config registered under the same id.
        default: Also declare this game the default one (:func:`set_default_game`).

    Raises:
        TypeError: If the class has no ``vec_sim_id`` string.
        ValueError: In one line naming the class, its module, the problem and the fix, for declarations that
            contradict each other (:func:`check_declared_game`), or a second plugin's claim of the default.
    """
    sim_id = getattr(config_class, "vec_sim_id", None)
    if not isinstance(sim_id, str):
        raise TypeError(f"{config_class!r} has no `vec_sim_id` class attribute naming its batched sim")
    check_declared_game(config_class)
    if default:
        _claim_default(sim_id, claimant=config_class.__module__)
    registry.register(GAME_NAMESPACE, sim_id, config_class, description=description, override=override)
    return config_class


def set_default_game(sim_id: str) -> None:
    """Declare the game of batched sim ``sim_id`` the default game: the one a config without a ``sim`` key
    plays, :func:`ctma.sims.games.default_game` builds and :func:`default_sim_id` names.

    A game's plugin declares it (the Crossing's does); the library declares none. Declaring the same game again
    is harmless; a second game's claim is refused, naming both, because a config naming no game would then
    depend on which plugin loaded last.

    Args:
        sim_id: The ``vec_sim_id`` of a game config registered (or about to be) with
            :func:`register_game_config`.

    Raises:
        ValueError: In one line naming both games and their plugins, if another game is the default already.
    """
    caller = sys._getframe(1).f_globals.get("__name__", "?")
    _claim_default(str(sim_id), claimant=str(caller))


def _claim_default(sim_id: str, claimant: str) -> None:
    # registered(), not spec(): a lookup imports the plugins, and this runs while one is being imported.
    held = registry.registered(DEFAULT_GAME_NAMESPACE, DEFAULT_GAME_ID)
    if held is not None and held.kwargs["sim_id"] == sim_id:
        return  # the same game again (its plugin imported twice): the first claimant stays the one named
    if held is not None:
        raise ValueError(
            f"two plugins declare the default game: {held.kwargs['sim_id']!r} ({held.description}) and "
            f"{sim_id!r} ({claimant}); keep one set_default_game (or register_game_config(..., default=True)), "
            "and name the other game with `sim: ID` in its configs"
        )
    registry.register(
        DEFAULT_GAME_NAMESPACE,
        DEFAULT_GAME_ID,
        game_config_class,
        description=claimant,
        sim_id=sim_id,
    )


def default_sim_id() -> str:
    """The ``vec_sim_id`` of the default game, the one a plugin declared (:func:`set_default_game`).

    Raises:
        ValueError: In one line listing the registered games and how to pick one, if no plugin declared one.
    """
    try:
        claim = registry.spec(DEFAULT_GAME_NAMESPACE, DEFAULT_GAME_ID)
    except KeyError:
        games = ", ".join(repr(game) for game in registry.ids(GAME_NAMESPACE)) or "none"
        raise ValueError(
            f"no plugin declares a default game (registered games: {games}): name the game with `sim: ID` in "
            "the config, or declare one the default in its plugin with ctma.sims.protocol.set_default_game(ID)"
        ) from None
    return str(claim.kwargs["sim_id"])


def __getattr__(name: str) -> Any:
    # The deprecated literal of the default game: now the one a plugin declares.
    if name == "DEFAULT_SIM":
        warnings.warn(
            "ctma.sims.protocol.DEFAULT_SIM is deprecated: the default game is the one a plugin declares, "
            "ctma.sims.protocol.default_sim_id()",
            DeprecationWarning,
            stacklevel=2,
        )
        return default_sim_id()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def game_config_class(sim_id: str) -> type:
    """The game config class registered for batched sim ``sim_id``.

    Raises:
        KeyError: Listing the registered games.
    """
    return registry.spec(GAME_NAMESPACE, sim_id).entry_point  # type: ignore[return-value]


def as_game_config(value: Any, context: Any = None) -> Any:
    """A game config from an instance (kept) or a mapping (``sim`` picks the class; default the default game,
    :func:`default_sim_id`).

    Args:
        value: The config or its fields.
        context: The pydantic validation context handed on to the class (e.g. the config file's folder).

    Raises:
        ValueError: For a mapping naming an unknown ``sim`` (or none while no game is the default), or a value
            that is neither (pydantic reports it at the field).
    """
    if hasattr(value, "vec_sim_id") and not isinstance(value, type):
        return value
    if isinstance(value, Mapping):
        fields = dict(value)
        sim_id = str(fields.pop(SIM_KEY)) if SIM_KEY in fields else default_sim_id()
        try:
            config_class = game_config_class(sim_id)
        except KeyError as error:
            raise ValueError(str(error.args[0])) from None
        return config_class.model_validate(fields, context=context)  # type: ignore[attr-defined]
    raise ValueError(f"a game config must be a mapping of its fields, got {type(value).__name__}")


# ---------------------------------------------------------------------- the success metric


@dataclass(frozen=True)
class SuccessMetric:
    """What a game counts as its team's success: the number evaluations and reports print beside food per agent.

    A game config declares it with a method ``success_metric(self) -> SuccessMetric`` (read by
    :func:`success_metric`); the episode metrics (:class:`ctma.eval.metrics.EpisodeMetrics`) count it.

    Attributes:
        name: Its short key in results (``"crossed"``, ``"caught"``): a Python identifier.
        label: How reports print it (``"agents crossed"``), lower case: a table's header capitalises it.
        latch: True: each agent counts once per episode, from the first step it holds (an episode's value is a
            count of agents, "of N"); False: its hits are summed over the episode's steps and agents.
        hits: ``hits(events) -> (E, N)`` bool or numbers: where it holds at one step, read from that step's
            events (a latched metric holds where the value is non-zero).

    Example:
        >>> SuccessMetric("caught", "evaders caught", False, lambda events: events.caught)  # doctest: +SKIP
    """

    name: str
    label: str
    latch: bool
    hits: Callable[[Any], np.ndarray]


def _ate(events: Any) -> np.ndarray:
    return np.asarray(events.ate)


FOOD_EATEN = SuccessMetric("ate", "food eaten", False, _ate)
"""The success metric of a game that declares none: ``ate``, the one count every game reports
(:class:`SimEvents`), summed over the episode's steps and agents."""


@dataclass(frozen=True)
class AteInside:
    """``hits``: the agents that eat inside a region this step (``ate`` at a ``position`` inside it).

    Attributes:
        region: The zone ``((x, y), (w, h))``, in map coordinates.
    """

    region: Zone

    def __call__(self, events: Any) -> np.ndarray:
        (rx, ry), (rw, rh) = self.region
        position = np.asarray(events.position)
        x, y = position[..., 0], position[..., 1]
        return np.asarray(events.ate, dtype=bool) & (x >= rx) & (x < rx + rw) & (y >= ry) & (y < ry + rh)


def ate_inside(region: Zone, name: str, label: str) -> SuccessMetric:
    """A latched metric: the agents that ate at least once inside ``region`` in the episode (the Crossing's
    ``crossed``, over its crossed region).

    Raises:
        ValueError: If ``region`` is not ``((x, y), (w, h))`` with ``w, h >= 1``.
    """
    try:
        (x, y), (w, h) = region
    except (TypeError, ValueError):
        raise ValueError(f"region of metric {name!r} must be ((x, y), (w, h)), got {region!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"region {region!r} of metric {name!r} must have width and height >= 1")
    return SuccessMetric(name, label, True, AteInside(((int(x), int(y)), (int(w), int(h)))))


def takes_region(game: Any) -> bool:
    """Whether ``game`` counts its success inside a region the run names: its ``success_metric`` takes a
    ``region`` argument (the Crossing's, the crossed region of the evaluation protocol, training or pipeline
    config)."""
    method = getattr(_metric_source(game), "success_metric", None)
    if not callable(method):
        return False
    try:
        return "region" in inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False


def success_metric(game: Any, region: Zone | None = None) -> SuccessMetric:
    """The success metric ``game`` declares (a :class:`GameConfig`, or a :class:`VecSim` and its ``config``).

    A game declares it with a method ``success_metric(self) -> SuccessMetric``. A game that declares none gets
    :data:`FOOD_EATEN`: ``ate`` summed over the episode, because ``ate`` is the one count the protocol makes
    every game report (:class:`SimEvents`), and summing it, unlike latching, keeps every helping of food a
    game rewards.

    Args:
        game: The game config (or its sim).
        region: The run's region of a region metric (the ``crossed_region`` of an evaluation protocol, a
            training or a pipeline config), handed to a game whose ``success_metric`` takes a ``region``
            argument (:func:`takes_region`; the Crossing's: eating inside it); other games' metrics take none.

    Raises:
        ValueError: In one line naming the game and what is wrong, for a ``success_metric`` that is not a
            method or returns no metric with a ``name`` (an identifier), a ``label`` (text), a bool ``latch``
            and a callable ``hits``.
    """
    source = _metric_source(game)
    game_name = type(source).__name__
    if not hasattr(source, "success_metric"):
        return FOOD_EATEN
    method = source.success_metric
    if not callable(method):
        raise ValueError(
            f"{game_name}.success_metric is a {type(method).__name__}, not a method: declare "
            "`def success_metric(self) -> SuccessMetric` (ctma.sims.protocol.SuccessMetric)"
        )
    metric = method(region=region) if region is not None and takes_region(source) else method()
    problem = _metric_problem(metric)
    if problem is not None:
        raise ValueError(
            f"{game_name}.success_metric() returned {problem}: a SuccessMetric(name, label, latch, hits) takes "
            "an identifier name, a text label, a bool latch and a callable hits(events) -> (E, N)"
        )
    if isinstance(metric, SuccessMetric):
        return metric
    return SuccessMetric(metric.name, metric.label, metric.latch, metric.hits)


def _metric_source(game: Any) -> Any:
    # A sim stands for its config unless it declares the metric itself (as game_shapes reads a sim).
    config = getattr(game, "config", None)
    return config if config is not None and not hasattr(game, "success_metric") else game


def _metric_problem(metric: Any) -> str | None:
    """What is wrong with a declared metric (``None``: nothing)."""
    if not all(hasattr(metric, member) for member in ("name", "label", "latch", "hits")):
        return f"a {type(metric).__name__}, not a success metric"
    name, label, latch = metric.name, metric.label, metric.latch
    if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
        return f"name {name!r}, not an identifier"
    if not isinstance(label, str) or not label.strip():
        return f"label {label!r}, not a text"
    if not isinstance(latch, (bool, np.bool_)):
        return f"latch {latch!r}, not a bool"
    if not callable(metric.hits):
        return f"hits {metric.hits!r}, not callable"
    return None


# ---------------------------------------------------------------------- declarations checked on registering

_SHAPE_NAMES = tuple(attribute for attribute, _, _ in _SHAPE_BOUNDS)


def check_declared_game(config_class: type) -> None:
    """Check what a game config class declares, as :func:`register_game_config` registers it.

    What a game declares is checked against itself where it loads, not where a role, the learner or a report
    first reads it: the config built from its defaults (a class with required fields: only what the class
    itself declares) must hold its shapes (``observation_layers``, ``view_width``, ``view_depth``,
    ``num_actions``, ``num_agents``, ``num_teams``: integers within the bounds of :func:`game_shapes`),
    ``team_of`` a team below ``num_teams`` for each of ``num_agents`` agents, ``spawns`` one cell on its map per
    agent, a ``success_metric`` that :func:`success_metric` accepts; and a registered sim class that declares
    one of those shapes as a class attribute must declare the config's (the learner reads a sim's own
    attribute first, the roles the config's). What a game does not declare is not asked for here (the layer
    that needs it says so); how its sim behaves is :func:`ctma.testing.check_sim`'s to check.

    Raises:
        ValueError: In one line naming the class and its module (the plugin), the problem and the fix.
    """
    problem = _declaration_problem(config_class)
    if problem is not None:
        raise ValueError(f"game config {config_class.__name__} (module {config_class.__module__}) {problem}")


def _declaration_problem(config_class: type) -> str | None:
    """What contradicts itself in a game config class's declarations (``None``: nothing)."""
    try:
        game: Any = config_class()
    except Exception:  # noqa: BLE001 (required fields, or whatever the class raises: built later, by its user)
        game = None
    shapes: dict[str, int] = {}
    for attribute, low, what in _SHAPE_BOUNDS:
        found, value = _declared(config_class, game, attribute)
        if not found:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            return f"declares {attribute} = {value!r}: declare an integer >= {low} ({what})"
        shapes[attribute] = int(value)
    if game is not None:
        for check in (_agents_problem, _metric_declaration_problem):
            problem = check(game, shapes)
            if problem is not None:
                return problem
    return _sim_problem(config_class, shapes)


def _declared(config_class: type, game: Any, attribute: str) -> tuple[bool, Any]:
    """Whether the game (or, without an instance, its class) declares ``attribute``, and its value."""
    if game is not None:
        try:
            return hasattr(game, attribute), getattr(game, attribute, None)
        except Exception as error:  # noqa: BLE001 (a property of the plugin's raising)
            return True, f"<{attribute} raised {type(error).__name__}: {error}>"
    value = inspect.getattr_static(config_class, attribute, None)
    return isinstance(value, (int, np.integer)), value  # a field or property has no value without an instance


def _agents_problem(game: Any, shapes: dict[str, int]) -> str | None:
    """``team_of`` and ``spawns`` against ``num_agents``, ``num_teams`` and the map."""
    agents, teams = shapes.get("num_agents"), shapes.get("num_teams")
    if agents is None:
        return None
    try:
        team_of = [int(team) for team in game.team_of] if hasattr(game, "team_of") else None
        spawns = [tuple(int(v) for v in cell) for cell in game.spawns] if hasattr(game, "spawns") else None
        grid = getattr(game, "grid", None)
    except Exception as error:  # noqa: BLE001 (the plugin's property raised)
        return f"cannot give its agents' teams, spawns or map ({type(error).__name__}: {error}): fix that property"
    if team_of is not None and len(team_of) != agents:
        return (
            f"gives team_of for {len(team_of)} agents and declares num_agents = {agents}: team_of needs one team "
            "per agent"
        )
    if team_of is not None and teams is not None and any(not 0 <= team < teams for team in team_of):
        return f"gives team_of {team_of} with num_teams = {teams}: each agent's team must be in 0..{teams - 1}"
    if spawns is not None and len(spawns) != agents:
        return f"gives {len(spawns)} spawn cells for num_agents = {agents}: spawns needs one cell per agent"
    width, height = getattr(grid, "width", None), getattr(grid, "height", None)
    if spawns is not None and isinstance(width, (int, np.integer)) and isinstance(height, (int, np.integer)):
        off = [cell for cell in spawns if len(cell) != 2 or not (0 <= cell[0] < width and 0 <= cell[1] < height)]
        if off:
            return f"gives spawn cells {off} off its {width}x{height} map: every spawn must lie on the map"
    return None


def _metric_declaration_problem(game: Any, shapes: dict[str, int]) -> str | None:
    """A declared ``success_metric`` that :func:`success_metric` refuses (or that raises)."""
    if not hasattr(game, "success_metric"):
        return None
    try:
        success_metric(game)
    except ValueError as error:
        return f"declares a success metric ctma cannot count: {error}"
    except Exception as error:  # noqa: BLE001 (the plugin's method raised)
        return (
            f"declares a success_metric() that raises {type(error).__name__}: {error} (it must build its metric "
            "from the config's defaults)"
        )
    return None


def _sim_problem(config_class: type, shapes: dict[str, int]) -> str | None:
    """A shape the registered sim's class declares otherwise than the config."""
    sim_id = config_class.vec_sim_id  # type: ignore[attr-defined]
    # registered(), not spec(): a lookup imports the plugins, and this runs while one is being imported.
    held = registry.registered("sim", sim_id)
    entry = getattr(held, "entry_point", None)
    if not isinstance(entry, type):
        return None
    for attribute in _SHAPE_NAMES:
        value = inspect.getattr_static(entry, attribute, None)
        if attribute not in shapes or isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            continue
        if int(value) != shapes[attribute]:
            return (
                f"declares {attribute} = {shapes[attribute]} and its sim {sim_id!r} ({entry.__name__}) declares "
                f"{attribute} = {int(value)}: declare it once, on the config (the learner reads the sim's, the "
                "roles the config's)"
            )
    return None


# ---------------------------------------------------------------------- zone rows


def check_zone(zone: Zone, width: int, height: int, what: str = "zone") -> None:
    """Raise ``ValueError`` unless ``zone`` is a non-empty rectangle inside a width x height map."""
    try:
        (x, y), (w, h) = zone
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be ((x, y), (w, h)), got {zone!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"{what} {zone!r}: width and height must be >= 1")
    if x < 0 or y < 0 or x + w > width or y + h > height:
        raise ValueError(
            f"{what} {zone!r} is outside the {width}x{height} map (cells x..x+w-1 must lie in 0..{width - 1}, "
            f"y..y+h-1 in 0..{height - 1})"
        )


def zone_of_row(row: np.ndarray) -> Zone | None:
    """The zone of one row ``(x, y, w, h)`` of a leader's zone array (``None`` when ``w == 0``)."""
    x, y, w, h = (int(v) for v in row)
    return None if w == 0 else ((x, y), (w, h))


def row_of_zone(zone: Zone | None) -> np.ndarray:
    """The int row ``(x, y, w, h)`` of a zone (all zeros for ``None``)."""
    if zone is None:
        return np.zeros(4, dtype=np.int64)
    (x, y), (w, h) = zone
    return np.array([x, y, w, h], dtype=np.int64)


__all__ = [
    "FOOD_EATEN",
    "Actor",
    "AteInside",
    "Cell",
    "GameConfig",
    "GameShapes",
    "MapLike",
    "SimEvents",
    "SimStep",
    "SuccessMetric",
    "VecSim",
    "Zone",
    "DEFAULT_GAME_ID",
    "DEFAULT_GAME_NAMESPACE",
    "GAME_NAMESPACE",
    "SIM_KEY",
    "as_game_config",
    "ate_inside",
    "check_declared_game",
    "default_sim_id",
    "game_config_class",
    "game_shapes",
    "make_vec_sim",
    "register_game_config",
    "row_of_zone",
    "set_default_game",
    "success_metric",
    "takes_region",
    "zone_of_row",
]
