"""Roles the pipeline trains: the :class:`Trainable` protocol and what a learner receives and returns.

A role is *trainable* when its class declares a ``TrainConfig`` (a :class:`~ctma.config.StrictModel` of its
training settings, the ``train:`` section of its pipeline entry) and a ``learn(lesson, settings)`` method.
The pipeline finds out by looking at the class (:func:`is_trainable`), never at the registry id, so a
user's role is trained exactly like a built-in one::

    class MyLeaderTraining(LeaderTrainConfig):          # `follower`: which followers stay frozen
        generations: int = 4

    @register_role("leader", "my-leader")
    class MyLeader(LeaderBase):
        TrainConfig = MyLeaderTraining

        def learn(self, lesson: LeaderLesson, settings: MyLeaderTraining) -> LearnedLeader:
            ...                                          # play lesson.sim with lesson.followers
            return LearnedLeader(params={...}, training=LeaderTraining(method="my search", ...))

Step 3 gives every leader with a ``train`` section a :class:`LeaderLesson`; the learned ``params`` are
stored (with the registry id) in the step's artifact and rebuild the leader through the registry. Step 4
gives the configured strategist, if trainable, a :class:`StrategistLesson` and stores the
:class:`LearnedStrategist`'s role by its registry id and config.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from pydantic import BaseModel, Field, ValidationError

from ctma.config import ConfigError, StrictModel, format_validation_error

if TYPE_CHECKING:
    from ctma.roles.base import Actor, Role
    from ctma.roles.strategist.candidates import FollowerCandidate, LeaderCandidate
    from ctma.roles.world import Problem, SimSpec, WorldModel

Progress = Callable[[int, int, str, str], None]
"""``progress(done, total, unit, status)``: how far a learner is (``unit``: e.g. ``"generations"``)."""


@runtime_checkable
class Trainable(Protocol):
    """A role class the pipeline can train.

    Attributes:
        TrainConfig: The model of its training settings (the ``train:`` section of its pipeline entry).
    """

    TrainConfig: ClassVar[type[StrictModel]]

    def learn(self, lesson: Any, settings: Any) -> Any:
        """Learn from ``lesson`` (a :class:`LeaderLesson` or :class:`StrategistLesson`) with ``settings`` (a
        ``TrainConfig``); return a :class:`LearnedLeader` or :class:`LearnedStrategist`."""
        ...


class LeaderTrainConfig(StrictModel):
    """What every trainable leader's ``TrainConfig`` holds (derive yours from it)."""

    follower: str | None = Field(
        None, description="the follower candidate kept frozen while the leader learns (default: the first)"
    )

    def named_followers(self) -> dict[str, list[str]]:
        """The follower candidates this section names, by the field that names them (e.g. ``{"follower":
        ["zone_follower"]}``), so that the pipeline refuses an unknown one before anything runs. A subclass
        whose other fields name candidates adds them."""
        return {"follower": [self.follower]} if self.follower is not None else {}


class LeaderTraining(StrictModel):
    """How a leader's training went (stored in step 3's result and shown in the report)."""

    method: str = Field(..., description="the learning method, e.g. CEM")
    initial_score: float
    final_score: float
    generations: int = Field(..., ge=0, description="generations (or iterations) run")
    history: list[dict[str, Any]] = Field(default_factory=list, description="one entry per generation")
    unit: str | None = Field(
        None, description="what `generations` counts, plural (default: what the history's entries count: their "
        "first key, e.g. 'iteration' -> iterations; without history, generations)"
    )

    def counted(self) -> str:
        """What :attr:`generations` counts, plural, as reports print it: :attr:`unit`, else the name of the
        history entries' first key (``generation``: CEM's, ``iteration``: REINFORCE's) plus ``s``."""
        if self.unit:
            return self.unit
        first = next(iter(self.history[0]), None) if self.history else None
        return f"{first}s" if isinstance(first, str) and first.isidentifier() else "generations"


@dataclass
class LeaderLesson:
    """What a trainable leader learns from in step 3.

    Attributes:
        sim: The leader sim (its game config, goal and episode length).
        followers: ``factory(num_envs, seed) -> actor`` of the frozen followers.
        problem: The strategist's problem on the actual game.
        seed: The seed of this leader's training (derived from the pipeline's seed and the leader's name).
        progress: Report progress (generations done of all) here.
        message: Report a line of news here.
        follower_runs: The trained follower candidates' run directories by name (for a leader that learns to
            lead a team composed of them); empty outside a pipeline.
    """

    sim: SimSpec
    followers: Callable[[int, int], Actor]
    problem: Problem
    seed: int
    progress: Progress | None = None
    message: Callable[[str], None] | None = None
    follower_runs: dict[str, str] = field(default_factory=dict)


@dataclass
class LearnedLeader:
    """What a leader learned: its new config fields (without the goal, which is the problem's) and how."""

    params: dict[str, Any]
    training: LeaderTraining


