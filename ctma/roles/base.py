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
    leader.reset(problem, num_envs=E, env_config=game); leader.zone_array(frame, events)  # 3.
    leader_id, follower_id = strategist.choose(problem)    # 4. the master policy picks a pair

Writing a new role: subclass the base, give it a nested ``class Config(StrictModel)``, implement the abstract
methods, and decorate it with ``@register_role("scout", "my-scout")``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, NamedTuple, Protocol, TypeVar

import numpy as np

from ctma import registry
from ctma.config import ConfigError, StrictModel, coerce
from ctma.roles.world import Problem, SimSpec, WorldModel
from ctma.sims.protocol import Actor, GameConfig, VecSim, Zone, zone_of_row

ROLE_KINDS: tuple[str, ...] = ("scout", "follower", "leader", "strategist")
"""The registry namespaces of the roles."""

LEADER_STATE_FORMAT = "ctma.leader/1"
"""The ``format`` tag of :meth:`Leader.state_dict`."""

GameLike = GameConfig | Mapping[str, Any] | VecSim
"""What a scout explores: a game config (the Crossing's: its fields too), or a batched sim (env 0 is used)."""

R = TypeVar("R", bound="type[Role]")


class RoleConfig(StrictModel):
    """A role without parameters."""


class Role:
    """Base of every role.

    Attributes:
        id: The registry id, set by :func:`register_role` (empty for unregistered classes).
        kind: The registry namespace of the role kind.
        Config: The pydantic model of the role's parameters; subclasses define their own.
        requires: The capabilities a game must offer for this role (:mod:`ctma.roles.capabilities`: e.g.
            ``"grid"``, ``"crossing-observations"``); a pipeline pairing it with a game that lacks one is
            refused before step 1. Undeclared: it needs nothing beyond the sim protocol.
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
    requires: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        self.config = coerce(type(self).Config, config, what=type(self).__name__, copy=True, **overrides)

    def requirements(self) -> dict[str, str]:
        """What this role needs from a game: each capability, with the part of the role that needs it (``""``:
        the role itself). The default is the class's :attr:`requires`; a role whose needs depend on its config
        (a preset that lies on one map, candidates of its own) overrides this."""
        return dict.fromkeys(sorted(type(self).requires), "")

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
            game: The actual game: a game config (for the Crossing: a ``CrossingConfig`` or its fields), or a
                batched sim such as a ``CrossingVecEnv`` (env 0 is reset and used).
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


# ---------------------------------------------------------------------- exporting a role into a team directory

TEAM_NETWORKS_FILE = "networks.safetensors"
"""The tensor file of a team's main networks (``team.json``'s ``networks``); a follower may add others."""


@dataclass(frozen=True)
class TeamExport:
    """What a follower puts into a team directory (:meth:`Follower.export_team_part`).

    Attributes:
        spec: ``team.json``'s values (the fields of a :class:`ctma.teams.TeamSpec`, its ``networks`` and
            ``follower`` excepted: ``ctma.teams`` makes them from ``networks`` and ``params``). Start from a
            trained run's ``exporter.trained(...).spec.model_dump()`` and set what the follower changes (its
            temperature, name, description, a split team's ``parts``...).
        networks: The tensor files by name (safe names, beside ``team.json``), each a
            :class:`~ctma.learn.networks.BatchedTeamPolicy`; :data:`TEAM_NETWORKS_FILE` holds the networks the
            team's agents are counted by. Each file's SHA-256 is recorded in ``team.json`` and checked on load.
        params: What the follower records of itself to be rebuilt (JSON values, no machine paths), read back by
            :meth:`Follower.restore_team_part` as ``spec.follower.params``.
    """

    spec: Mapping[str, Any]
    networks: Mapping[str, Any]
    params: Mapping[str, Any] = field(default_factory=dict)


class TeamExporter(Protocol):
    """What ``ctma.teams`` lends a follower exporting itself (the follower never imports ``ctma.teams``)."""

    def trained(self, run_dir: str | Path, checkpoint: int | None = None) -> Any:
        """A ``ctma train`` run's checkpoint (default: the latest) as a team: its ``spec`` (a
        ``ctma.teams.TeamSpec``: culture, zones, provenance, game, evaluation, temperature) and ``policy``."""

    def networks_entry(self, policy: Any, file: str) -> Any:
        """The ``team.json`` entry (a ``ctma.teams.NetworksSpec``: digest and shapes) of ``file`` holding
        ``policy``, for a follower whose spec names a tensor file itself (e.g. a handoff's ``then.safetensors``)."""


ActorFactory = Callable[[int], Actor]
"""``factory(seed) -> Actor``: a restored team's sampling actor, one per seed."""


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

    def continues(self, sims: Sequence[SimSpec], *, seed: int, run_dir: str | Path) -> bool:
        """Whether :meth:`train` with ``resume=True`` would continue the run in ``run_dir`` as this follower's
        training in ``sims`` (a run of the same config, or one it extends exactly), so that a pipeline whose
        follower configs changed keeps it instead of training it again.

        The default, ``False``, trains a follower again whenever its pipeline step's config changed.
        """
        return False

    @abstractmethod
    def actor(self, **options: Any) -> Actor:
        """An :data:`Actor` that drives the follower agents with the trained policies.

        Args:
            **options: Implementation-specific options (e.g. ``temperature``, ``seed`` of action sampling).
        """

    # ------------------------------------------------------------------ a team directory (docs/teams.md)

    def export_team_part(self, exporter: TeamExporter) -> TeamExport:
        """What of this follower goes into a team directory: ``team.json``'s values, its tensor files and what
        it records of itself (see :class:`TeamExport`). ``ctma.teams`` writes them and checks every digest.

        Implement it together with :meth:`restore_team_part` to make a follower exportable.

        Raises:
            ConfigError: This default: the follower cannot be exported (one line naming it and the method).
        """
        raise ConfigError(
            f"follower {self.id or type(self).__name__!r} cannot be exported into a team: implement "
            f"{type(self).__name__}.export_team_part (and restore_team_part), see docs/teams.md"
        )

    @classmethod
    def restore_team_part(cls, spec: Any, networks: Mapping[str, Any]) -> ActorFactory:
        """Rebuild the follower from a team directory read back: its actors, one per seed.

        Args:
            spec: The team's ``team.json`` (a ``ctma.teams.TeamSpec``, every digest checked): its temperature,
                the follower's own record ``spec.follower.params``...
            networks: Every tensor file of the team by name, each a ``BatchedTeamPolicy`` on the team's device.

        Raises:
            ConfigError: This default: the follower cannot be restored (one line naming it and the method).
        """
        raise ConfigError(
            f"follower {cls.id or cls.__name__!r} cannot be restored from a team: implement "
            f"{cls.__name__}.restore_team_part (and export_team_part), see docs/teams.md"
        )


class Leader(Role, ABC):
    """Moves the team's target zone to bring its followers to the goal (CTMA step 3): the leader interface.

    Evaluation, the strategist, leader training and the pipeline call only the public methods here; a leader
    plays ``num_envs`` episodes side by side::

        leader.reset(problem, num_envs=E, seed=s, env_config=game)  # start E episodes toward problem's goal
        for frame in range(steps):
            rows = leader.zone_array(frame, events)  # int (E, 4) (x, y, w, h) before step `frame`; w = 0: none
            ...                                      # set the zones, step the game, events = step.events
        data = leader.state_dict()                   # JSON-able artifact; Leader.from_state_dict(data)

    :meth:`zones` and :meth:`zone` give the same zones as ``Zone | None`` values. Calling :meth:`zone_array`
    before :meth:`reset`, or a closed-loop leader's frames out of order, raises :class:`RuntimeError`.

    Writing a leader: subclass :class:`~ctma.roles.leaders.LeaderBase` (it knows the map and the goal) or this
    class, and implement the hooks:

    * :meth:`prepare` (optional) — read what the episodes are about (the problem, the game's map).
    * :meth:`begin_episodes` (optional) — set up the per-env state of ``num_envs`` new episodes.
    * :meth:`plan_zones` (required) — the zone rows of one frame.
    * :meth:`from_state` (optional) — rebuild an instance from :meth:`state_dict`'s output, when the config
      alone does not say everything.

    Attributes:
        closed_loop: Whether the leader reacts to what it perceives; then :meth:`zone_array` must be called
            once per frame, in order, from frame 0.
        num_envs: Episodes played side by side since the last :meth:`reset`.
        seed: Seed of the leader's own randomness (``None``: none given).
    """

    kind = "leader"
    closed_loop: ClassVar[bool] = False

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.num_envs = 1
        self.seed: int | None = None
        self._next_frame = 0
        self._ready = False

    # ------------------------------------------------------------------ the interface

    def reset(
        self,
        problem: Problem | None = None,
        *,
        num_envs: int | None = None,
        seed: int | None = None,
        env_config: Any = None,
    ) -> None:
        """Start ``num_envs`` episodes.

        Args:
            problem: The strategist's problem (its goal); ``None`` keeps what :meth:`prepare` learned before.
            num_envs: Episodes played side by side (default: the previous value, 1 at first).
            seed: Seed of the leader's own randomness (default: the previous one).
            env_config: The game config (its map) the leader plans with; ``None`` keeps the previous one.

        Raises:
            TypeError: If ``problem`` is not a :class:`~ctma.roles.world.Problem` (the env count goes in
                ``num_envs``).
            ValueError: If ``num_envs < 1``.
            ConfigError: If the hooks find the problem unusable (e.g. a goal off the map).
        """
        if problem is not None and not isinstance(problem, Problem):
            raise TypeError(
                f"{type(self).__name__}.reset() takes a Problem or None, got {problem!r}; "
                "pass the number of episodes as num_envs="
            )
        if num_envs is not None:
            if isinstance(num_envs, bool) or int(num_envs) != num_envs or num_envs < 1:
                raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
            self.num_envs = int(num_envs)
        if seed is not None:
            self.seed = int(seed)
        self._ready = False
        self.prepare(problem, env_config)
        self.begin_episodes()
        self._next_frame = 0
        self._ready = True

    def zone_array(self, frame: int, events: Any = None) -> np.ndarray:
        """Int (E, 4) zones ``(x, y, w, h)`` to set before step ``frame``; a row with ``w = 0`` means no zone.

        Args:
            frame: The step about to be taken (0 right after :meth:`reset`).
            events: The previous step's events ((E, N) arrays, e.g. a
                :class:`~ctma.games.crossing.types.CrossingEvents`), or (E, N, 2) follower positions; ``None``
                at frame 0 or when nothing was perceived.

        Raises:
            RuntimeError: Before :meth:`reset`, or for a closed-loop leader's frame out of order.
            ValueError: For a negative frame, or when :meth:`plan_zones` returns rows of the wrong shape.
        """
        if not self._ready:
            raise RuntimeError(
                f"{type(self).__name__}.zone_array() called before reset(): call "
                "reset(problem, num_envs=..., env_config=...) to start the episodes first"
            )
        if frame < 0:
            raise ValueError(f"frame must be >= 0, got {frame}")
        if self.closed_loop:
            if frame != self._next_frame:
                raise RuntimeError(
                    f"{type(self).__name__} is closed-loop: call zone_array()/zones() once per frame, in order, "
                    f"after reset() (expected frame {self._next_frame}, got {frame})"
                )
            self._next_frame += 1
        rows = np.asarray(self.plan_zones(int(frame), events))
        if rows.shape != (self.num_envs, 4):
            raise ValueError(
                f"{type(self).__name__}.plan_zones() returned shape {rows.shape}, expected ({self.num_envs}, 4)"
            )
        return rows

    def zones(self, frame: int, events: Any = None) -> list[Zone | None]:
        """One zone (or ``None``) per env to set before step ``frame``; see :meth:`zone_array`."""
        return [zone_of_row(row) for row in self.zone_array(frame, events)]

    def zone(self, frame: int, perception: Any = None) -> Zone | None:
        """The zone before step ``frame`` of a single episode (``num_envs == 1``).

        Args:
            frame: The step about to be taken.
            perception: The previous step's events of that episode ((N,) arrays) or follower positions (N, 2).

        Raises:
            ValueError: If the leader plays more than one episode.
        """
        if self.num_envs != 1:
            raise ValueError(f"zone() serves one episode; this leader plays {self.num_envs}: use zones()")
        return self.zones(frame, single_env_perception(perception))[0]

    # ------------------------------------------------------------------ hooks

    def prepare(self, problem: Problem | None, env_config: Any) -> None:  # noqa: B027 (optional hook)
        """Hook: read the problem and the game before episodes begin (called by :meth:`reset`).

        Args:
            problem: The problem given to :meth:`reset`, or ``None``.
            env_config: The game config given to :meth:`reset`, or ``None``.
        """

    def begin_episodes(self) -> None:  # noqa: B027 (optional hook: open-loop leaders keep no state)
        """Hook: set up the per-env state of :attr:`num_envs` new episodes (called by :meth:`reset`)."""

    @abstractmethod
    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """Hook: the zone rows before step ``frame`` (called by :meth:`zone_array`, in order when closed-loop).

        Args:
            frame: The step about to be taken.
            events: The previous step's events, batched over envs (see :meth:`zone_array`), or ``None``.

        Returns:
            Int (num_envs, 4) rows ``(x, y, w, h)``; ``w = 0`` for no zone.
        """

    # ------------------------------------------------------------------ artifacts

    def state_dict(self) -> dict[str, Any]:
        """JSON-able parameters: the format tag, the registry id, the class name and the config.

        :meth:`from_state_dict` rebuilds the leader from them through the registry (the id), so a user's
        leader is restored like a built-in one once its module is imported.
        """
        return {
            "format": LEADER_STATE_FORMAT,
            "id": self.id,
            "class": type(self).__name__,
            "config": self.config.model_dump(mode="json"),
        }

    @classmethod
    def from_state_dict(cls, data: Mapping[str, Any]) -> Leader:
        """Rebuild a leader from :meth:`state_dict`'s output: the class registered under its ``id``.

        Raises:
            ConfigError: If the format tag is not :data:`LEADER_STATE_FORMAT`, the id is missing or not a
                registered leader, the registered entry is not a :class:`Leader` class, it is not a ``cls``,
                or the config is invalid.
        """
        if not isinstance(data, Mapping) or data.get("format") != LEADER_STATE_FORMAT:
            found = data.get("format") if isinstance(data, Mapping) else type(data).__name__
            raise ConfigError(f"not a leader state: format {found!r}, expected {LEADER_STATE_FORMAT!r}")
        leader_id = data.get("id")
        if not leader_id:
            raise ConfigError(
                f"the leader state of class {data.get('class')!r} has no registry id: register the class "
                "with @register_role('leader', id) before saving it"
            )
        try:
            target = registry.spec("leader", str(leader_id)).entry_point
        except KeyError as error:
            raise ConfigError(f"{error.args[0]} (import the module that registers it)") from None
        if not (isinstance(target, type) and issubclass(target, Leader)):
            raise ConfigError(f"leader id {leader_id!r} is registered to {target!r}, not a Leader class")
        if not issubclass(target, cls):
            raise ConfigError(f"the state holds a {target.__name__} ({leader_id!r}), not a {cls.__name__}")
        return target.from_state(data)

    @classmethod
    def from_state(cls, data: Mapping[str, Any]) -> Leader:
        """Hook: an instance of this class from :meth:`state_dict`'s output (default: from its config)."""
        return cls(dict(data.get("config", {})))

    @classmethod
    def restore_team_part(cls, ref: Any) -> Leader:
        """The leader a team directory names (``team.json``'s ``leader``: a registry id and its config fields,
        exported as the strategist's candidate named it), built through the registry.

        Raises:
            ConfigError: If the id is not a registered leader (naming the plugin option), or its config is bad.
        """
        leader_id = str(getattr(ref, "id", ""))
        try:
            target = registry.spec("leader", leader_id).entry_point
        except KeyError as error:
            raise ConfigError(f"{error.args[0]} (load the plugin that registers it: ctma --plugin MODULE_OR_FILE)"
                              ) from None
        if not (isinstance(target, type) and issubclass(target, Leader)):
            raise ConfigError(f"leader id {leader_id!r} is registered to {target!r}, not a Leader class")
        return registry.make("leader", leader_id, **dict(getattr(ref, "params", {}) or {}))


def single_env_perception(perception: Any) -> Any:
    """Add the env axis to one env's perception: events with (N,) arrays, or (N, 2) positions."""
    if perception is None:
        return None
    fields = getattr(perception, "FIELDS", None)
    if fields is not None:
        if np.asarray(perception.position).ndim == 3:
            return perception
        return type(perception)(**{name: np.asarray(getattr(perception, name))[None] for name in fields})
    positions = np.asarray(perception)
    return positions[None] if positions.ndim == 2 else positions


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

    def perception(self) -> dict[str, Any]:
        """What :meth:`perceive` depends on, as JSON: a pipeline keeps the scouts' sims (and the followers
        trained in them) for another strategist that perceives alike. By default the strategist's id and whole
        config; override it to name only what perceiving reads."""
        return {"strategist": type(self).id, "config": self.config.model_dump(mode="json")}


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
    "ActorFactory",
    "Follower",
    "GameLike",
    "LEADER_STATE_FORMAT",
    "Leader",
    "PolicyChoice",
    "ROLE_BASES",
    "ROLE_KINDS",
    "Role",
    "RoleConfig",
    "Scout",
    "Strategist",
    "TEAM_NETWORKS_FILE",
    "TeamExport",
    "TeamExporter",
    "make_role",
    "register_role",
    "single_env_perception",
]
