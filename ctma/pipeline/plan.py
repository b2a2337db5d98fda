"""The whole pipeline config checked before step 1: role ids, role params, what each role needs from the game
(:mod:`ctma.roles.capabilities`) and every ``train:`` section.

:func:`make_plan` builds every role once (that validates its params), validates each ``train`` section into
the role's own ``TrainConfig`` (:mod:`ctma.roles.trainable`) and the temperature baseline into a training
config, so that a typo costs nothing: found in step 3 or 4 it would cost the steps before it. Errors are one
line naming the key (``leaders.3.train.generatons: unknown field; allowed fields: ...``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.pipeline.config import PipelineConfig, RoleSpec
from ctma.roles.trainable import LeaderTrainConfig, StrategistLesson, is_trainable, train_settings
from ctma.seeding import derive_seed


@dataclass(frozen=True)
class TrainingPlan:
    """The validated training settings of a pipeline config.

    Attributes:
        leaders: The ``TrainConfig`` of each leader candidate that learns in step 3, by candidate name.
        strategist: The strategist's ``TrainConfig`` (``None``: the strategist does not learn).
        baseline: The temperature baseline's :class:`~ctma.training.config.TrainConfig`.
    """

    leaders: dict[str, LeaderTrainConfig]
    strategist: StrictModel | None
    baseline: Any


def make_plan(config: PipelineConfig) -> TrainingPlan:
    """Check ``config`` as a whole and return its training settings.

    Raises:
        ConfigError: Naming the role or key and what is allowed.
    """
    check_roles(config)
    leaders = {
        spec.label: leader_settings(config, index, spec)
        for index, spec in enumerate(config.leaders)
        if spec.train is not None
    }
    strategist = strategist_settings(config)
    from ctma.training.run import check_config

    baseline = baseline_train_config(config)
    check_config(baseline)
    return TrainingPlan(leaders=leaders, strategist=strategist, baseline=baseline)


def role_class(kind: str, spec: RoleSpec) -> type:
    """The class registered for ``spec.id``."""
    return registry.spec(kind, spec.id).entry_point  # type: ignore[no-any-return]


def check_roles(config: PipelineConfig) -> None:
    """Fail early on unknown role ids, invalid role params and roles that need what the game lacks."""
    from ctma.roles.base import make_role
    from ctma.roles.capabilities import check_pairing

    checks = [("scout", "scout", config.scout), ("strategist", "strategist", config.strategist)]
    checks += [("follower", f"followers.{i}", spec) for i, spec in enumerate(config.followers)]
    checks += [("leader", f"leaders.{i}", spec) for i, spec in enumerate(config.leaders)]
    for kind, where, spec in checks:
        if spec.id not in registry.ids(kind):
            raise ConfigError(
                f"unknown {kind} id {spec.id!r}; registered {kind}s: {', '.join(registry.ids(kind))} "
                f"(a {kind} "
                "of your own? load the module that registers it: ctma --plugin MODULE_OR_FILE run ...)"
            )
        try:
            role = make_role(kind, spec.id, spec.params)
        except ConfigError as error:
            raise ConfigError(f"{kind} {spec.label!r}: {error}") from None
        check_pairing(where, kind, spec.id, spec.label, role, config.game, make_role)
        check_game = getattr(role, "check_game", None)  # a role's own check on the actual game (a leader's zones)
        if callable(check_game):
            try:
                check_game(config.game)
            except ConfigError as error:
                raise ConfigError(f"{where}: {kind} {spec.label!r}: {error}") from None


def trainable_ids(kind: str) -> list[str]:
    """The registered ids of ``kind`` whose classes are trainable."""
    return [id for id in registry.ids(kind) if is_trainable(registry.spec(kind, id).entry_point)]


def leader_settings(config: PipelineConfig, index: int, spec: RoleSpec) -> LeaderTrainConfig:
    """The validated ``train`` section of leader candidate ``index``."""
    where = f"leaders.{index}.train"
    cls = role_class("leader", spec)
    if not is_trainable(cls):
        raise ConfigError(
            f"{where}: leader {spec.label!r} ({spec.id!r}) does not learn; trainable leaders: "
            f"{', '.join(trainable_ids('leader'))} (or leave out its train section)"
        )
    settings = train_settings(cls, spec.train, where)
    if not isinstance(settings, LeaderTrainConfig):
        raise ConfigError(
            f"{where}: {cls.__name__}.TrainConfig must derive from ctma.roles.trainable.LeaderTrainConfig"
        )
    followers = [f.label for f in config.followers]
    for field_name, names in settings.named_followers().items():
        unknown = [name for name in names if name not in followers]
        if unknown:
            named = repr(unknown[0]) if len(unknown) == 1 else ", ".join(map(repr, unknown))
            verb = "is not a follower candidate" if len(unknown) == 1 else "are not follower candidates"
            raise ConfigError(f"{where}.{field_name}: {named} {verb}; candidates: {', '.join(followers)}")
    return settings


def strategist_settings(config: PipelineConfig) -> StrictModel | None:
    """The validated ``train`` section of the strategist (``None`` when it does not learn)."""
    spec = config.strategist
    cls = role_class("strategist", spec)
    if not is_trainable(cls):
        if spec.train is not None:
            raise ConfigError(
                f"strategist.train: strategist {spec.id!r} does not learn; trainable strategists: "
                f"{', '.join(trainable_ids('strategist'))} (or leave out its train section)"
            )
        return None
    _check_variant_counts(spec.train)
    settings = train_settings(cls, spec.train, "strategist.train")
    check = getattr(cls, "check_lesson", None)
    if check is not None:
        try:
            check(cls(spec.params), planned_lesson(config), settings)
        except ConfigError as error:
            raise ConfigError(f"strategist.train: {error}") from None
    return settings


MAX_VARIANTS = 256
"""The most variants a strategist may draw by count (each is a generated map its payoff table plays)."""


def _check_variant_counts(train: dict[str, Any] | None) -> None:
    """Refuse a variant count outside 1..MAX_VARIANTS before the variants are drawn (drawing 100000 maps to
    validate them would take minutes)."""
    for key in ("variants", "held_out"):
        value = (train or {}).get(key)
        if isinstance(value, int) and not isinstance(value, bool) and not 1 <= value <= MAX_VARIANTS:
            raise ConfigError(
                f"strategist.train.{key}: a count of variants must be 1..{MAX_VARIANTS}, got {value} (or name "
                "the variants in a list)"
            )


def planned_lesson(config: PipelineConfig) -> StrategistLesson:
    """The strategist's lesson as the config plans it (candidates as configured, not yet trained)."""
    from ctma.roles.strategist import FollowerCandidate, LeaderCandidate

    return StrategistLesson(
        leaders=[LeaderCandidate(name=s.label, id=s.id, params=s.params) for s in config.leaders],
        followers=[FollowerCandidate(name=s.label, id=s.id, params=s.params) for s in config.followers],
        seed=derive_seed(config.seed, "strategist"),
        root_seed=config.seed,
        game=config.game,  # no sims or world model yet: step 1 has not run
    )


def baseline_train_config(config: PipelineConfig) -> Any:
    """The training config of the temperature baseline (a team of ``baseline.culture``, the paper's pacifist
    by default, in the actual game), its crossed metric counted in the pipeline's ``crossed_region`` (the
    paper's by default, so the Crossing's baseline is the same run; another game's map need not hold the
    paper's region)."""
    from ctma.training.config import TrainConfig

    return build(TrainConfig, dict(
        name="temperature_baseline",
        seed=derive_seed(config.seed, "baseline"),
        episodes=config.baseline.episodes,
        steps=config.baseline.steps,
        env=config.game,
        culture=config.baseline.culture.model_dump(mode="json"),
        zones={"kind": "none"},
        learn={"t0": config.baseline.t0, "lr": config.baseline.lr},
        checkpoint_every=config.baseline.episodes,
        crossed_region=config.crossed_region,
    ))