@dataclass
class StrategistLesson:
    """What a trainable strategist learns from in step 4.

    Attributes:
        leaders: The leader candidates (learned ones with their learned parameters).
        followers: The follower candidates (trained ones with their run directories in ``params``).
        seed: The seed of this strategist's training (derived from the pipeline's seed).
        root_seed: The pipeline's own seed (e.g. for game variants drawn alike for every strategist).
        game: The actual game's config (a :class:`~ctma.sims.protocol.GameConfig`): what a simulating
            strategist plays and where the team's size comes from.
        sims: The sims the scouts built (step 1's :class:`~ctma.roles.world.SimSpec` list; empty for a
            lesson planned before step 1 ran).
        world_model: What the scouts perceived of the game (``None`` before step 1 ran).
        progress: Report progress (games played of all) here.
        message: Report a line of news here.
        num_agents: The size of the game's team (the followers' teams are of this size): ``game.num_agents``.
            Give it only for a lesson without a game; one that disagrees with the game is refused.

    Raises:
        ConfigError: Without a game and without ``num_agents``, or when they disagree.
    """

    leaders: Sequence[LeaderCandidate]
    followers: Sequence[FollowerCandidate]
    seed: int
    root_seed: int
    progress: Progress | None = None
    message: Callable[[str], None] | None = None
    num_agents: int = None  # type: ignore[assignment]  # set from the game in __post_init__
    game: Any = None
    sims: Sequence[SimSpec] = ()
    world_model: WorldModel | None = None

    def __post_init__(self) -> None:
        # The team's size is the game's: no Crossing default (10) for a game of another size.
        declared = getattr(self.game, "num_agents", None) if self.game is not None else None
        if self.game is not None and not isinstance(declared, int):
            raise ConfigError(
                f"StrategistLesson: game {type(self.game).__name__} has no integer num_agents; a game config "
                "declares its team's size there"
            )
        if declared is None and self.num_agents is None:
            raise ConfigError("StrategistLesson needs the game (its config: game=...), which sets num_agents")
        if declared is not None and self.num_agents is not None and self.num_agents != declared:
            raise ConfigError(
                f"StrategistLesson: num_agents={self.num_agents} but the game has {declared} agents; "
                "leave num_agents out (it is the game's)"
            )
        self.num_agents = int(declared if declared is not None else self.num_agents)
        self.sims = list(self.sims)


class StrategistSummary(StrictModel):
    """The headline of a strategist's training (stored in step 4's result)."""

    held_out_ratio: float | None = Field(None, description="its held-out score over the per-variant best's")
    best_fixed: str | None = Field(None, description="the best single pair on the held-out variants")
    best_fixed_ratio: float | None = None
    master_policy_ratio: float | None = Field(
        None, description="a strategist choosing otherwise (rehearsing): its master policy's held-out ratio alone"
    )


@dataclass
class LearnedStrategist:
    """A trained strategist and its report (``report_json``, ``report_markdown``: the step's artifacts)."""

    strategist: Role
    summary: StrategistSummary
    report_json: str
    report_markdown: str


def is_trainable(role_class: type) -> bool:
    """Whether ``role_class`` implements :class:`Trainable` (a ``TrainConfig`` model and ``learn``)."""
    model = getattr(role_class, "TrainConfig", None)
    declared = isinstance(model, type) and issubclass(model, BaseModel)
    return declared and callable(getattr(role_class, "learn", None))


def train_settings(role_class: type, data: dict[str, Any] | None, where: str) -> StrictModel:
    """Validate a ``train:`` section into ``role_class.TrainConfig``.

    Args:
        role_class: A :class:`Trainable` role class.
        data: The section (``None``: all defaults).
        where: The section's place in the config (``leaders.3.train``), named in errors.

    Raises:
        ConfigError: One line naming each bad key (``leaders.3.train.generatons: unknown field; allowed
            fields: ...``), or the role is not trainable.
    """
    if not is_trainable(role_class):
        raise ConfigError(f"{where}: {role_class.__name__} is not trainable (no TrainConfig and learn())")
    model: type[StrictModel] = role_class.TrainConfig  # type: ignore[attr-defined]
    try:
        return model.model_validate(dict(data or {}))
    except ValidationError as error:
        raise ConfigError(one_line_error(error, model, where)) from None


def one_line_error(error: ValidationError, model: type[BaseModel], where: str) -> str:
    """A validation error as one line, each problem prefixed with ``where`` (a dotted config path)."""
    problems = format_validation_error(error, model).splitlines()[1:]
    return "; ".join(f"{where}.{line.strip()}" if where else line.strip() for line in problems)


__all__ = [
    "LeaderLesson",
    "LeaderTrainConfig",
    "LeaderTraining",
    "LearnedLeader",
    "LearnedStrategist",
    "Progress",
    "StrategistLesson",
    "StrategistSummary",
    "Trainable",
    "is_trainable",
    "one_line_error",
    "train_settings",
]
