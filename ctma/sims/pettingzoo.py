"""Any PettingZoo ``ParallelEnv`` as a batched ctma sim: E copies stepped together (the :class:`VecSim` protocol).

A game from a public package becomes a ctma game with a config class and, where its defaults do not fit, a few
hooks (:class:`PettingZooHooks`)::

    class PursuitConfig(PettingZooGameConfig):
        vec_sim_id: ClassVar[str] = "pursuit-vec-v0"
        hooks: ClassVar[PettingZooHooks] = PettingZooHooks(positions=pursuer_cells, grid=pursuit_map)
        env: str = "pettingzoo.sisl.pursuit_v6:parallel_env"

    register_pettingzoo_game(PursuitConfig)

What the adapter does, and what a game decides through its hooks:

* **Copies and seeds.** :class:`PettingZooVecSim` builds ``num_envs`` envs from the factory ``config.env``
  (``"module:callable"``), or, where the config leaves ``env`` out, from its class's ``factory`` (a callable a
  plugin file names directly, whatever module name it is imported under), with ``config.env_kwargs``.
  ``reset(seed)`` resets copy ``e`` with ``derive_seed(seed, "pettingzoo", e)`` (:func:`ctma.seeding.derive_seed`);
  ``reset()`` without a seed lets each copy's own generator go on; a new sim resets with ``config.seed``. The same
  seed gives the same episodes.
* **Agents** are ``config.agents`` (default: the env's ``possible_agents``, or those :attr:`PettingZooHooks.ours`
  keeps) in that fixed order: agent ``i`` of the arrays is ``agents[i]``. Teams: ``config.teams``, else
  :attr:`PettingZooHooks.teams` (default: agents named ``<team>_<k>`` are grouped by ``<team>``, in order of
  first appearance).
* **An opponent.** The env's agents that are not the learner's (not in ``config.agents``) get no action from the
  learner: with an :attr:`PettingZooHooks.opponent` hook, the sim asks it for theirs before each step, handing it
  copy ``e``'s env, those agents still in play and copy ``e``'s own numpy Generator, seeded on
  ``reset(seed)`` with ``derive_seed(seed, "pettingzoo-opponent", e)`` (so a random opponent replays with the
  env); without one the env gets no action for them.
* **Observations** become the learner's layers through :attr:`PettingZooHooks.layers` (default
  :func:`box_layers`: an ``(H, W, C)`` Box is ``C`` layers of ``W`` cells across (x) by ``H`` along (y)). With
  a :attr:`PettingZooHooks.positions` hook and ``zone_layer`` on, one more layer marks the cells of the
  agent's view that lie in its team's target zone (:func:`zone_layers`; the view is taken as a north-up window
  centred on the agent, as most grid games draw it). Observations are always the unpacked
  ``(E, N, L, W, D)`` layers, for ``packed=True`` too (the protocol allows it; counts do not fit bits).
* **Actions** are ints ``0..A-1``: a ``Discrete(A, start)`` action space takes ``start + a``; other spaces
  need :attr:`PettingZooHooks.actions` and :attr:`PettingZooHooks.num_actions`.
* **Events** (:class:`PettingZooEvents`): ``ate`` (from the game's ``events`` hook, which may take the step's
  actions and rewards as a fourth argument, a :class:`PettingZooStepRecord`; else false), ``position``
  (from ``positions``, else ``(-1, -1)``), ``in_target_zone``, ``active`` (the agent was in play), ``fired``
  (false: the paper's laser cultures read it; a game with a shooting action reports its own) and the game's
  own fields (:attr:`PettingZooHooks.event_fields`).
* **Episodes that end early** are padded (see :mod:`ctma.sims.protocol`, "Episodes that end early"): an agent
  that is no longer among the env's ``agents`` (terminated or truncated), and every agent of a copy whose
  episode ended (no agent left, or all terminated or truncated), gets zero observations, reward 0, false or
  zero events and position ``(-1, -1)`` until ``reset``; ``truncated`` is true from the step that reaches
  ``config.episode_length`` on, for every copy.
* **Refusals.** A space the adapter cannot encode (a continuous or multi-discrete action space, a Dict or
  Tuple observation) is refused when the config is built, in one line naming the hook to write. An env that
  raises while it steps raises :class:`PettingZooEnvError` in one line naming the env, the copy and the step;
  the adapter writes nothing, so a pipeline run stops with every finished step on disk (run it again to resume).
"""

from __future__ import annotations

import importlib
import inspect
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache, partial
from typing import Any, ClassVar

import numpy as np
from pettingzoo import ParallelEnv
from pydantic import Field, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.seeding import derive_seed
from ctma.sims.protocol import FOOD_EATEN, SuccessMetric, Zone, register_game_config

SIM_ID = "pettingzoo-vec-v0"
"""The ``vec_sim_id`` of :class:`PettingZooGameConfig` itself: after ``register_pettingzoo_game(PettingZooGameConfig)``
a YAML names any env the default hooks fit (``game: {sim: pettingzoo-vec-v0, env: "module:callable"}``)."""


