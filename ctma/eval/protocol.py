"""The paper's evaluation protocol (docs/crossing.md, "How the original evaluated") over the batched engine.

Two kinds:

* ``baseline`` — 30 episodes of 500 steps with no target zone.
* ``followers`` — each of the 8 paper trajectories, 30 episodes each, with the evaluation durations (100 steps
  per waypoint, 400 for the last: 900 / 700 / 600 steps) and the paper's switching rule.

The original played the 30 episodes of a case one after the other in one env; the Crossing has no randomness
besides the actors', so here they run as **one batch** of 30 envs. The zone for frame f is set before step f;
the first one right after reset, as the original did. (The original's reset observation of episodes >= 2
showed the previous episode's last zone; no agent can see it from the spawn row, and a batch has one reset.)

An *actor* maps packed observations (B, N, W, D) uint8 to actions (B, N). :func:`evaluate` takes either an
actor or an *actor factory* ``factory(case_name, num_envs) -> actor``, called once per case, so each case can
get a fresh actor seeded with :func:`case_seed`.

The report holds, per case, the paper's two numbers with 95% t confidence intervals over episodes and the
per-episode values: the game's success metric (:func:`ctma.eval.metrics.game_metric`; the Crossing's, agents
crossed in ``crossed_region``), kept in the ``crossed`` fields and named by :attr:`EvalReport.success`, and the
apples (food) per agent; :func:`aggregate` forms the paper's aggregate rows (Tables 6 and 7: the mean of the
per-case means over trajectories and training settings).

The game is any registered game's config (:func:`game_config`; the default game's when none is given): this
module names no game. A protocol whose ``crossed_region`` is left unset counts the game's own metric with its own
default region (the Crossing's: the paper's, which is also the field's dumped default).
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
from pydantic import Field, SerializerFunctionWrapHandler, field_validator, model_serializer, model_validator

from ctma.config import ConfigError, StrictModel, coerce
from ctma.eval.budget import budget_field
from ctma.eval.episodes import EpisodeStep, play_episodes, schedule_zones
from ctma.eval.metrics import (
    GAME_REGION,
    EpisodeMetrics,
    RegionChoice,
    RegionDefault,
    default_region,
    game_metric,
    mean_ci,
    plus_minus,
)
from ctma.seeding import derive_seed
from ctma.sims.games import default_game
from ctma.sims.protocol import (
    SIM_KEY,
    Actor,
    SuccessMetric,
    Zone,
    default_sim_id,
    game_config_class,
    make_vec_sim,
    success_metric,
)
from ctma.sims.zones import (
    PAPER_TRAJECTORY_NAMES,
    NoZone,
    SwitchRule,
    ZoneSchedule,
    ZoneScheduleConfig,
    make_schedule,
    paper_trajectory,
)

ActorFactory = Callable[[str, int], Actor]
"""``factory(case_name, num_envs) -> actor``."""
EnvFactory = Callable[[int, Any], Any]
"""``env_factory(num_envs, config) -> env`` with the batched engine's interface."""

BASELINE_CASE = "baseline"
BASELINE_STEPS = 500
PAPER_EPISODES = 30


