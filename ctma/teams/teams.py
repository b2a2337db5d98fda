"""Teams that can be evaluated: networks with their spec (:class:`NetworkTeam`, a training run's checkpoint or
a shipped team) and the team a pipeline's strategist chose (:class:`PipelineTeam`), and their evaluation
(:class:`TeamEvaluation`).

Each team evaluates the way its source published it, so the default evaluation of a team reproduces its own
numbers: a training run's checkpoint as ``ctma train``'s evaluation does (the grid's rows), a pipeline's team
as the pipeline's evaluate step does (its ``eval.json`` row).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer

from ctma.config import ConfigError, StrictModel, build
from ctma.eval.leader import evaluate_leader
from ctma.eval.metrics import plus_minus
from ctma.eval.protocol import (
    EvalProtocolConfig,
    EvalReport,
    SuccessInfo,
    aggregate,
    default_success,
    evaluate,
    protocol_region,
)
from ctma.learn.networks import BatchedTeamPolicy
from ctma.roles.base import Actor, ActorFactory, Follower
from ctma.seeding import derive_seed
from ctma.teams.spec import SEED_RULE_TEXT, TeamSpec, follower_record, tensor_files

TeamKind = Literal["pretrained", "directory", "train", "pipeline"]
Progress = Callable[[int, int], None]
"""``on_progress(steps_done, steps_total)``."""


class CaseScore(StrictModel):
    """One case of an evaluation (the baseline's one case, or one zone trajectory)."""

    case: str
    crossed_mean: float
    crossed_ci: float | None
    apples_per_agent_mean: float
    apples_per_agent_ci: float | None
    crossed: list[int | float] = Field(
        description="the success metric per episode (agents crossed; a summed metric of real numbers: floats)"
    )
    apples_per_agent: list[float] = Field(description="apples per agent, per episode")


class TeamEvaluation(StrictModel):
    """The paper's two numbers for a team, with their confidence intervals (half-widths over episodes): the
    game's success metric (in the ``crossed`` fields, named by :attr:`success`; the Crossing's: agents crossed)
    and the apples (food) per agent.

    With several cases (a follower protocol's trajectories) the means are the mean of the case means, as the
    paper's tables average, and the intervals are ``None``.
    """

    team: str = Field(..., description="the TEAM evaluated (pretrained:NAME or a run directory)")
    kind: TeamKind
    label: str = Field(..., description="what the team is (e.g. the run and checkpoint)")
    seed: int = Field(..., description="the evaluation seed S")
    seed_rule: str = Field(..., description="how S seeds the actors")
    episodes: int
    steps: int
    protocol: dict[str, Any] = Field(..., description="the evaluation: its kind, game and settings")
    confidence: float
    crossed_mean: float
    crossed_ci: float | None
    apples_per_agent_mean: float
    apples_per_agent_ci: float | None
    cases: list[CaseScore]
    ctma_version: str
    success: SuccessInfo = Field(
        default_factory=default_success,
        description="the game's success metric the crossed fields count (left out of the JSON for the default game's)",
    )

    @model_serializer(mode="wrap")
    def _crossed_is_implied(self, handler: SerializerFunctionWrapHandler) -> Any:
        data = handler(self)
        if isinstance(data, dict) and self.success == default_success():
            data.pop("success", None)  # the Crossing's evaluations (the shipped teams' rows) keep their bytes
        return data

    def to_json(self, path: str | Path | None = None) -> str:
        """The evaluation as JSON; written atomically to ``path`` when one is given."""
        text = self.model_dump_json(indent=2) + "\n"
        if path is not None:
            from ctma.io.files import atomic_write_text

            atomic_write_text(path, text)
        return text

    def to_markdown(self) -> str:
        """A one-row markdown table (plus the cases when there are several)."""
        level = int(round(100 * self.confidence))
        lines = [
            f"### {self.team}: {self.label}",
            "",
            f"{self.protocol['description']}; seed {self.seed} ({self.seed_rule})",
            "",
            f"| case | episodes | steps | {self.success.label} (± {level}% CI) | apples per agent (± {level}% CI) |",
            "|---|---:|---:|---:|---:|",
        ]
        for case in self.cases:
            lines.append(
                f"| {case.case} | {self.episodes} | {self.steps} | {plus_minus(case.crossed_mean, case.crossed_ci)} "
                f"| {plus_minus(case.apples_per_agent_mean, case.apples_per_agent_ci)} |"
            )
        if len(self.cases) > 1:
            lines.append(f"| mean of cases | | | {self.crossed_mean:.2f} | {self.apples_per_agent_mean:.2f} |")
        return "\n".join(lines) + "\n"


class Team(ABC):
    """A team to evaluate.

    Attributes:
        source: The TEAM argument it was loaded from.
        kind: ``pretrained``, ``directory`` (an exported team directory), ``train`` or ``pipeline``.
        label: What the team is, in words.
    """

    source: str
    kind: TeamKind
    label: str

    @property
    @abstractmethod
    def default_seed(self) -> int:
        """The seed of the team's own evaluation."""

    @abstractmethod
    def evaluate(
        self, seed: int | None = None, episodes: int | None = None, on_progress: Progress | None = None
    ) -> TeamEvaluation:
        """Run the team's evaluation.

        Args:
            seed: The evaluation seed S (default :attr:`default_seed`: the team's own published evaluation).
            episodes: Episodes per case (default: the evaluation's, 30 for the paper's).
            on_progress: Called with the steps done and in total, where the evaluation reports them.
        """


class NetworkTeam(Team):
    """Follower networks with their :class:`TeamSpec`: a training run's checkpoint, or a shipped team.

    Its actors are rebuilt by its follower (:meth:`~ctma.roles.base.Follower.restore_team_part` of the one
    ``team.json`` records, else of the built-in its layout implies: :func:`~ctma.teams.spec.follower_record`),
    so a plugin's follower acts as a built-in does once its plugin is loaded.

    Args:
        spec: The spec (for a training run, made from the run; for a shipped team, its ``team.json``).
        policy: The followers' main networks (``spec.networks``; a handoff team's first networks).
        source: The TEAM argument.
        kind: ``train``, ``pretrained`` or ``directory``.
        device: Where the networks act.
        then_policy: A handoff team's second networks (``spec.handoff.networks``); ``None`` otherwise.
        after_policy: A handoff team's networks after the handoff (``spec.handoff.after_networks``), if it has
            its own.
        networks: The spec's other tensor files by name (instead of, or beside, ``then_policy`` and
            ``after_policy``).

    Raises:
        ConfigError: If the networks are not those the spec names, or its follower is not registered or cannot
            be restored.
    """

    def __init__(
        self,
        spec: TeamSpec,
        policy: BatchedTeamPolicy,
        source: str,
        kind: TeamKind,
        device: Any = "cpu",
        then_policy: BatchedTeamPolicy | None = None,
        after_policy: BatchedTeamPolicy | None = None,
        networks: Mapping[str, BatchedTeamPolicy] | None = None,
    ) -> None:
        if policy.num_members != spec.num_agents:
            raise ConfigError(f"team {source}: {policy.num_members} networks' members for {spec.num_agents} agents")
        files = {**dict(networks or {}), spec.networks.file: policy}
        for given, entry in ((then_policy, spec.handoff and spec.handoff.networks),
                             (after_policy, spec.handoff and spec.handoff.after_networks)):
            if given is not None:
                if not entry:
                    raise ConfigError(f"team {source}: networks after the handoff go with a spec that names them")
                files[entry.file] = given
        named = [entry.file for entry in tensor_files(spec)]
        if sorted(files) != sorted(named):
            raise ConfigError(f"team {source}: networks for the tensor files {sorted(files)}, its spec names {named}")
        self.spec = spec
        self.files = {file: files[file].to(device) for file in named}
        self.policy = self.files[spec.networks.file]
        self.source = source
        self.kind = kind
        self.label = _networks_label(spec) + (f" led by {spec.leader.label}" if spec.leader is not None else "")
        self._actors = _restore_follower(spec, self.files, source)

    @property
    def networks(self) -> dict[str, BatchedTeamPolicy]:
        """The tensor files other than the main networks, by name."""
        return {file: policy for file, policy in self.files.items() if file != self.spec.networks.file}

    @property
    def then_policy(self) -> BatchedTeamPolicy | None:
        """A handoff team's second networks (``None`` for another team)."""
        return None if self.spec.handoff is None else self.files[self.spec.handoff.networks.file]

    @property
    def after_policy(self) -> BatchedTeamPolicy | None:
        """A handoff team's own networks after the handoff (``None`` when it has none)."""
        after = None if self.spec.handoff is None else self.spec.handoff.after_networks
        return None if after is None else self.files[after.file]

    @property
    def default_seed(self) -> int:
        return self.spec.evaluation.seed

    def actor(self, seed: int) -> Actor:
        """A sampling actor of the team, seeded ``seed``, as its follower rebuilds it (a built-in's: a
        :class:`~ctma.learn.rollout.PolicyActor`, a handoff team's :class:`~ctma.roles.handoff.HandoffActor`)."""
        return self._actors(seed)

    def make_leader(self) -> Any:
        """A fresh instance of the team's leader (``NoLeader`` for a team without one); reset it before use."""
        from ctma.roles.base import Leader
        from ctma.roles.leaders import NoLeader

        if self.spec.leader is None:
            return NoLeader()
        return Leader.restore_team_part(self.spec.leader)

    def one_episode(self, seed: int | None = None) -> tuple[Any, Actor, Any]:
        """The leader (reset for one env), the follower actor and the game of one evaluation episode, seeded
        by the team's rule: ``ctma.report.team_gif(*team.one_episode(), path)`` draws the team."""
        from ctma.roles.world import Problem

        evaluation = self.spec.evaluation
        seed = self.default_seed if seed is None else int(seed)
        game = self.spec.game.model_copy(update={"episode_length": evaluation.protocol.steps or 500})
        leader = self.make_leader()
        if evaluation.kind == "protocol":
            base = derive_seed(seed, "eval", evaluation.checkpoint or 0)
            leader.reset(None, num_envs=1, seed=base, env_config=game)
            return leader, self.actor(derive_seed(base, "baseline")), game
        eval_seed = derive_seed(seed, "evaluate")
        problem = Problem.model_validate(self.spec.problem) if self.spec.problem is not None else None
        leader.reset(problem, num_envs=1, seed=derive_seed(eval_seed, "leader"), env_config=game)
        return leader, self.actor(derive_seed(eval_seed, "follower")), game

    def evaluate(
        self, seed: int | None = None, episodes: int | None = None, on_progress: Progress | None = None
    ) -> TeamEvaluation:
        evaluation = self.spec.evaluation
        seed = self.default_seed if seed is None else int(seed)
        protocol = _with_episodes(evaluation.protocol, episodes)
        if evaluation.kind == "protocol":
            base = derive_seed(seed, "eval", evaluation.checkpoint or 0)

            def factory(case: str, num_envs: int) -> Actor:
                return self.actor(derive_seed(base, case))

            report = evaluate(
                factory, self.spec.game, protocol, factory=True, label=self.label, on_progress=on_progress
            )
            return _from_report(self, report, seed, _describe(protocol, self.spec.game, None))
        region = protocol_region(protocol)
        from ctma.roles.world import Problem

        assert self.spec.leader is not None  # a spec of kind leader has one
        leader = self.make_leader()
        problem = Problem.model_validate(self.spec.problem) if self.spec.problem is not None else None
        steps = protocol.steps or 500
        game = self.spec.game.model_copy(update={"episode_length": steps})
        result = evaluate_leader(
            leader,
            lambda num_envs, actor_seed: self.actor(actor_seed),
            game,
            protocol.episodes,
            steps,
            region,
            derive_seed(seed, "evaluate"),
            problem=problem,
            confidence=protocol.confidence,
        )
        description = _describe(protocol, game, self.spec.leader.label)
        return _from_leader_result(self, result, seed, protocol, description, SuccessInfo.of_game(game, region))


class PipelineTeam(Team):
    """The team a pipeline run's strategist chose, evaluated as the pipeline's evaluate step evaluates it.

    Args:
        path: The pipeline run directory (its strategist step finished).
        device: Where the followers' networks act.
    """

    def __init__(self, path: str | Path, device: Any = "cpu") -> None:
        from ctma.config import load_config, load_yaml
        from ctma.pipeline import PipelineConfig, RunLayout
        from ctma.pipeline.steps import load_strategist, load_world
        from ctma.roles.strategist import pair_name

        self.layout = RunLayout(Path(path))
        # What the team is read from must be what the pipeline wrote: its config, its steps' artifacts.
        self.layout.check_contained(self.layout.own_paths())
        self.layout.check_config_file()
        self.layout.check_artifacts(("scout", "followers", "leaders", "strategist"))
        self.config = load_config(PipelineConfig, load_yaml(self.layout.path / "config.yaml"))
        self.strategist = load_strategist(self.layout)
        self.problem = self.strategist.perceive(load_world(self.layout))
        self.choice = self.strategist.choose(self.problem)
        self.device = device
        self.source = str(path)
        self.kind = "pipeline"
        self.label = f"CTMA team ({pair_name(self.choice)}) of pipeline {self.config.name!r}"

    @property
    def default_seed(self) -> int:
        return int(self.config.seed)

    def evaluate(
        self, seed: int | None = None, episodes: int | None = None, on_progress: Progress | None = None
    ) -> TeamEvaluation:
        seed = self.default_seed if seed is None else int(seed)
        settings = self.config.evaluation
        episodes = settings.episodes if episodes is None else int(episodes)
        if episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {episodes}")
        game = self.config.game.model_copy(update={"episode_length": settings.steps})
        eval_seed = derive_seed(seed, "evaluate")
        # The pipeline's evaluate step: the strategist builds its chosen team, one batch of leader episodes.
        leader, actor = self.strategist.team(self.choice, self.problem, game, episodes, eval_seed)
        result = evaluate_leader(
            leader, actor, game, episodes, settings.steps, self.config.crossed_region, eval_seed,
            problem=self.problem,
        )
        protocol = EvalProtocolConfig(
            kind="baseline", episodes=episodes, steps=settings.steps, crossed_region=self.config.crossed_region
        )
        description = _describe(protocol, game, f"the strategist's choice {self.choice.leader_id}")
        success = SuccessInfo.of_game(game, self.config.crossed_region)
        return _from_leader_result(self, result, seed, protocol, description, success)


def _restore_follower(spec: TeamSpec, files: Mapping[str, BatchedTeamPolicy], source: str) -> ActorFactory:
    """The team's actors, rebuilt by the follower class its spec names (through the registry, never by id).

    Raises:
        ConfigError: If that follower is not registered (naming the plugin option) or cannot restore a team.
    """
    from ctma import registry

    record = follower_record(spec)
    try:
        target = registry.spec("follower", record.id).entry_point
    except KeyError:
        raise ConfigError(
            f"team {source}: its follower {record.id!r} is not registered; load the plugin that registers it "
            "(ctma --plugin MODULE_OR_FILE evaluate TEAM)"
        ) from None
    if not (isinstance(target, type) and issubclass(target, Follower)):
        raise ConfigError(f"team {source}: follower id {record.id!r} is registered to {target!r}, not a Follower")
    return target.restore_team_part(spec, files)


# ---------------------------------------------------------------------- results


def _networks_label(spec: TeamSpec) -> str:
    """The team's networks in one short line, each trained team by name (``preset/run@checkpoint`` and its
    culture), in the order they act; how they hand over is in ``team.json`` (its ``description`` and
    ``handoff``)."""

    def source(p: Any, culture: str) -> str:
        return f"{p.preset}/{p.run_label}@{p.checkpoint_episode} ({culture})"

    if spec.handoff is not None:
        first = source(spec.provenance, spec.culture.id)
        then = source(spec.handoff.provenance, spec.handoff.culture.id)
        names = [then, first] if spec.handoff.follow_from else [first, then]
        if spec.handoff.after_networks is not None:
            names.append(spec.handoff.after_networks.file)
        kind = "late call" if spec.handoff.follow_from else "handoff"
        return f"{kind}: " + " → ".join(names)
    if not spec.parts:
        main = f"{spec.provenance.preset}/{spec.provenance.run_label}@{spec.provenance.checkpoint_episode}"
        # A follower's own tensor files (a composed team's other policies) by name: the label shows they act too.
        own = [entry.file for entry in spec.follower.networks] if spec.follower is not None else []
        return " + ".join([main, *own])
    shares = [f"{len(part.agents)} agents of {source(part.provenance, part.culture.id)}" for part in spec.parts]
    return "split: " + " + ".join(shares)


def _with_episodes(protocol: EvalProtocolConfig, episodes: int | None) -> EvalProtocolConfig:
    if episodes is None:
        return protocol
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    return build(EvalProtocolConfig, {**protocol.model_dump(), "episodes": int(episodes)})


def _describe(protocol: EvalProtocolConfig, game: Any, leader: str | None) -> dict[str, Any]:
    """The evaluation in words and fields, for the JSON."""
    map_name = getattr(game, "map", None)
    map_text = map_name if isinstance(map_name, str) and "\n" not in map_name else "a custom map"
    rules = getattr(game, "rules", None)
    if leader is not None:
        zone = f"the team's leader ({leader}) moving the zone"
    elif protocol.kind == "baseline":
        zone = "no zone"
    else:
        zone = "the zone moved along the protocol's trajectories"
    steps = protocol.steps or 500
    description = f"{protocol.episodes} episodes x {steps} steps on {map_text}"
    description += f", {rules!r} rules" if rules is not None else ""
    return {
        "description": f"{description}, {zone}",
        "kind": "leader" if leader is not None else protocol.kind,
        "game": game.model_dump(mode="json"),
        "settings": protocol.model_dump(mode="json"),
    }


def _version() -> str:
    from ctma.version import __version__

    return __version__


def _from_report(team: Team, report: EvalReport, seed: int, protocol: dict[str, Any]) -> TeamEvaluation:
    cases = [
        CaseScore(
            case=c.case,
            crossed_mean=c.crossed_mean,
            crossed_ci=c.crossed_ci,
            apples_per_agent_mean=c.apples_per_agent_mean,
            apples_per_agent_ci=c.apples_per_agent_ci,
            crossed=c.crossed,
            apples_per_agent=c.apples_per_agent,
        )
        for c in report.cases
    ]
    row = aggregate([report])
    one = cases[0] if len(cases) == 1 else None
    return TeamEvaluation(
        team=team.source,
        kind=team.kind,
        label=team.label,
        seed=seed,
        seed_rule=SEED_RULE_TEXT["train-checkpoint"],
        episodes=report.cases[0].episodes,
        steps=report.cases[0].steps,
        protocol=protocol,
        confidence=report.protocol.confidence,
        crossed_mean=row.crossed,
        crossed_ci=one.crossed_ci if one else None,
        apples_per_agent_mean=row.apples_per_agent,
        apples_per_agent_ci=one.apples_per_agent_ci if one else None,
        cases=cases,
        ctma_version=_version(),
        success=report.success,
    )


def _from_leader_result(
    team: Team,
    result: dict[str, Any],
    seed: int,
    protocol: EvalProtocolConfig,
    description: dict[str, Any],
    success: SuccessInfo,
) -> TeamEvaluation:
    case = CaseScore(
        case="leader",
        crossed_mean=result["crossed_mean"],
        crossed_ci=result["crossed_ci"],
        apples_per_agent_mean=result["apples_per_agent_mean"],
        apples_per_agent_ci=result["apples_per_agent_ci"],
        crossed=[_whole_or_float(v) for v in result["crossed"]],
        apples_per_agent=[float(v) for v in result["apples_per_agent"]],
    )
    return TeamEvaluation(
        team=team.source,
        kind=team.kind,
        label=team.label,
        seed=seed,
        seed_rule=SEED_RULE_TEXT["pipeline"],
        episodes=int(result["episodes"]),
        steps=int(result["steps"]),
        protocol=description,
        confidence=protocol.confidence,
        crossed_mean=case.crossed_mean,
        crossed_ci=case.crossed_ci,
        apples_per_agent_mean=case.apples_per_agent_mean,
        apples_per_agent_ci=case.apples_per_agent_ci,
        cases=[case],
        ctma_version=_version(),
        success=success,
    )


def _whole_or_float(value: float) -> int | float:
    # A count stays an int (the JSON keeps its bytes); a summed metric of real numbers keeps its fractions.
    number = float(value)
    return int(number) if number.is_integer() else number


__all__ = ["CaseScore", "NetworkTeam", "PipelineTeam", "Team", "TeamEvaluation", "TeamKind"]