class PettingZooEnvError(ValueError):
    """A PettingZoo env raised while the adapter reset or stepped it (one line: the env, the copy, the step)."""


def box_layers(observations: np.ndarray) -> np.ndarray:
    """The default observation hook: agents' ``(H, W, C)`` Box observations ``(N, H, W, C)`` as ``C`` layers of
    ``W`` cells across by ``H`` along, ``(N, C, W, H)`` (layer ``c``, cell ``[x, y]`` = ``obs[y, x, c]``).

    Raises:
        ConfigError: For observations that are not ``(N, H, W, C)``, naming the hook to write.
    """
    if observations.ndim != 4:
        raise ConfigError(
            f"the default observation hook takes (H, W, C) Box observations, got shape {observations.shape[1:]}: "
            "write PettingZooHooks.layers (an agent's observations (N, ...) -> (N, L, W, D) layers)"
        )
    return observations.transpose(0, 3, 2, 1)


def team_by_name(agents: Sequence[str]) -> list[int]:
    """The default team hook: ``<team>_<k>`` agents grouped by ``<team>``, teams numbered in order of first
    appearance (``["red_0", "red_1", "blue_0"]`` -> ``[0, 0, 1]``; ``"pursuer_3"`` -> one team)."""
    names: dict[str, int] = {}
    return [names.setdefault(agent.rsplit("_", 1)[0], len(names)) for agent in agents]


@dataclass(frozen=True)
class PettingZooHooks:
    """What a game adds to the adapter; every hook has a default (``None``: the game offers no such thing).

    Attributes:
        layers: Observations of all agents ``(N, *obs_shape)`` -> layers ``(N, L, W, D)`` (default
            :func:`box_layers`).
        positions: ``positions(env, agents) -> (N, 2)`` int map cells ``(x, y)`` of the agents (an agent out of
            play: ``(-1, -1)``); called after every reset and step. Without it positions are ``(-1, -1)`` and
            no zone can be drawn.
        grid: ``grid(env) -> (walls, food)``, bool ``[x, y]`` arrays of the map (after a reset): the game's map
            the leaders and scouts read. Without it the config has no ``grid`` (roles that need one refuse it).
        snapshot: ``snapshot(env)`` before each step; what it returns is handed to ``events`` (what the
            events of a step need from the state before it).
        events: ``events(env, agents, before) -> {field: (N,) array}``: the game's per-agent events of a step
            (``ate`` among them, if the game has something to count as eaten). A hook that takes a fourth
            argument, ``events(env, agents, before, step)``, is handed the step's :class:`PettingZooStepRecord`
            (the actions sent, the rewards and ends the env returned).
        event_fields: The fields ``events`` returns besides ``ate``, each with its numpy dtype (declared so that
            padded steps have them too).
        success: The game's success metric (default: ``ate``, summed over steps).
        teams: ``teams(agents) -> team index per agent`` (default :func:`team_by_name`).
        actions: ``actions(agent, a) -> the env's action`` for an int choice ``a`` (needed for an action space
            that is not Discrete; with it declare ``num_actions``).
        num_actions: Actions per agent when ``actions`` maps them (default: the Discrete space's ``n``).
        zone_layer: Add the target-zone layer to observations (needs ``positions``).
        opponent: ``opponent(env, others, rng) -> {agent: the env's action}``: the actions of the env's agents
            that are not the learner's (``others``: those of them in play now), asked before every step; ``rng``
            is the copy's own numpy Generator (seeded from the copy's reset seed). Without it those agents get
            no action.
        ours: ``ours(possible_agents) -> the learner's agents`` when the config names none (default: all).
    """

    layers: Callable[[np.ndarray], np.ndarray] = box_layers
    positions: Callable[[Any, Sequence[str]], np.ndarray] | None = None
    grid: Callable[[Any], tuple[np.ndarray, np.ndarray]] | None = None
    snapshot: Callable[[Any], Any] | None = None
    events: Callable[[Any, Sequence[str], Any], Mapping[str, np.ndarray]] | None = None
    event_fields: Mapping[str, Any] = field(default_factory=dict)
    success: SuccessMetric = FOOD_EATEN
    teams: Callable[[Sequence[str]], Sequence[int]] = team_by_name
    actions: Callable[[str, int], Any] | None = None
    num_actions: int | None = None
    zone_layer: bool = True
    opponent: Callable[[Any, Sequence[str], np.random.Generator], Mapping[str, Any]] | None = None
    ours: Callable[[Sequence[str]], Sequence[str]] | None = None


@dataclass(frozen=True)
class PettingZooStepRecord:
    """What one copy's step sent and got back, for an events hook that takes it (its fourth argument).

    Attributes:
        actions: Int ``(N,)``: the learner's choice ``0..A-1`` per agent, ``-1`` for an agent not in play.
        sent: Every action the env was given, by agent (the learner's as the env's actions, the opponent's).
        rewards: Float ``(N,)``: the env's reward per agent (0 for one it gave none).
        terminated: Bool ``(N,)``: the env terminated the agent at this step.
        truncated: Bool ``(N,)``: the env truncated the agent at this step.
        env_rewards: The env's rewards of every agent it rewarded, the opponent's included.
    """

    actions: np.ndarray
    sent: Mapping[str, Any]
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    env_rewards: Mapping[str, float]