class EvalProtocolConfig(StrictModel):
    """Which evaluation to run.

    The defaults are the paper's: 30 episodes per case, 500 steps for the baseline, the trajectory lengths
    (900 / 700 / 600) for followers, the crossed region map x >= 31. A ``crossed_region`` left unset counts the
    game's metric over its own default region (the Crossing's is the paper's: the same numbers).
    """

    kind: Literal["baseline", "followers"] = Field("baseline", description="baseline (no zone) or followers")
    episodes: int = budget_field("episodes", PAPER_EPISODES, "episodes per case, run as one batch")
    steps: int | None = budget_field(
        "steps", None, "steps per episode; default 500 (baseline) or the schedule's length (else 500)"
    )
    trajectories: list[str] | None = Field(
        None, description="followers: the paper trajectories to run (default all of T1..T8)"
    )
    schedules: list[ZoneScheduleConfig] | None = Field(
        None, description="followers: explicit zone schedules to run instead of the paper trajectories"
    )
    crossed_region: Zone = Field(default_factory=default_region, description="eating inside it counts as crossing")
    seed: int = Field(0, description="root seed; case_seed(seed, case) seeds each case")
    confidence: float = Field(0.95, gt=0.0, lt=1.0, description="confidence level of the intervals")
    zone_team: int = Field(0, ge=0, description="the team whose target zone the schedule moves")
    rule: SwitchRule = Field("paper", description="waypoint switching rule of the paper trajectories")

    @field_validator("trajectories")
    @classmethod
    def _known_trajectories(cls, names: list[str] | None) -> list[str] | None:
        if names is None:
            return None
        if not names:
            raise ValueError("trajectories must not be empty (omit it to run all of T1..T8)")
        out = []
        for name in names:
            key = str(name).strip().upper()
            if key not in PAPER_TRAJECTORY_NAMES:
                raise ValueError(f"unknown trajectory {name!r}; allowed: {', '.join(PAPER_TRAJECTORY_NAMES)}")
            out.append(key)
        if len(set(out)) != len(out):
            raise ValueError(f"trajectories must not repeat, got {names}")
        return out

    @model_validator(mode="after")
    def _kind_fields(self) -> EvalProtocolConfig:
        if self.kind == "baseline" and (self.trajectories is not None or self.schedules is not None):
            raise ValueError("kind 'baseline' takes no trajectories or schedules (it has no zone)")
        if self.trajectories is not None and self.schedules is not None:
            raise ValueError("give either trajectories or schedules, not both")
        if self.schedules is not None:
            if not self.schedules:
                raise ValueError("schedules must not be empty")
            names = [s.name for s in self.schedules]
            if any(n is None for n in names) or len(set(names)) != len(names):
                raise ValueError("every schedule needs a distinct `name` (it names the case in the report)")
        return self

    @classmethod
    def baseline(cls, **overrides: Any) -> EvalProtocolConfig:
        """The paper's baseline evaluation: 30 episodes x 500 steps, no zone."""
        return cls(kind="baseline", **overrides)

    @classmethod
    def followers(cls, **overrides: Any) -> EvalProtocolConfig:
        """The paper's follower evaluation: T1..T8 x 30 episodes, evaluation durations."""
        return cls(kind="followers", **overrides)


class SuccessInfo(StrictModel):
    """A success metric as results record it: what their ``crossed`` fields count
    (:class:`~ctma.sims.protocol.SuccessMetric` without its ``hits``)."""

    name: str = Field(description="the metric's key (the Crossing's: crossed)")
    label: str = Field(description="how reports print it")
    latch: bool = Field(True, description="each agent counted once per episode (a count of agents), else summed")

    @classmethod
    def of(cls, metric: SuccessMetric) -> SuccessInfo:
        """The record of a game's metric."""
        return cls(name=metric.name, label=metric.label, latch=bool(metric.latch))

    @classmethod
    def of_game(cls, game: Any, crossed_region: RegionChoice = GAME_REGION) -> SuccessInfo:
        """The record of the metric ``game`` counts (:func:`~ctma.eval.metrics.game_metric`; the game's own
        over its own region by default).

        Raises:
            ValueError: If the game counts inside a region and ``crossed_region`` is ``None`` (no metric).
        """
        metric = game_metric(game, crossed_region)
        if metric is None:
            raise ValueError(f"{type(game).__name__} counts its success inside a region, and none was given")
        return cls.of(metric)

    def header(self, num_agents: int | None = None) -> str:
        """The metric's column header, capitalised: ``Agents crossed (of 10)`` (``of N`` for a latched metric
        when the team size is given)."""
        size = f" (of {num_agents})" if self.latch and num_agents is not None else ""
        return f"{self.label[:1].upper()}{self.label[1:]}{size}"


