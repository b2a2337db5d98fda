"""The four CTMA roles as plugin base classes: scouts, followers, leaders and the strategist.

Each role is a class with a pydantic :attr:`Role.Config` (its typed parameters, unknown keys rejected) and
an :attr:`Role.id` under which :func:`register_role` files it in :mod:`ctma.registry`, one namespace per role
kind (``"scout"``, ``"follower"``, ``"leader"``, ``"strategist"``). A role is built from keyword arguments or
a config::

    from ctma import registry
    scout = registry.make("scout", "drone", steps=500)       # DroneScout(steps=500)
    scout = DroneScout({"steps": 500, "view": 15})

How the roles meet in the four steps (see docs/concepts.md)::

    world = scout.explore(game, seed)                      # 1. perceive the actual game
    problem = strategist.perceive(world)                   #    "move the team to the richest food region"
    sims = scout.build_sims(world, problem)                #    simplified training environments
    follower.train([s for s in sims if s.kind.startswith("follower")], seed=seed)   # 2.
    leader.train(...) / leader.reset(problem); leader.zone(frame, perception)      # 3.
    leader_id, follower_id = strategist.choose(problem)    # 4. the master policy picks a pair

Writing a new role: subclass the base, give it a nested ``class Config(StrictModel)``, implement the abstract
methods, and decorate it with ``@register_role("scout", "my-scout")``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.roles.world import Problem, SimSpec, WorldModel
from ctma.sims.crossing.config import CrossingConfig, Zone
from ctma.sims.crossing.engine import CrossingVecEnv

ROLE_KINDS: tuple[str, ...] = ("scout", "follower", "leader", "strategist")
"""The registry namespaces of the roles."""

Actor = Callable[[np.ndarray], np.ndarray]
"""``actor(packed_obs (B, N, W, D) uint8) -> actions (B, N) int``: how policies drive the engine."""

GameLike = CrossingConfig | Mapping[str, Any] | CrossingVecEnv
"""What a scout explores: a game config, its fields, or an engine (env 0 is used)."""

R = TypeVar("R", bound="type[Role]")


class RoleConfig(StrictModel):
    """A role without parameters."""


class Role:
    """Base of every role.

    Attributes:
        id: The registry id, set by :func:`register_role` (empty for unregistered classes).
        kind: The registry namespace of the role kind.
        Config: The pydantic model of the role's parameters; subclasses define their own.
        config: This instance's validated parameters.

    Args:
        config: A ``Config`` instance or a mapping of its fields (default: all defaults).
        **overrides: Fields that replace those of ``config``.

    Raises:
        ConfigError: On an unknown or invalid parameter, naming it and the allowed ones.
    """

    id: ClassVar[str] = ""
    kind: ClassVar[str] = ""
    Config: ClassVar[type[StrictModel]] = RoleConfig

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        model = type(self).Config
        if config is None:
            data: dict[str, Any] = {}
        elif isinstance(config, StrictModel):
            if not isinstance(config, model):
                raise ConfigError(
                    f"{type(self).__name__} takes a {model.__qualname__}, got {type(config).__name__}"
                )
            data = config.model_dump()
        elif isinstance(config, Mapping):
            data = dict(config)
        else:
            raise ConfigError(
                f"{type(self).__name__} config must be a {model.__qualname__} or a mapping, got {config!r}"
            )
        self.config = build(model, data, **overrides)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(id={self.id!r}, config={self.config!r})"


class Scout(Role, ABC):
    """Explores the actual game and builds simulation environments from what it perceived (CTMA step 1)."""

    kind = "scout"

    @abstractmethod
    def explore(
        self,
        game: GameLike,
        seed: int | None = None,
        *,
        observer: Callable[[Any], None] | None = None,
    ) -> WorldModel:
        """Play in (or fly over) the actual game and record what is perceived.

        A scout perceives only through its sensors (a view window, its agents' observations) and its own pose;
        it never reads the map as a whole.

        Args:
            game: The actual game: a :class:`CrossingConfig`, its fields, or a ``CrossingVecEnv`` (env 0 is
                reset and used).
            seed: Seed of the scout's own randomness (tie-breaking); the same seed gives the same world model.
            observer: Called with every perception as it is recorded (for instrumentation and tests).

        Returns:
            The :class:`WorldModel` of everything perceived.
        """

    @abstractmethod
    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        """Turn a world model into simulation specs configured for ``problem``.

        Args:
            world_model: What was perceived.
            problem: The strategist's problem; ``None`` means the default
                (:func:`~ctma.roles.world.define_problem`: reach the richest known food).

        Returns:
            Sim specs built only from ``world_model``: follower sims (open fields with static or moving zones)
            and a leader sim (the perceived geometry and food).
        """


class Follower(Role, ABC):
    """Learns to follow a leader's target zone in sims (CTMA step 2); a trained follower gives an actor."""

    kind = "follower"

    @abstractmethod
    def train(self, sims: Sequence[SimSpec], *, seed: int = 0, **options: Any) -> Mapping[str, Any]:
        """Train the follower policies in ``sims`` (static zones first, then moving ones, as listed).

        Args:
            sims: Follower sims (``kind`` ``"follower_static"`` / ``"follower_trajectory"``).
            seed: Root seed of the training run.
            **options: Implementation-specific options (e.g. callbacks, episode counts).

        Returns:
            A summary of the training (metric names to values) for the run's artifacts.
        """

    @abstractmethod
    def actor(self, **options: Any) -> Actor:
        """An :data:`Actor` that drives the follower agents with the trained policies.

        Args:
            **options: Implementation-specific options (e.g. ``temperature``, ``seed`` of action sampling).
        """


class Leader(Role, ABC):
    """Moves the team's target zone to bring its followers to the goal (CTMA step 3).

    The paper's 8 hard-coded trajectories are the first leaders; learned leaders are trained in the leader sim
    with the followers frozen.
    """

    kind = "leader"

    @abstractmethod
    def reset(self, problem: Problem, *, seed: int | None = None) -> None:
        """Start a new episode towards ``problem.goal`` / ``problem.goal_zone``."""

    @abstractmethod
    def zone(self, frame: int, perception: Any = None) -> Zone | None:
        """The target zone to set before step ``frame`` (0-based) is taken.

        Args:
            frame: The step about to be taken.
            perception: What the leader perceives this step (e.g. follower positions (N, 2) map (x, y));
                open-loop leaders ignore it.

        Returns:
            The zone ((x, y), (w, h)), or ``None`` for no zone.
        """


class PolicyChoice(NamedTuple):
    """A strategist's pick: the registry ids of the leader and follower policies to use."""

    leader_id: str
    follower_id: str


class Strategist(Role, ABC):
    """Perceives the problem the team faces and picks a leader/follower policy pair for it (CTMA step 4)."""

    kind = "strategist"

    @abstractmethod
    def perceive(self, world_model: WorldModel) -> Problem:
        """The problem (goal, goal zone) as perceived from a world model, e.g. via
        :func:`~ctma.roles.world.favourability`."""

    @abstractmethod
    def choose(self, problem: Problem) -> PolicyChoice:
        """The (leader id, follower id) the master policy picks for ``problem``."""


ROLE_BASES: dict[str, type[Role]] = {
    "scout": Scout,
    "follower": Follower,
    "leader": Leader,
    "strategist": Strategist,
}


def register_role(
    kind: str, id: str, *, description: str = "", override: bool = False, **defaults: Any
) -> Callable[[R], R]:
    """Class decorator: register a role class under ``kind``/``id`` in :mod:`ctma.registry`.

    Args:
        kind: ``"scout"``, ``"follower"``, ``"leader"`` or ``"strategist"``.
        id: The role's id, unique within its kind; stored on the class as :attr:`Role.id`.
        description: One line for listings (default: the first line of the class docstring).
        override: Replace an existing registration.
        **defaults: Default config fields passed when the registry builds the role.

    Raises:
        ValueError: For an unknown kind, or an id already registered (unless ``override``).
        TypeError: If the class does not derive from the kind's base class.

    Example:
        >>> @register_role("scout", "lazy")                                    # doctest: +SKIP
        ... class LazyScout(Scout): ...
    """
    if kind not in ROLE_BASES:
        raise ValueError(f"unknown role kind {kind!r}; allowed: {', '.join(ROLE_KINDS)}")

    def decorator(cls: R) -> R:
        base = ROLE_BASES[kind]
        if not (isinstance(cls, type) and issubclass(cls, base)):
            raise TypeError(f"a {kind} role must subclass {base.__name__}, got {cls!r}")
        doc = (cls.__doc__ or "").strip().splitlines()
        registry.register(
            kind, id, cls, description=description or (doc[0] if doc else ""), override=override, **defaults
        )
        cls.id = id
        return cls

    return decorator


def make_role(kind: str, id: str, config: Mapping[str, Any] | None = None, **overrides: Any) -> Role:
    """Build the role registered under ``kind``/``id`` with config fields ``config`` updated by ``overrides``.

    Raises:
        ValueError: For an unknown kind.
        KeyError: For an unknown id (listing the registered ones).
        ConfigError: For an invalid parameter.
    """
    if kind not in ROLE_BASES:
        raise ValueError(f"unknown role kind {kind!r}; allowed: {', '.join(ROLE_KINDS)}")
    return registry.make(kind, id, **{**dict(config or {}), **overrides})


__all__ = [
    "Actor",
    "Follower",
    "GameLike",
    "Leader",
    "PolicyChoice",
    "ROLE_BASES",
    "ROLE_KINDS",
    "Role",
    "RoleConfig",
    "Scout",
    "Strategist",
    "make_role",
    "register_role",
]