def takes_step_record(events: Callable[..., Any]) -> bool:
    """Whether an events hook takes the step's :class:`PettingZooStepRecord` (a fourth positional argument)."""
    try:
        parameters = list(inspect.signature(events).parameters.values())
    except (TypeError, ValueError):  # a callable without a signature: the three-argument form
        return False
    if any(p.kind is p.VAR_POSITIONAL for p in parameters):
        return True
    positional = [p for p in parameters if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return len(positional) >= 4


BASE_FIELDS = ("ate", "position", "in_target_zone", "active", "fired")
"""The event fields every adapted game reports (its own follow)."""


class PettingZooEvents:
    """The per-agent events of one step of a :class:`PettingZooVecSim`: arrays ``(E, N)``, ``position``
    ``(E, N, 2)``; ``FIELDS`` names them all (:data:`BASE_FIELDS`, then the game's own)."""

    def __init__(self, fields: Mapping[str, np.ndarray]) -> None:
        self.FIELDS: tuple[str, ...] = tuple(fields)
        self.__dict__.update(fields)

    def __getattr__(self, name: str) -> Any:  # only for names not set: say which fields there are
        raise AttributeError(f"the events have no field {name!r}; they have: {', '.join(self.FIELDS)}")


@dataclass
class PettingZooStep:
    """What :meth:`PettingZooVecSim.step` returns (a :class:`~ctma.sims.protocol.SimStep`)."""

    observations: np.ndarray
    rewards: np.ndarray
    events: PettingZooEvents
    truncated: bool


@dataclass(frozen=True)
class PettingZooMap:
    """A game's map (the protocol's ``MapLike``), arrays ``[x, y]``."""

    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray

    def inside(self, x: int, y: int) -> bool:
        """Whether (x, y) lies on the map."""
        return 0 <= x < self.width and 0 <= y < self.height


@dataclass(frozen=True)
class EnvFacts:
    """What a probe env tells of a game (:func:`probe`): its agents, shapes, map and first positions."""

    name: str
    agents: tuple[str, ...]
    layer_shape: tuple[int, int, int]
    dtype: np.dtype
    num_actions: int
    action_starts: tuple[int, ...]
    grid: PettingZooMap | None
    spawns: tuple[tuple[int, int], ...]


def load_factory(path: str) -> Callable[..., Any]:
    """The env factory a ``"module:callable"`` names.

    Raises:
        ConfigError: For a malformed path, a module that does not import (naming it) or a missing callable.
    """
    module_name, _, attribute = path.partition(":")
    if not module_name or not attribute:
        raise ConfigError(
            f"env must be 'module:callable' (e.g. 'pettingzoo.sisl.pursuit_v6:parallel_env'), got {path!r}"
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        # The adapter names no game: which package (or project extra) provides the env is the plugin's to say.
        raise ConfigError(
            f"env {path!r} does not import ({error}): install the package that provides {module_name!r}"
        ) from None
    factory = getattr(module, attribute, None)
    if not callable(factory):
        raise ConfigError(f"env {path!r}: module {module_name!r} has no callable {attribute!r}")
    return factory


def make_env(path: str | Callable[..., Any], kwargs: Mapping[str, Any]) -> Any:
    """One env of the factory ``path`` (``"module:callable"``, or the callable itself) with ``kwargs`` (a
    ``TypeError`` on a keyword is a one-line refusal)."""
    factory = path if callable(path) else load_factory(path)
    try:
        return factory(**dict(kwargs))
    except TypeError as error:
        raise ConfigError(f"env {factory_name(path)!r} refused env_kwargs {dict(kwargs)}: {error}") from None


def factory_name(path: str | Callable[..., Any]) -> str:
    """How messages name an env factory: its ``"module:callable"``, or the callable's qualified name."""
    return path if isinstance(path, str) else str(getattr(path, "__qualname__", repr(path)))


def config_factory(config_class: type, env: str | None) -> str | Callable[..., Any]:
    """The env factory of a config: its ``env`` when set, else its class's ``factory``.

    Raises:
        ConfigError: When neither is set.
    """
    if env is not None:
        return env
    factory = getattr(config_class, "factory", None)
    if factory is None:
        raise ConfigError(
            f"{config_class.__name__} needs env, the ParallelEnv factory 'module:callable' (e.g. "
            "'pettingzoo.sisl.pursuit_v6:parallel_env'), or a `factory` class attribute on the config class"
        )
    return factory


def env_name(env: Any) -> str:
    """How messages name an env: its metadata's ``name``, else its class."""
    return str(getattr(env, "metadata", {}).get("name") or type(env).__name__)


def _action_facts(name: str, agents: Sequence[str], env: Any, hooks: PettingZooHooks) -> tuple[int, tuple[int, ...]]:
    """(actions per agent, each agent's Discrete start), or a one-line refusal naming the hook to write."""
    if hooks.actions is not None:
        if hooks.num_actions is None or hooks.num_actions < 2:
            raise ConfigError(f"env {name!r}: an actions hook needs PettingZooHooks.num_actions >= 2")
        return hooks.num_actions, (0,) * len(agents)
    sizes, starts = [], []
    for agent in agents:
        space = env.action_space(agent)
        if type(space).__name__ != "Discrete":
            raise ConfigError(
                f"env {name!r}: agent {agent!r} has a {space} action space, the adapter steps Discrete actions: "
                "write PettingZooHooks.actions (int choice -> the env's action) and set PettingZooHooks.num_actions"
            )
        sizes.append(int(space.n))
        starts.append(int(space.start))
    if len(set(sizes)) != 1:
        raise ConfigError(
            f"env {name!r}: agents have {sorted(set(sizes))} actions each, the adapter needs one count: write "
            "PettingZooHooks.actions and set PettingZooHooks.num_actions"
        )
    return sizes[0], tuple(starts)


def _check_observation_spaces(name: str, agents: Sequence[str], env: Any, hooks: PettingZooHooks) -> None:
    """Refuse Dict/Tuple (and other non-Box) observations for the default hook, in one line."""
    if hooks.layers is not box_layers:
        return
    for agent in agents:
        space = env.observation_space(agent)
        if type(space).__name__ != "Box" or len(space.shape) != 3:
            raise ConfigError(
                f"env {name!r}: agent {agent!r} observes {space}, the default observation hook takes an (H, W, C) "
                "Box: write PettingZooHooks.layers (observations (N, ...) -> (N, L, W, D) layers)"
            )


def stack(observations: Mapping[str, Any], agents: Sequence[str]) -> np.ndarray:
    """The agents' observations as one ``(N, ...)`` array in ``agents``' order."""
    return np.stack([np.asarray(observations[a]) for a in agents])


def probe(config: PettingZooGameConfig) -> EnvFacts:
    """What a probe env of ``config`` (reset with ``config.seed``) tells: agents, shapes, map, spawns (cached
    per config class and fields)."""
    return _probe(
        type(config),
        config.env,
        json.dumps(config.env_kwargs, sort_keys=True, default=repr),
        tuple(config.agents or ()),
        config.seed,
    )


@lru_cache(maxsize=64)
def _probe(cls: type, path: str | None, kwargs_json: str, agents: tuple[str, ...], seed: int) -> EnvFacts:
    hooks: PettingZooHooks = cls.hooks  # type: ignore[attr-defined]
    env = make_env(config_factory(cls, path), json.loads(kwargs_json))
    name = env_name(env)
    ours = tuple(hooks.ours(tuple(env.possible_agents))) if hooks.ours is not None else ()
    order = agents or ours or tuple(env.possible_agents)
    unknown = [a for a in order if a not in env.possible_agents]
    if unknown:
        raise ConfigError(f"env {name!r} has no agents {unknown}; its agents: {list(env.possible_agents)}")
    _check_observation_spaces(name, order, env, hooks)
    num_actions, starts = _action_facts(name, order, env, hooks)
    observations, _ = env.reset(seed=derive_seed(seed, "pettingzoo", 0))
    layers = np.asarray(hooks.layers(stack(observations, order)))
    if layers.ndim != 4 or layers.shape[0] != len(order):
        raise ConfigError(f"env {name!r}: the layers hook returned {layers.shape}, expected (N, L, W, D)")
    grid = None
    if hooks.grid is not None:
        walls, food = (np.asarray(a, dtype=bool) for a in hooks.grid(env))
        grid = PettingZooMap(int(walls.shape[0]), int(walls.shape[1]), walls, food)
    spawns = hooks.positions(env, order) if hooks.positions is not None else np.full((len(order), 2), -1)
    env.close()
    zone = 1 if hooks.zone_layer and hooks.positions is not None else 0
    shape = (int(layers.shape[1]) + zone, int(layers.shape[2]), int(layers.shape[3]))
    cells = tuple((int(x), int(y)) for x, y in np.asarray(spawns))
    return EnvFacts(name, order, shape, layers.dtype, num_actions, starts, grid, cells)


class PettingZooGameConfig(StrictModel):
    """A PettingZoo game as a ctma game (the :class:`~ctma.sims.protocol.GameConfig` of its batched sim).

    A game subclasses it with its own ``vec_sim_id``, ``hooks`` and defaults, and registers both with
    :func:`register_pettingzoo_game`; ``"pettingzoo-vec-v0"`` is this class, for any env the default hooks fit.
    The shapes (``observation_layers``, ``view_width``, ``view_depth``, ``num_actions``), the agents, teams,
    map and spawn cells are read from a probe env, which is why a bad env is refused when the config is built.
    """

    vec_sim_id: ClassVar[str] = SIM_ID
    hooks: ClassVar[PettingZooHooks] = PettingZooHooks()
    factory: ClassVar[Callable[..., Any] | None] = None
    """The env factory where ``env`` is not given: a callable the config's own module names (a plugin loaded by
    path cannot name itself in a ``"module:callable"``)."""

    env: str | None = Field(
        None, description="the ParallelEnv factory, 'module:callable' (default: the config class's factory)"
    )
    env_kwargs: dict[str, Any] = Field(default_factory=dict, description="keyword arguments of the factory")
    episode_length: int = Field(
        500, ge=1, le=1_000_000, description="steps per episode (an env ending earlier is padded)"
    )
    seed: int = Field(0, ge=0, description="the seed a new sim's copies are first reset with")
    agents: list[str] | None = Field(None, description="the agents, in order (default: the env's possible_agents)")
    teams: list[int] | None = Field(None, description="team index per agent (default: the hooks' teams)")

    @model_validator(mode="after")
    def _probed(self) -> PettingZooGameConfig:
        config_factory(type(self), self.env)  # one of the two is set
        facts = probe(self)
        if self.teams is not None and (len(self.teams) != len(facts.agents) or min(self.teams, default=0) < 0):
            raise ValueError(
                f"teams must hold a team index >= 0 for each of the {len(facts.agents)} agents, got {self.teams}"
            )
        return self

    @property
    def facts(self) -> EnvFacts:
        """What the probe env told (:func:`probe`)."""
        return probe(self)

    @property
    def grid(self) -> PettingZooMap:
        """The map the grid hook reads (an ``AttributeError`` for a game without one: it offers no ``grid``)."""
        grid = self.facts.grid
        if grid is None:
            raise AttributeError(f"{type(self).__name__} has no map: its hooks have no grid")
        return grid

    @property
    def map(self) -> str:
        """The map as text, one row per line (``#`` wall, ``O`` food, ``.`` floor), as map-based games name
        theirs (followers train together only in sims of one map); without a grid, the env and its kwargs."""
        grid = self.facts.grid
        if grid is None:
            kwargs = json.dumps(self.env_kwargs, sort_keys=True, default=repr)
            return f"{factory_name(config_factory(type(self), self.env))} {kwargs}"
        chars = np.where(grid.walls, "#", np.where(grid.apples, "O", "."))
        return "\n".join("".join(chars[:, y]) for y in range(grid.height)) + "\n"

    @property
    def agent_names(self) -> tuple[str, ...]:
        """The agents in array order."""
        return self.facts.agents

    @property
    def num_agents(self) -> int:
        """Agents per env."""
        return len(self.facts.agents)

    @property
    def team_of(self) -> list[int]:
        """The team of each agent."""
        return list(self.teams) if self.teams is not None else [int(t) for t in self.hooks.teams(self.facts.agents)]

    @property
    def num_teams(self) -> int:
        """Teams per env."""
        return max(self.team_of) + 1

    @property
    def spawns(self) -> list[tuple[int, int]]:
        """Each agent's cell after the probe's reset (many PettingZoo games spawn at random)."""
        return list(self.facts.spawns)

    @property
    def observation_layers(self) -> int:
        """L: the hook's layers, plus the target-zone layer."""
        return self.facts.layer_shape[0]

    @property
    def view_width(self) -> int:
        """W: cells across a view."""
        return self.facts.layer_shape[1]

    @property
    def view_depth(self) -> int:
        """D: cells along a view."""
        return self.facts.layer_shape[2]

    @property
    def num_actions(self) -> int:
        """A: actions per agent."""
        return self.facts.num_actions

    def success_metric(self) -> SuccessMetric:
        """The game's success metric (:attr:`PettingZooHooks.success`)."""
        return self.hooks.success


def view_cells(position: Sequence[int], width: int, depth: int) -> np.ndarray:
    """Int ``(W, D, 2)``: the map cell ``(x, y)`` of each cell of a north-up view centred on ``position`` (the
    layout :func:`zone_layers` draws and :func:`box_layers` gives): view cell ``[i, j]`` is
    ``(x - W // 2 + i, y - D // 2 + j)``; cells beyond the map's edge lie off it."""
    x, y = (int(v) for v in position)
    xs, ys = np.meshgrid(x - width // 2 + np.arange(width), y - depth // 2 + np.arange(depth), indexing="ij")
    return np.stack([xs, ys], axis=-1)


def zone_layers(positions: np.ndarray, zones: np.ndarray, width: int, depth: int) -> np.ndarray:
    """Bool ``(N, W, D)``: which cells of each agent's north-up view centred on it lie in its zone.

    Args:
        positions: Int ``(N, 2)`` agent cells (``(-1, -1)``: out of play, nothing drawn).
        zones: Int ``(N, 4)`` rows ``(x, y, w, h)`` of each agent's team zone (``w = 0``: none).
        width: W, view cells along x (cell ``i`` is ``x - W // 2 + i``).
        depth: D, view cells along y.
    """
    xs = positions[:, 0, None] - width // 2 + np.arange(width)  # (N, W)
    ys = positions[:, 1, None] - depth // 2 + np.arange(depth)
    x0, y0, w, h = (zones[:, k, None] for k in range(4))
    in_x = (xs >= x0) & (xs < x0 + w) & (w > 0) & (positions[:, :1] >= 0)
    in_y = (ys >= y0) & (ys < y0 + h)
    return in_x[:, :, None] & in_y[:, None, :]


class PettingZooVecSim:
    """``num_envs`` copies of a PettingZoo ``ParallelEnv`` stepped together (a :class:`~ctma.sims.protocol.VecSim`).

    Args:
        num_envs: E, the copies.
        config: The game (:class:`PettingZooGameConfig` or a subclass; its class's ``hooks`` are used).
    """

    def __init__(self, num_envs: int, config: PettingZooGameConfig) -> None:
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        self.config = config
        self.hooks = type(config).hooks
        self.facts = config.facts
        self.agents = self.facts.agents
        self.num_envs = int(num_envs)
        self.num_agents = len(self.agents)
        self.team_of = np.asarray(config.team_of, dtype=np.int64)
        self.num_teams = int(self.team_of.max()) + 1
        grid = self.facts.grid
        self.width, self.height = (grid.width, grid.height) if grid is not None else (0, 0)
        factory = config_factory(type(config), config.env)
        self.envs = [make_env(factory, config.env_kwargs) for _ in range(self.num_envs)]
        self.name = env_name(self.envs[0])
        self._with_step = self.hooks.events is not None and takes_step_record(self.hooks.events)
        self._ours = frozenset(self.agents)
        self._opponent_rngs = [
            np.random.default_rng(derive_seed(config.seed, "pettingzoo-opponent", e)) for e in range(self.num_envs)
        ]
        self._zones = np.zeros((self.num_envs, self.num_teams, 4), dtype=np.int64)
        self._fields = {"ate": np.dtype(bool), **{k: np.dtype(v) for k, v in self.hooks.event_fields.items()}}
        self.reset(seed=config.seed)

    # ------------------------------------------------------------------------------------------ episodes

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        """Reset every copy (copy ``e`` with ``derive_seed(seed, "pettingzoo", e)``; no seed: each copy's generator
        goes on) and return the first observations ``(E, N, L, W, D)``."""
        del packed  # always the unpacked layers
        L, W, D = self.facts.layer_shape
        self.frame = 0
        self._obs = np.zeros((self.num_envs, self.num_agents, L, W, D), dtype=self.facts.dtype)
        self._positions = np.full((self.num_envs, self.num_agents, 2), -1, dtype=np.int64)
        self._alive = np.ones((self.num_envs, self.num_agents), dtype=bool)
        for e, env in enumerate(self.envs):
            copy_seed = None if seed is None else derive_seed(seed, "pettingzoo", e)
            if seed is not None:  # the opponent replays with the env: its generator restarts from the copy's seed
                self._opponent_rngs[e] = np.random.default_rng(derive_seed(seed, "pettingzoo-opponent", e))
            observations, _ = self._call(e, "reset", partial(env.reset, seed=copy_seed))
            self._observe(e, observations)
            self._alive[e] = [a in env.agents for a in self.agents]
        return self._observation_array()

    def step(self, actions: np.ndarray, packed: bool = False) -> PettingZooStep:
        """Step every copy whose episode goes on with int actions ``(E, N)``; pad the others (module docstring)."""
        del packed
        actions = np.asarray(actions)
        A = self.facts.num_actions
        if actions.shape != (self.num_envs, self.num_agents) or actions.min() < 0 or actions.max() >= A:
            raise ValueError(
                f"actions must be ints 0..{A - 1} of shape {(self.num_envs, self.num_agents)}, got "
                f"{actions.dtype} {actions.shape}"
            )
        E, N = self.num_envs, self.num_agents
        rewards = np.zeros((E, N), dtype=np.float32)
        fields = {name: np.zeros((E, N), dtype=dtype) for name, dtype in self._fields.items()}
        active = self._alive.copy()  # the agents that act at this step
        for e, env in enumerate(self.envs):
            if not active[e].any():  # the episode ended: padding until reset
                self._obs[e], self._positions[e] = 0, -1
                continue
            before = self.hooks.snapshot(env) if self.hooks.snapshot is not None else None
            step = {a: self._action(i, int(actions[e, i])) for i, a in enumerate(self.agents) if active[e, i]}
            step.update(self._opponent_actions(e))
            observations, reward, terminated, truncated, _ = self._call(e, "step", partial(env.step, step))
            rewards[e] = [reward.get(a, 0.0) for a in self.agents]
            if self.hooks.events is not None:
                extra: tuple[PettingZooStepRecord, ...] = ()
                if self._with_step:
                    extra = (self._record(actions[e], active[e], step, rewards[e], reward, terminated, truncated),)
                for name, value in self.hooks.events(env, self.agents, before, *extra).items():
                    if name not in fields:
                        raise ValueError(
                            f"the events hook of {type(self.config).__name__} returned field {name!r}, which "
                            f"PettingZooHooks.event_fields does not declare (it declares: {', '.join(fields)})"
                        )
                    fields[name][e] = value
            self._observe(e, observations)
            done = {a for a in self.agents if terminated.get(a, False) or truncated.get(a, False)}
            self._alive[e] = [a in env.agents and a not in done for a in self.agents]
        self.frame += 1
        positions = np.where(active[..., None], self._positions, -1)
        events = PettingZooEvents(
            {
                "ate": fields.pop("ate") & active,
                "position": positions,
                "in_target_zone": self._in_zone(positions),
                "active": active,
                "fired": np.zeros((E, N), dtype=bool),
                **{name: np.where(active, value, np.zeros_like(value)) for name, value in fields.items()},
            }
        )
        rewards[~active] = 0.0
        return PettingZooStep(self._observation_array(), rewards, events, self.frame >= self.config.episode_length)

    # ------------------------------------------------------------------------------------------ zones

    def set_target_zone(self, zone: Zone | None, team: int = 0, envs: Any = None) -> None:
        """Set (or clear) ``team``'s zone in some copies (``None``: all); it is drawn from the next observation."""
        if not 0 <= team < self.num_teams:
            raise ValueError(f"team must be 0..{self.num_teams - 1}, got {team}")
        row = np.zeros(4, dtype=np.int64)
        if zone is not None:
            (x, y), (w, h) = zone
            if w < 1 or h < 1 or x < 0 or y < 0 or x + w > self.width or y + h > self.height:
                raise ValueError(f"target zone {zone} does not lie on the {self.width}x{self.height} map")
            row[:] = (x, y, w, h)
        self._zones[slice(None) if envs is None else envs, team] = row

    def target_zone(self, env_index: int = 0, team: int = 0) -> Zone | None:
        """The zone set for ``team`` in copy ``env_index``."""
        x, y, w, h = (int(v) for v in self._zones[env_index, team])
        return None if w == 0 else ((x, y), (w, h))

    @property
    def positions(self) -> np.ndarray:
        """Int ``(E, N, 2)`` map cells of the agents now (``(-1, -1)``: out of play, or no positions hook)."""
        return self._positions.copy()

    def close(self) -> None:
        """Close every copy."""
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------------------------------ internals

    def _call(self, e: int, what: str, call: Callable[[], Any]) -> Any:
        try:
            return call()
        except Exception as error:  # noqa: BLE001 - the env's failure, reported in one line
            message = str(error).splitlines()[0] if str(error) else ""
            raise PettingZooEnvError(
                f"pettingzoo env {self.name!r} raised in {what} at step {self.frame} of copy {e}: "
                f"{type(error).__name__}: {message} (nothing was written; fix the env and run again to resume)"
            ) from error

    def _opponent_actions(self, e: int) -> dict[str, Any]:
        """The opponent hook's actions for copy ``e``'s agents in play that are not the learner's."""
        if self.hooks.opponent is None:
            return {}
        others = [a for a in self.envs[e].agents if a not in self._ours]
        if not others:
            return {}
        chosen = self._call(e, "opponent", partial(self.hooks.opponent, self.envs[e], others, self._opponent_rngs[e]))
        unknown = sorted(set(chosen) - set(others))
        if unknown:
            raise ValueError(
                f"the opponent hook of {type(self.config).__name__} gave actions for {unknown}, which are not the "
                f"env's other agents in play ({', '.join(others)})"
            )
        return dict(chosen)

    def _record(
        self,
        actions: np.ndarray,
        active: np.ndarray,
        sent: Mapping[str, Any],
        rewards: np.ndarray,
        env_rewards: Mapping[str, Any],
        terminated: Mapping[str, Any],
        truncated: Mapping[str, Any],
    ) -> PettingZooStepRecord:
        """One copy's step as an events hook with a fourth argument takes it."""
        return PettingZooStepRecord(
            actions=np.where(active, actions, -1).astype(np.int64),
            sent=dict(sent),
            rewards=rewards.copy(),
            terminated=np.array([bool(terminated.get(a, False)) for a in self.agents]),
            truncated=np.array([bool(truncated.get(a, False)) for a in self.agents]),
            env_rewards={a: float(r) for a, r in env_rewards.items()},
        )

    def _action(self, i: int, a: int) -> Any:
        if self.hooks.actions is not None:
            return self.hooks.actions(self.agents[i], a)
        return self.facts.action_starts[i] + a

    def _observe(self, e: int, observations: Mapping[str, Any]) -> None:
        """Copy ``e``'s observations (zeros for an agent without one) and positions."""
        self._obs[e] = 0
        present = [i for i, a in enumerate(self.agents) if a in observations]
        if present:
            layers = np.asarray(self.hooks.layers(stack(observations, [self.agents[i] for i in present])))
            self._obs[e, present, : layers.shape[1]] = layers
        if self.hooks.positions is not None:
            self._positions[e] = np.asarray(self.hooks.positions(self.envs[e], self.agents), dtype=np.int64)
        self._positions[e][~np.isin(np.arange(self.num_agents), present)] = -1

    def _in_zone(self, positions: np.ndarray) -> np.ndarray:
        rows = self._zones[:, self.team_of]  # (E, N, 4)
        x0, y0, w, h = (rows[..., k] for k in range(4))
        px, py = positions[..., 0], positions[..., 1]
        return (w > 0) & (px >= x0) & (px < x0 + w) & (py >= y0) & (py < y0 + h) & (px >= 0)

    def _observation_array(self) -> np.ndarray:
        if self.hooks.zone_layer and self.hooks.positions is not None:
            _, W, D = self.facts.layer_shape
            rows = self._zones[:, self.team_of].reshape(-1, 4)
            drawn = zone_layers(self._positions.reshape(-1, 2), rows, W, D)
            self._obs[:, :, -1] = drawn.reshape(self.num_envs, self.num_agents, W, D) & self._alive[..., None, None]
        return self._obs.copy()


class LayersParallelEnv(ParallelEnv):
    """One copy of the adapter seen as a PettingZoo ``ParallelEnv``: what the learner gets of the game (its
    layers, its int actions, padding dropped), so PettingZoo's own tools (``parallel_api_test``) check it.

    Args:
        config: The game.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "ctma_layers", "render_modes": []}

    def __init__(self, config: PettingZooGameConfig) -> None:
        from gymnasium import spaces

        self.sim = PettingZooVecSim(1, config)
        self.possible_agents = list(self.sim.agents)
        self.agents: list[str] = []
        self.render_mode = None
        L, W, D = self.sim.facts.layer_shape
        box = spaces.Box(-np.inf, np.inf, (L, W, D), dtype=self.sim.facts.dtype)
        self._spaces = {a: (box, spaces.Discrete(config.num_actions)) for a in self.possible_agents}

    def observation_space(self, agent: str) -> Any:
        """The layers ``(L, W, D)``."""
        return self._spaces[agent][0]

    def action_space(self, agent: str) -> Any:
        """``Discrete(A)``."""
        return self._spaces[agent][1]

    def reset(self, seed: int | None = None, options: Any = None) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset the copy (seeded as the adapter seeds copy 0)."""
        obs = self.sim.reset(seed=seed)[0]
        self.agents = [a for i, a in enumerate(self.possible_agents) if self.sim._alive[0, i]]
        return {a: obs[self.possible_agents.index(a)] for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict[str, Any], ...]:
        """Step the agents in play; the ones that leave get their last observation and a done flag."""
        row = np.zeros((1, len(self.possible_agents)), dtype=np.int64)
        for agent, action in actions.items():
            row[0, self.possible_agents.index(agent)] = int(action)
        result = self.sim.step(row)
        acted, index = self.agents, self.possible_agents.index
        self.agents = [a for i, a in enumerate(self.possible_agents) if self.sim._alive[0, i]]
        left = {a: a not in self.agents for a in acted}
        obs = {a: result.observations[0, index(a)] for a in acted}
        rewards = {a: float(result.rewards[0, index(a)]) for a in acted}
        truncated = {a: bool(result.truncated) for a in acted}
        if result.truncated:
            self.agents = []
        return obs, rewards, left, truncated, {a: {} for a in acted}

    def state(self) -> np.ndarray:
        """No global state (the adapter's learners see views)."""
        raise NotImplementedError("the layers view has no global state")

    def close(self) -> None:
        """Close the copy."""
        self.sim.close()


def register_pettingzoo_game(
    config_class: type[PettingZooGameConfig], *, description: str = "", override: bool = False
) -> type[PettingZooGameConfig]:
    """Register ``config_class`` and the adapter under its ``vec_sim_id`` (the ``"sim"`` and ``"game"`` ids a
    pipeline YAML's ``game: {sim: ...}`` names)."""
    sim_id = config_class.vec_sim_id
    text = description or f"{config_class.__name__}: a PettingZoo env through ctma.sims.pettingzoo"
    registry.register("sim", sim_id, PettingZooVecSim, description=text, override=override)
    register_game_config(config_class, description=text, override=override)
    return config_class


__all__ = [
    "BASE_FIELDS",
    "SIM_ID",
    "EnvFacts",
    "LayersParallelEnv",
    "PettingZooEnvError",
    "PettingZooEvents",
    "PettingZooGameConfig",
    "PettingZooHooks",
    "PettingZooMap",
    "PettingZooStep",
    "PettingZooStepRecord",
    "PettingZooVecSim",
    "box_layers",
    "config_factory",
    "factory_name",
    "load_factory",
    "make_env",
    "probe",
    "register_pettingzoo_game",
    "stack",
    "takes_step_record",
    "team_by_name",
    "view_cells",
    "zone_layers",
]