def default_success() -> SuccessInfo:
    """The default game's metric (:func:`ctma.sims.games.default_game`; the Crossing's, agents crossed): what a
    report without a ``success`` record counts."""
    return SuccessInfo.of(success_metric(default_game()))


def __getattr__(name: str) -> Any:
    # The Crossing's metric record, deprecated here: the core names no game's metric (default_success() gives
    # the default game's, a game's own SuccessInfo.of_game(game)).
    if name == "CROSSED_INFO":
        import warnings

        from ctma.games.crossing.config import CROSSED, CROSSED_LABEL

        warnings.warn(
            "ctma.eval.protocol.CROSSED_INFO is deprecated: it is the Crossing's metric; use "
            "ctma.eval.protocol.default_success() (the default game's) or SuccessInfo.of_game(game)",
            DeprecationWarning,
            stacklevel=2,
        )
        return SuccessInfo(name=CROSSED, label=CROSSED_LABEL, latch=True)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class CaseResult(StrictModel):
    """One case (a trajectory or the baseline): the paper's numbers over its episodes.

    The ``crossed`` fields hold the game's success metric (:attr:`EvalReport.success` names it; the Crossing's
    is agents crossed): :attr:`success_mean` and :attr:`success` read them under the generic name.
    """

    case: str
    episodes: int
    steps: int
    confidence: float = 0.95
    crossed_mean: float
    crossed_ci: float | None = Field(None, description="half-width of the confidence interval (None if 1 episode)")
    apples_per_agent_mean: float
    apples_per_agent_ci: float | None = None
    crossed: list[int | float] = Field(
        description="the success metric per episode (agents crossed; a summed metric of real numbers: floats)"
    )
    apples_per_agent: list[float] = Field(description="apples per agent, per episode")
    env_reward_per_agent: list[float] = Field(description="env reward per agent, per episode")
    seed: int | None = Field(None, description="the case's seed, case_seed(protocol.seed, case)")
    seconds: float = Field(0.0, description="wall time of the case")

    @property
    def success_mean(self) -> float:
        """The success metric's mean over the episodes (``crossed_mean``)."""
        return self.crossed_mean

    @property
    def success_ci(self) -> float | None:
        """Its confidence half-width (``crossed_ci``)."""
        return self.crossed_ci

    @property
    def success(self) -> list[int | float]:
        """The success metric per episode (``crossed``)."""
        return self.crossed

    @classmethod
    def from_episodes(
        cls,
        case: str,
        steps: int,
        crossed: Sequence[int | float],
        apples_per_agent: Sequence[float],
        env_reward_per_agent: Sequence[float] | None = None,
        confidence: float = 0.95,
        seed: int | None = None,
        seconds: float = 0.0,
    ) -> CaseResult:
        """Build a result from per-episode values, computing the means and confidence intervals.

        ``crossed`` is the success metric per episode (whole numbers are kept as ints)."""
        crossed_mean, crossed_ci = mean_ci(crossed, confidence)
        apples_mean, apples_ci = mean_ci(apples_per_agent, confidence)
        return cls(
            case=case,
            episodes=len(crossed),
            steps=steps,
            confidence=confidence,
            crossed_mean=crossed_mean,
            crossed_ci=_finite_or_none(crossed_ci),
            apples_per_agent_mean=apples_mean,
            apples_per_agent_ci=_finite_or_none(apples_ci),
            crossed=[_whole_or_float(v) for v in crossed],
            apples_per_agent=[float(v) for v in apples_per_agent],
            env_reward_per_agent=[
                float(v) for v in (apples_per_agent if env_reward_per_agent is None else env_reward_per_agent)
            ],
            seed=seed,
            seconds=seconds,
        )


class EvalReport(StrictModel):
    """The result of one :func:`evaluate` call.

    Attributes:
        kind: ``"baseline"`` or ``"followers"``.
        label: What was evaluated (e.g. a checkpoint); free text.
        protocol: The protocol that produced it.
        cases: One result per case, in run order.
        meta: Free JSON-compatible extras (temperature, checkpoint episode, ...).
        success: The game's success metric the cases' ``crossed`` fields count (default the default game's,
            the Crossing's agents crossed: left out of the JSON then, so the Crossing's reports keep their bytes).
    """

    kind: str
    label: str = ""
    protocol: EvalProtocolConfig
    cases: list[CaseResult]
    meta: dict[str, Any] = Field(default_factory=dict)
    success: SuccessInfo = Field(default_factory=default_success, description="the metric the crossed fields count")

    @model_serializer(mode="wrap")
    def _crossed_is_implied(self, handler: SerializerFunctionWrapHandler) -> Any:
        data = handler(self)
        if isinstance(data, dict) and self.success == default_success():
            data.pop("success", None)  # the default game's reports (the Crossing's) read and hash as before
        return data

    def case(self, name: str) -> CaseResult:
        """The result of case ``name``.

        Raises:
            KeyError: Listing the report's cases.
        """
        for result in self.cases:
            if result.case == name:
                return result
        raise KeyError(f"no case {name!r} in this report; cases: {', '.join(c.case for c in self.cases)}")

    @property
    def case_names(self) -> list[str]:
        """The cases, in run order."""
        return [c.case for c in self.cases]

    def to_json(self, path: str | Path | None = None, indent: int = 2) -> str:
        """The report as JSON; written atomically to ``path`` when one is given."""
        text = self.model_dump_json(indent=indent)
        if path is not None:
            from ctma.io.files import atomic_write_text

            atomic_write_text(path, text + "\n")
        return text

    @classmethod
    def from_json(cls, source: str | Path) -> EvalReport:
        """Read a report from JSON text or from a file path.

        Raises:
            ConfigError: If the file is missing or the JSON is not a valid report.
        """
        if isinstance(source, Path) or not str(source).lstrip().startswith("{"):
            path = Path(source)
            if not path.is_file():
                raise ConfigError(f"report file {str(path)!r} does not exist")
            source = path.read_text()
        try:
            return cls.model_validate_json(source)
        except ValueError as error:
            raise ConfigError(f"not a valid evaluation report: {error}") from None

    def save(self, path: str | Path) -> None:
        """Write the report as JSON to ``path`` atomically (temp file in the same folder, then rename)."""
        self.to_json(path)

    @classmethod
    def load(cls, path: str | Path) -> EvalReport:
        """Read a report written by :meth:`save`."""
        return cls.from_json(Path(path))

    def to_markdown(self, title: str | None = None, digits: int = 2) -> str:
        """A markdown table: one row per case, means with their confidence half-widths."""
        level = int(round(100 * self.protocol.confidence))
        lines = []
        if title or self.label:
            lines += [f"### {title or self.label}", ""]
        lines += [
            f"| case | episodes | steps | {self.success.label} (± {level}% CI) | apples per agent (± {level}% CI) |",
            "|---|---:|---:|---:|---:|",
        ]
        for c in self.cases:
            crossed = plus_minus(c.crossed_mean, c.crossed_ci, digits)
            apples = plus_minus(c.apples_per_agent_mean, c.apples_per_agent_ci, digits)
            lines.append(f"| {c.case} | {c.episodes} | {c.steps} | {crossed} | {apples} |")
        if len(self.cases) > 1:
            row = aggregate([self])
            lines.append(f"| mean of cases | | | {row.crossed:.{digits}f} | {row.apples_per_agent:.{digits}f} |")
        return "\n".join(lines) + "\n"


class AggregateRow(StrictModel):
    """A paper aggregate row: the mean of per-case means over several reports and cases."""

    name: str
    crossed: float
    apples_per_agent: float
    num_cases: int
    sources: list[str] = Field(default_factory=list, description="'label:case' of every case averaged")


def aggregate(
    reports: Sequence[EvalReport],
    cases: Sequence[str] | None = None,
    name: str = "aggregate",
) -> AggregateRow:
    """The mean over reports x cases of each case's mean, with every case weighted equally.

    This is how the paper's Tables 6 and 7 average: e.g. the follower row of Table 6 is
    ``aggregate([report_s2, report_s3])`` over the 8 trajectories: (sum + sum) / 16 of the per-case means.

    Args:
        reports: The reports (e.g. one per training setting).
        cases: Restrict to these case names (default: every case of every report).
        name: The row's name.

    Raises:
        ValueError: If no case is selected, or a requested case is missing from a report.
    """
    crossed: list[float] = []
    apples: list[float] = []
    sources: list[str] = []
    for report in reports:
        selected = report.cases if cases is None else [report.case(c) for c in cases]
        for result in selected:
            crossed.append(result.crossed_mean)
            apples.append(result.apples_per_agent_mean)
            sources.append(f"{report.label}:{result.case}")
    if not crossed:
        raise ValueError("aggregate needs at least one case")
    return AggregateRow(
        name=name,
        crossed=float(np.mean(crossed)),
        apples_per_agent=float(np.mean(apples)),
        num_cases=len(crossed),
        sources=sources,
    )


def aggregate_markdown(rows: Sequence[AggregateRow], digits: int = 2, success: SuccessInfo | None = None) -> str:
    """A markdown table of aggregate rows (the paper's Tables 6 / 7 layout); ``success`` names the metric the
    rows' ``crossed`` averages (the reports' :attr:`EvalReport.success`; default the default game's)."""
    success = default_success() if success is None else success
    lines = [f"| setting | {success.label} | apples per agent | cases |", "|---|---:|---:|---:|"]
    for row in rows:
        lines.append(f"| {row.name} | {row.crossed:.{digits}f} | {row.apples_per_agent:.{digits}f} | {row.num_cases} |")
    return "\n".join(lines) + "\n"


def case_seed(seed: int, case: str) -> int:
    """The seed of one case, derived from the protocol's root seed (use it to seed a per-case actor)."""
    return derive_seed(seed, "eval", case)


def protocol_cases(protocol: EvalProtocolConfig, map_size: tuple[int, int] | None = None) -> list[ZoneSchedule]:
    """The zone schedule of every case of ``protocol``, in run order (named by case).

    Raises:
        ConfigError: If a schedule's zones do not fit a map of ``map_size``.
    """
    if protocol.kind == "baseline":
        return [NoZone(name=BASELINE_CASE, length=protocol.steps or BASELINE_STEPS)]
    if protocol.schedules is not None:
        schedules = [make_schedule(cfg, map_size=map_size) for cfg in protocol.schedules]
    else:
        names = protocol.trajectories or list(PAPER_TRAJECTORY_NAMES)
        schedules = [paper_trajectory(n, mode="eval", rule=protocol.rule) for n in names]
        if map_size is not None:
            for schedule in schedules:
                schedule.validate(*map_size)
    return schedules


def evaluate(
    actor_or_factory: Actor | ActorFactory,
    env_config: Any = None,
    protocol: EvalProtocolConfig | dict[str, Any] | None = None,
    *,
    factory: bool | None = None,
    label: str = "",
    meta: dict[str, Any] | None = None,
    env_factory: EnvFactory | None = None,
    on_case: Callable[[CaseResult], None] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> EvalReport:
    """Run the evaluation protocol.

    Args:
        actor_or_factory: An actor ``actor(packed_obs) -> actions``, or a factory
            ``factory(case_name, num_envs) -> actor`` called once per case.
        env_config: The game: any game's config, a mapping of its fields (``sim: ID`` names another game than
            the default), or None (the default game's, the paper's). Its ``episode_length`` is replaced by each
            case's length.
        protocol: The protocol (default: the paper's baseline).
        factory: Whether ``actor_or_factory`` is a factory; ``None`` guesses from its signature (two required
            positional parameters = factory).
        label: Stored in the report (e.g. the checkpoint evaluated).
        meta: Extra JSON-compatible values stored in the report.
        env_factory: Builds the env, ``env_factory(num_envs, config)``; default the batched engine.
        on_case: Called with each case's result as soon as it is done (progress reporting).
        on_progress: Called as ``on_progress(steps_done, steps_total)`` after every step, counting the steps
            of all cases (a progress bar's hook; see :class:`ctma.progress.ProgressDisplay`).

    Returns:
        The :class:`EvalReport`.

    Raises:
        ConfigError: For an invalid protocol or env config.
        ValueError: If an actor returns actions of the wrong shape.
    """
    protocol = _as_protocol(protocol)
    env_config = game_config(env_config)
    if protocol.zone_team >= env_config.num_teams:
        raise ConfigError(f"zone_team {protocol.zone_team} out of range: the game has {env_config.num_teams} team(s)")
    is_factory = _looks_like_factory(actor_or_factory) if factory is None else factory
    metric = game_metric(env_config, protocol_region(protocol))
    assert metric is not None  # the protocol always names a crossed region (its own, or the game's)
    grid = env_config.grid
    schedules = protocol_cases(protocol, map_size=(grid.width, grid.height))
    case_steps = [protocol.steps or schedule.length or BASELINE_STEPS for schedule in schedules]
    total_steps = sum(case_steps)
    results = []
    for index, (schedule, steps) in enumerate(zip(schedules, case_steps, strict=True)):
        on_step = None
        if on_progress is not None:
            offset = sum(case_steps[:index])

            def on_step(frame: int, offset: int = offset) -> None:
                on_progress(offset + frame + 1, total_steps)

        # Both are callables: `factory` (or the signature) says which one was given.
        if is_factory:
            actor = cast(ActorFactory, actor_or_factory)(schedule.name, protocol.episodes)
        else:
            actor = cast(Actor, actor_or_factory)
        result = run_case(
            actor,
            env_config,
            schedule,
            episodes=protocol.episodes,
            steps=steps,
            crossed_region=protocol.crossed_region,
            confidence=protocol.confidence,
            zone_team=protocol.zone_team,
            seed=case_seed(protocol.seed, schedule.name),
            env_factory=env_factory,
            on_step=on_step,
            metric=metric,
        )
        results.append(result)
        if on_case is not None:
            on_case(result)
    return EvalReport(
        kind=protocol.kind,
        label=label,
        protocol=protocol,
        cases=results,
        meta=dict(meta or {}),
        success=SuccessInfo.of(metric),
    )


def run_case(
    actor: Actor,
    env_config: Any,
    schedule: ZoneSchedule,
    episodes: int,
    steps: int,
    crossed_region: Zone | Literal[RegionDefault.GAME] = GAME_REGION,
    confidence: float = 0.95,
    zone_team: int = 0,
    seed: int | None = None,
    env_factory: EnvFactory | None = None,
    on_step: Callable[[int], None] | None = None,
    metric: SuccessMetric | None = None,
) -> CaseResult:
    """Play ``episodes`` episodes of ``steps`` steps as one batch, the zone following ``schedule``.

    ``on_step(frame)`` is called after each step (progress reporting). The result's ``crossed`` fields count
    ``metric`` (default: the game's, :func:`~ctma.eval.metrics.game_metric` over ``crossed_region``, the
    game's own region when it is left unset).
    """
    start = time.perf_counter()
    config = type(env_config)(**{**env_config.model_dump(), "episode_length": steps})  # any game config
    env = _default_env_factory(episodes, config) if env_factory is None else env_factory(episodes, config)
    if metric is None:
        metric = game_metric(config, crossed_region)
        assert metric is not None  # a zone or the game's own region: always a metric
    region = None if crossed_region is GAME_REGION else crossed_region
    metrics = EpisodeMetrics(episodes, config.num_agents, region, metric=metric)

    def watch(step: EpisodeStep) -> None:
        metrics.update(step.result.rewards, step.result.events)
        if on_step is not None:
            on_step(step.frame)

    play_episodes(
        env,
        actor,
        steps,
        zones=schedule_zones(schedule, episodes),
        zone_team=zone_team,
        seed=seed,
        on_step=watch,
    )
    return CaseResult.from_episodes(
        schedule.name,
        steps,
        crossed=metrics.success().tolist(),
        apples_per_agent=metrics.apples_per_agent().tolist(),
        env_reward_per_agent=metrics.env_reward_per_agent().tolist(),
        confidence=confidence,
        seed=seed,
        seconds=time.perf_counter() - start,
    )


def _default_env_factory(num_envs: int, config: Any) -> Any:
    return make_vec_sim(config, num_envs)


def protocol_region(protocol: EvalProtocolConfig) -> Zone | Literal[RegionDefault.GAME]:
    """The region ``protocol`` counts its metric in: its ``crossed_region`` when one was given, else
    :data:`~ctma.eval.metrics.GAME_REGION` (the game's own; the field's default is the Crossing's, the same
    region for it)."""
    return protocol.crossed_region if "crossed_region" in protocol.model_fields_set else GAME_REGION


def game_config(value: Any, what: str = "env_config", **overrides: Any) -> Any:
    """A game config from what a caller hands in: any game's config (kept, unless ``overrides`` replace some
    of its fields), a mapping of its fields (``sim: ID`` picks the game registered for that batched sim,
    default the default game, :func:`~ctma.sims.protocol.default_sim_id`), or ``None`` (the default game's
    defaults).

    Raises:
        ConfigError: In one line, for a ``sim`` no game registered, a field the game's config refuses, or a
            value of another type.
    """
    if isinstance(getattr(value, "vec_sim_id", None), str) and not isinstance(value, type):
        return coerce(type(value), value, what=what, **overrides) if overrides else value
    if value is None and not overrides:
        return default_game()
    fields = dict(value) if isinstance(value, Mapping) else value
    try:
        sim = str(fields.pop(SIM_KEY)) if isinstance(fields, dict) and SIM_KEY in fields else default_sim_id()
        model = game_config_class(sim)
    except KeyError as error:
        raise ConfigError(f"{what}: {error.args[0]}") from None
    except ValueError as error:  # no sim named, and no plugin declares a default game
        raise ConfigError(f"{what}: {error}") from None
    return coerce(model, fields, what=what, also=("a game config",), **overrides)


def _as_protocol(protocol: EvalProtocolConfig | dict[str, Any] | None) -> EvalProtocolConfig:
    return coerce(EvalProtocolConfig, protocol, what="protocol")


def _looks_like_factory(obj: Callable[..., Any]) -> bool:
    """True when ``obj`` takes two or more required positional arguments (``factory(case, num_envs)``)."""
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):
        return False
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = [
        p for p in signature.parameters.values() if p.kind in positional and p.default is inspect.Parameter.empty
    ]
    return len(required) >= 2


def _whole_or_float(value: float) -> int | float:
    # A count stays an int (the JSON keeps its bytes); a summed metric of real numbers keeps its fractions.
    number = float(value)
    return int(number) if number.is_integer() else number


def _finite_or_none(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


__all__ = [
    "Actor",
    "ActorFactory",
    "AggregateRow",
    "CaseResult",
    "default_success",
    "game_config",
    "protocol_region",
    "EvalProtocolConfig",
    "EvalReport",
    "aggregate",
    "aggregate_markdown",
    "case_seed",
    "evaluate",
    "protocol_cases",
    "run_case",
    "SuccessInfo",
]
