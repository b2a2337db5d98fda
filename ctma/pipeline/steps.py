"""The pipeline's five steps. Each takes a :class:`StepContext` and returns its typed result.

A step reads the config, the training plan, the results of the steps before it and their artifacts (through
the run layout), writes its own artifacts and returns its :mod:`~ctma.pipeline.results` model;
:data:`STEPS` lists them in order with what each needs and which config sections it reads.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, cast

from ctma.config import ConfigError
from ctma.io.files import atomic_write_text, naming_the_file
from ctma.pipeline.config import PipelineConfig
from ctma.pipeline.layout import RunLayout
from ctma.pipeline.plan import TrainingPlan, make_plan
from ctma.pipeline.results import (
    Choice,
    EvaluateResult,
    FollowersResult,
    LeaderScoreRow,
    LeadersResult,
    ScoutResult,
    SimSummary,
    StepResult,
    StrategistResult,
)
from ctma.roles.base import PolicyChoice, make_role
from ctma.roles.trainable import Progress, StrategistLesson
from ctma.roles.world import Problem, SimSpec, WorldModel
from ctma.seeding import derive_seed

if TYPE_CHECKING:
    from ctma.eval.episodes import ZoneLeader

R = TypeVar("R", bound=StepResult)


class Messages:
    """Where steps send news and progress (the pipeline forwards both to its callbacks)."""

    def __init__(
        self,
        message: Callable[[str], None] = lambda text: None,
        progress: Callable[[str, int, int, str, str], None] = lambda *args: None,
    ) -> None:
        self.message = message
        self.progress = progress

    def task(self, name: str) -> Callable[[int, int, str, str], None]:
        """``progress(done, total, unit, status)`` of one task (a :data:`ctma.roles.trainable.Progress`)."""
        return lambda done, total, unit, status: self.progress(name, done, total, unit, status)


@dataclass
class StepContext:
    """What a step sees.

    Attributes:
        config: The pipeline config.
        plan: Its validated training settings.
        layout: The run directory (every artifact path).
        messages: Where news and progress go.
        device: Where networks train and act (``torch.device``).
        results: The results of the steps finished so far, by step name.
    """

    config: PipelineConfig
    plan: TrainingPlan
    layout: RunLayout
    messages: Messages
    device: Any
    results: dict[str, StepResult] = field(default_factory=dict)

    @property
    def seed(self) -> int:
        """The pipeline's root seed."""
        return self.config.seed

    def result(self, name: str, model: type[R]) -> R:
        """The result of finished step ``name``."""
        result = self.results[name]
        if not isinstance(result, model):
            raise TypeError(f"step {name!r} returned a {type(result).__name__}, not a {model.__name__}")
        return result

    def device_options(self) -> dict[str, Any]:
        """``{"device": ...}`` for a role's train/load off the CPU, else nothing (so that roles without a
        device option keep working on the CPU)."""
        return {} if self.device.type == "cpu" else {"device": self.device}


# ---------------------------------------------------------------------------------------------- step 1


def scout_step(context: StepContext) -> ScoutResult:
    """Scouts explore the actual game; the strategist defines the problem; the scout builds the sims."""
    config, layout = context.config, context.layout
    scout = make_role("scout", config.scout.id, config.scout.params)
    strategist = make_role("strategist", config.strategist.id, config.strategist.params)
    context.messages.message(f"scout {config.scout.label}: exploring the actual game")
    world = scout.explore(config.game, seed=derive_seed(config.seed, "scout"))  # type: ignore[attr-defined]
    problem = strategist.perceive(world)  # type: ignore[attr-defined]
    sims = scout.build_sims(world, problem)  # type: ignore[attr-defined]
    world.save(layout.world_model)
    atomic_write_text(layout.problem, problem.model_dump_json(indent=2) + "\n")
    layout.write_json(layout.sims, [s.model_dump(mode="json") for s in sims])
    return ScoutResult(
        goal=problem.goal,
        goal_zone=problem.goal_zone,
        food_in_goal=problem.food_in_goal,
        window=problem.window,
        apples_seen=len(world.apples()),
        cells_known=len(world.known_cells()),
        sims=[SimSummary(name=s.name, kind=s.kind, episode_length=s.episode_length) for s in sims],
    )


def load_world(layout: RunLayout) -> WorldModel:
    return WorldModel.load(layout.world_model)


def load_sims(layout: RunLayout) -> list[SimSpec]:
    return [SimSpec.model_validate(item) for item in layout.read_json(layout.sims)]


def perceived_problem(context: StepContext) -> Problem:
    """The strategist's problem for the actual game, perceived from the scouts' world model."""
    spec = context.config.strategist
    strategist = make_role("strategist", spec.id, spec.params)
    return strategist.perceive(load_world(context.layout))  # type: ignore[attr-defined]


# ---------------------------------------------------------------------------------------------- step 2


def followers_step(context: StepContext) -> FollowersResult:
    """Every follower candidate trains in the scouts' sims (each is a training run directory)."""
    config, layout = context.config, context.layout
    sims = load_sims(layout)
    summaries = {}
    for spec in config.followers:
        follower = make_role("follower", spec.id, spec.params)
        run_dir = layout.follower_run(spec.label)
        resume = (run_dir / "run.json").is_file()
        context.messages.message(
            f"follower {spec.label}: {'resuming' if resume else 'training'} in the scouts' sims"
        )
        summaries[spec.label] = dict(
            follower.train(  # type: ignore[attr-defined]
                sims,
                seed=derive_seed(config.seed, "followers", spec.label),
                run_dir=run_dir,
                resume=resume,
                callbacks=_follower_progress(context, spec.label, follower),
                **context.device_options(),
            )
        )
    return FollowersResult(followers=summaries)


def reusable_follower_runs(config: PipelineConfig, layout: RunLayout) -> list[Path]:
    """The follower runs of a changed followers step that their followers continue (:meth:`Follower.continues`:
    the same config, or a budget they extend exactly); the pipeline keeps them and trains only the others."""
    sims = load_sims(layout)
    kept = []
    for spec in config.followers:
        run_dir = layout.follower_run(spec.label)
        if not (run_dir / "run.json").is_file():
            continue
        follower = make_role("follower", spec.id, spec.params)
        seed = derive_seed(config.seed, "followers", spec.label)
        if follower.continues(sims, seed=seed, run_dir=run_dir):  # type: ignore[attr-defined]
            kept.append(run_dir)
    return kept


def _follower_progress(context: StepContext, label: str, follower: Any) -> list[Callable[..., None]]:
    """The progress callback of a follower's training, when its config says how many episodes it trains."""
    episodes = getattr(follower.config, "episodes", None)
    return [episode_progress(context, f"follower {label}", episodes)] if isinstance(episodes, int) else []


def follower_factory(context: StepContext, label: str) -> Callable[[int, int], Any]:
    """``factory(num_envs, seed) -> actor`` of trained follower candidate ``label`` (a fresh seeded actor)."""
    spec = next(s for s in context.config.followers if s.label == label)
    run_dir = context.layout.follower_run(label)
    if not (run_dir / "run.json").is_file():
        raise ConfigError(f"follower {label!r} has no trained run in {str(run_dir)!r}")
    follower = make_role("follower", spec.id, spec.params)
    follower.load(run_dir, **context.device_options())  # type: ignore[attr-defined]

    def factory(num_envs: int, seed: int) -> Any:
        return follower.actor(seed=seed)  # type: ignore[attr-defined]

    return factory


def episode_progress(
    context: StepContext, task: str, episodes: int
) -> Callable[[list[dict[str, Any]]], None]:
    """A training callback that reports episodes done (and run 0's success EMA) as the pipeline's progress."""
    from ctma.report import success_words

    success = success_words(context.config)[0].name  # the game's metric ("crossed" for the Crossing)

    def report(metrics: list[dict[str, Any]]) -> None:
        first = metrics[0]
        context.messages.progress(
            task, int(first["episode"]) + 1, episodes, "episodes", f"{success} EMA {first['crossed_ema']:.2f}"
        )

    return report


# ---------------------------------------------------------------------------------------------- step 3


def leaders_step(context: StepContext) -> LeadersResult:
    """Leaders with a ``train`` section learn in the leader sim with the followers frozen; every leader is
    scored there."""
    from ctma.eval.leader import evaluate_leader
    from ctma.roles.trainable import LeaderLesson

    config, layout = context.config, context.layout
    leader_sims = [s for s in load_sims(layout) if s.kind == "leader"]
    if not leader_sims:
        raise ConfigError("the scout built no leader sim; leaders need one to train and be scored in")
    sim = leader_sims[0]
    problem = perceived_problem(context)
    default_follower = config.followers[0].label
    candidates, scores = [], {}
    for spec in config.leaders:
        params, training = dict(spec.params), None
        settings = context.plan.leaders.get(spec.label)
        follower_label = (settings.follower if settings is not None else None) or default_follower
        factory = follower_factory(context, follower_label)
        leader = make_role("leader", spec.id, params)
        if settings is not None:
            context.messages.message(
                f"leader {spec.label}: learning with the {follower_label!r} followers frozen"
            )
            lesson = LeaderLesson(
                sim=sim,
                followers=factory,
                problem=problem,
                seed=derive_seed(config.seed, "leaders", spec.label),
                progress=context.messages.task(f"leader {spec.label}"),
                message=context.messages.message,
                follower_runs={f.label: str(layout.follower_run(f.label)) for f in config.followers},
            )
            learned = leader.learn(lesson, settings)  # type: ignore[attr-defined]
            params, training = learned.params, learned.training
            leader = make_role("leader", spec.id, params)
        score = evaluate_leader(
            cast("ZoneLeader", leader),  # a leader role (duck-typed ones too: the registry does not check)
            factory,
            sim.config,
            config.leader_eval_episodes,
            sim.episode_length,
            sim.goal_zone,
            derive_seed(config.seed, "leader-eval", spec.label),
            problem=problem,
        )
        row = {k: v for k, v in score.items() if k not in ("crossed", "apples_per_agent")}
        scores[spec.label] = LeaderScoreRow(**row, training=training)
        candidates.append({"name": spec.label, "id": spec.id, "params": params})
    layout.write_json(layout.leaders, candidates)
    return LeadersResult(sim=sim.name, follower=default_follower, leaders=scores)


# ---------------------------------------------------------------------------------------------- step 4


def strategist_step(context: StepContext) -> StrategistResult:
    """The configured strategist learns (when it is trainable) to choose among the pipeline's leader and
    follower candidates, then picks the actual game's pair."""
    config, layout = context.config, context.layout
    spec = config.strategist
    strategist = make_role("strategist", spec.id, spec.params)
    result: dict[str, Any] = {"trained": False}
    settings = context.plan.strategist
    if settings is not None:
        lesson = strategist_lesson(
            config, layout, progress=context.messages.task("strategist"), message=context.messages.message
        )
        learned = strategist.learn(lesson, settings)  # type: ignore[attr-defined]
        strategist = learned.strategist
        atomic_write_text(layout.strategist_report_json, learned.report_json + "\n")
        atomic_write_text(layout.strategist_report, learned.report_markdown + "\n")
        result.update(learned.summary.model_dump(), trained=True, report=str(layout.strategist_report))
    layout.write_json(
        layout.strategist, {"id": strategist.id, "config": strategist.config.model_dump(mode="json")}
    )
    choice = strategist.choose(strategist.perceive(load_world(layout)))  # type: ignore[attr-defined]
    return StrategistResult(choice=Choice(leader=choice.leader_id, follower=choice.follower_id), **result)


def strategist_lesson(
    config: PipelineConfig,
    layout: RunLayout,
    progress: Progress | None = None,
    message: Callable[[str], None] | None = None,
) -> StrategistLesson:
    """What step 4's strategist learns from: step 3's leader candidates and step 2's trained followers (their
    run directories in ``params``), the actual game, step 1's sims and world model, with the strategist's
    seeds."""
    from ctma.roles.strategist import FollowerCandidate, LeaderCandidate

    return StrategistLesson(
        leaders=[LeaderCandidate(**c) for c in layout.read_json(layout.leaders)],
        followers=[
            FollowerCandidate(name=f.label, id=f.id, params={**f.params, "run_dir": str(layout.follower_run(f.label))})
            for f in config.followers
        ],
        seed=derive_seed(config.seed, "strategist"),
        root_seed=config.seed,
        game=config.game,
        sims=load_sims(layout),
        world_model=load_world(layout),
        progress=progress,
        message=message,
    )


def run_candidates(config: PipelineConfig, layout: RunLayout) -> Any:
    """A run's candidate set (:class:`~ctma.roles.strategist.CandidateSetConfig`) as its strategist has or will
    have it: the stored strategist's once step 4 finished, else built from steps 1-3 as step 4 builds it (only a
    strategist with a ``train`` section has one).

    Raises:
        ConfigError: If step 4 has not finished and the strategist does not learn, or step 3 has not finished.
    """
    if layout.strategist.is_file():
        return load_strategist(layout).config.candidates
    settings = make_plan(config).strategist
    if settings is None or not hasattr(settings, "candidates"):
        raise ConfigError(f"{layout.path}: no strategist step yet, and strategist {config.strategist.id!r} builds "
                          f"no candidates from a train section")
    if not layout.leaders.is_file():
        raise ConfigError(f"{layout.path}: the leaders step (3) has not finished: no leader candidates yet")
    return settings.candidates(strategist_lesson(config, layout))


def load_strategist(layout: RunLayout) -> Any:
    """The strategist stored by step 4, rebuilt through the registry (its paths joined to ``layout``)."""
    data = layout.read_json(layout.strategist)
    return make_role("strategist", data["id"], data["config"])


# ---------------------------------------------------------------------------------------------- step 5


def evaluation_game(config: PipelineConfig) -> Any:
    """The actual game as the evaluate step plays it: ``evaluation.steps`` steps per episode."""
    return config.game.model_copy(update={"episode_length": config.evaluation.steps})


def evaluation_seed(config: PipelineConfig) -> int:
    """The root seed of the evaluate step's episodes (every team plays the same ones)."""
    return derive_seed(config.seed, "evaluate")


def evaluate_step(context: StepContext) -> EvaluateResult:
    """Train the temperature baseline in the actual game, then evaluate it and the teams on one set of
    episodes."""
    from ctma.eval.leader import LeaderScore, evaluate_leader
    from ctma.io.runs import RunDir
    from ctma.report import PipelineReport, pipeline_report, plot_learning_curves, team_gif
    from ctma.roles.leaders import NoLeader
    from ctma.roles.strategist import pair_name
    from ctma.training.run import load_trainer, train

    config, layout, messages = context.config, context.layout, context.messages
    evaluation = config.evaluation
    game = evaluation_game(config)
    # Each episode scored by its speed alone (the early-majority bonus): the rows keep it for an objective
    # that names it (crossed and apples come with every row).
    speed_score = LeaderScore(crossed=0.0, apples_per_agent=0.0, speed=1.0)
    region = config.crossed_region

    baseline_config = context.plan.baseline
    resume = (layout.baseline_run / "run.json").is_file()
    trained = resume and _episodes_trained(layout.baseline_run) >= baseline_config.episodes
    messages.message(
        "baseline: reusing the temperature baseline trained for this config (its run is unchanged)"
        if trained
        else f"baseline: {'resuming' if resume else 'training'} the temperature baseline in the actual game"
    )
    train(
        None if resume else baseline_config,
        layout.baseline_run,
        resume=resume,
        progress=False,
        device=context.device,
        callbacks=[episode_progress(context, "temperature baseline", baseline_config.episodes)],
    )
    _, baseline_trainer, _ = load_trainer(RunDir.open(layout.baseline_run), device=context.device)

    def baseline_factory(num_envs: int, seed: int) -> Any:
        return baseline_trainer.actor(0, seed=seed)

    eval_seed = evaluation_seed(config)
    rows: dict[str, dict[str, Any]] = {}
    messages.message(
        f"evaluating on the actual game: {evaluation.episodes} episodes x {evaluation.steps} steps"
    )
    strategist = load_strategist(layout)
    teams = 1 + len(strategist.pairs())
    messages.progress("evaluate", 0, teams, "teams", "temperature baseline")
    rows["temperature baseline"] = _strip(
        evaluate_leader(
            NoLeader(),
            baseline_factory,
            game,
            evaluation.episodes,
            evaluation.steps,
            region,
            eval_seed,
            score=speed_score,
        )
    )
    problem = strategist.perceive(load_world(layout))
    # Step 4's choice, not a second decision: a rehearsing strategist would play its rehearsal again.
    stored = context.results["strategist"].choice  # type: ignore[attr-defined]
    choice = PolicyChoice(stored.leader, stored.follower)
    team_label = f"CTMA team ({pair_name(choice)})"
    for done, pair in enumerate(strategist.pairs(), start=1):
        messages.progress("evaluate", done, teams, "teams", pair_name(pair))
        leader, actor = strategist.team(pair, problem, game, evaluation.episodes, eval_seed)
        label = team_label if pair == choice else f"fixed: {pair_name(pair)}"
        rows[label] = _strip(
            evaluate_leader(
                leader,
                actor,
                game,
                evaluation.episodes,
                evaluation.steps,
                region,
                eval_seed,
                problem=problem,
                score=speed_score,
            )
        )
    messages.progress("evaluate", teams, teams, "teams", "")
    atomic_write_text(layout.evaluation, json.dumps(rows, indent=2) + "\n")

    runs = {f"follower {spec.label} (sims)": layout.follower_run(spec.label) for spec in config.followers}
    runs["temperature baseline (actual game)"] = layout.baseline_run
    with naming_the_file(layout.curves):
        curves = plot_learning_curves(runs, layout.curves)
    gif = None
    if evaluation.gif:
        leader, actor = strategist.team(choice, problem, game, 1, eval_seed)
        with naming_the_file(layout.team_gif):
            gif = team_gif(leader, actor, game, layout.team_gif, every=evaluation.gif_every)
    report = pipeline_report(
        PipelineReport(
            config=config,
            rows=rows,
            team=team_label,
            scout=context.result("scout", ScoutResult),
            leaders=context.result("leaders", LeadersResult),
            strategist=context.result("strategist", StrategistResult),
            curves=curves,
            gif=gif,
            objective=strategist_objective(context),
            master_policy_pick=master_policy_pick(strategist, problem),
        )
    )
    atomic_write_text(layout.report, report)
    team, base = rows[team_label], rows["temperature baseline"]
    return EvaluateResult(
        team=team_label,
        team_crossed=team["crossed_mean"],
        team_apples_per_agent=team["apples_per_agent_mean"],
        baseline_crossed=base["crossed_mean"],
        baseline_apples_per_agent=base["apples_per_agent_mean"],
        report=str(layout.report),
    )


def strategist_objective(context: StepContext) -> Any:
    """The score the strategist optimises (:class:`~ctma.roles.strategist.objective.Objective`), from its
    ``train:`` section (``scored_by(success)``, the game's success metric's name), or ``None`` for a strategist
    that states none (one that does not learn): the report judges the team on it."""
    from ctma.report import success_words

    settings = context.plan.strategist
    stated = getattr(settings, "scored_by", None)
    if not callable(stated):
        return None
    return stated(success_words(context.config)[0].name)


def master_policy_pick(strategist: Any, problem: Problem) -> str | None:
    """What a strategist that chooses otherwise (the rehearsal) would pick with its master policy alone
    (``master_policy_choice``), as ``leader+follower``; ``None`` for one without."""
    from ctma.roles.strategist import pair_name

    alone = getattr(strategist, "master_policy_choice", None)
    return pair_name(alone(problem)) if callable(alone) else None


def _episodes_trained(run_dir: Path) -> int:
    """Episodes of the training run in ``run_dir`` that its latest checkpoint holds (0: none)."""
    from ctma.io.runs import RunDir

    latest = RunDir.open(run_dir).latest_checkpoint()
    return 0 if latest is None else int(latest[0])


def kept_baseline_run(config: PipelineConfig, layout: RunLayout) -> list[Path]:
    """The temperature baseline's run, kept when step 5 runs again (its config or a step before it changed, or
    a rerun was asked) and the baseline is the same: the baseline depends on the config alone (game, seed,
    ``baseline``, ``crossed_region``), not on steps 1-4.

    It is kept only when its run records the fingerprint of this config's baseline training config
    (:func:`~ctma.pipeline.plan.baseline_train_config`), it trained every episode, and each of its files is
    the one step 5's ``result.json`` recorded (SHA-256, docs/safety.md); otherwise nothing is kept and step 5
    trains it again.
    """
    from ctma.io.runs import RunDir, RunDirError
    from ctma.pipeline.plan import baseline_train_config
    from ctma.training.run import fingerprint

    run_dir = layout.baseline_run
    if run_dir.is_symlink() or not (run_dir / "run.json").is_file() or not layout.result_path("evaluate").is_file():
        return []
    try:
        recorded = RunDir.open(run_dir).info.get("fingerprint")
        manifest = layout.read_result("evaluate", EvaluateResult).artifacts or {}
        baseline = baseline_train_config(config)
        finished = _episodes_trained(run_dir) >= baseline.episodes
    except (ConfigError, RunDirError, OSError, ValueError):  # unreadable: not something to keep
        return []
    own = {name: digest for name, digest in manifest.items() if name.startswith(f"{run_dir.name}/")}
    if recorded != fingerprint(baseline) or not finished or not own:
        return []
    # Every file of the run as the step recorded it: none missing, changed, replaced or added.
    current = {name for name in layout.artifact_manifest("evaluate") if name.startswith(f"{run_dir.name}/")}
    if current != set(own) or layout.damaged_artifact("evaluate", own) is not None:
        return []
    return [run_dir]


def _strip(result: dict[str, Any]) -> dict[str, Any]:
    # Scored by its speed alone (step 5), an episode's score is its speed: the mean is kept as the row's speed_mean.
    speed = {"speed_mean": result["score_mean"]} if "score_mean" in result else {}
    keep = (
        "crossed_mean",
        "crossed_ci",
        "apples_per_agent_mean",
        "apples_per_agent_ci",
        "first_crossing_mean",
        "majority_crossing_mean",
        "episodes",
        "steps",
    )
    return {k: result[k] for k in keep} | speed


# ---------------------------------------------------------------------------------------------- the steps


@dataclass(frozen=True)
class Step:
    """One step of the pipeline.

    Attributes:
        name: Its name (its directory is ``steps/<n>_<name>``).
        run: The step itself.
        result: The model of its result.
        needs: The steps whose artifacts it reads.
        reads: The config sections it reads itself (of :meth:`PipelineConfig.identity`); its fingerprint
            chains them with the step before it's.
        reusable: When its config changed, the artifacts it can continue (kept; everything else of the step
            is removed). ``None``: the whole step runs again.
        kept: Artifacts made from the config alone, not from the steps it needs (the temperature baseline):
            kept whenever the step runs again (its config or a step before it changed, a rerun, a damaged
            artifact elsewhere) as long as they verify for this config. ``None``: nothing of the kind.
    """

    name: str
    run: Callable[[StepContext], StepResult]
    result: type[StepResult]
    needs: tuple[str, ...]
    reads: Callable[[dict[str, Any]], dict[str, Any]]
    reusable: Callable[[PipelineConfig, RunLayout], list[Path]] | None = None
    kept: Callable[[PipelineConfig, RunLayout], list[Path]] | None = None


def _scout_reads(config: dict[str, Any]) -> dict[str, Any]:
    # The scout step also asks the strategist to perceive the problem (not to train): what perceiving depends on
    # (Strategist.perception) is its input, so another strategist that perceives alike keeps every later step's
    # inputs, and the followers trained in the sims are kept.
    strategist = make_role("strategist", config["strategist"]["id"], config["strategist"]["params"])
    return {k: config[k] for k in ("seed", "game", "scout")} | {
        "perceive": strategist.perception()  # type: ignore[attr-defined]
    }


def _scout_reads_by_strategist_config(config: dict[str, Any]) -> dict[str, Any]:
    # How run directories made before Strategist.perception fingerprinted the scout step: the strategist's id
    # and params. The runner accepts such fingerprints and rewrites them (Pipeline._open_run_dir).
    strategist = config["strategist"]
    return {k: config[k] for k in ("seed", "game", "scout")} | {
        "perceive": {"id": strategist["id"], "params": strategist["params"]}
    }


LEGACY_READS: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {"scout": _scout_reads_by_strategist_config}
"""Steps whose fingerprint once read other config sections (older run directories), by step name."""


STEPS: tuple[Step, ...] = (
    Step("scout", scout_step, ScoutResult, (), _scout_reads),
    Step(
        "followers",
        followers_step,
        FollowersResult,
        ("scout",),
        lambda c: {"followers": c["followers"]},
        reusable_follower_runs,
    ),
    Step(
        "leaders",
        leaders_step,
        LeadersResult,
        ("scout", "followers"),
        lambda c: {k: c[k] for k in ("leaders", "leader_eval_episodes")},
    ),
    Step(
        "strategist",
        strategist_step,
        StrategistResult,
        ("scout", "followers", "leaders"),
        lambda c: {"strategist": c["strategist"]},
    ),
    Step(
        "evaluate",
        evaluate_step,
        EvaluateResult,
        ("scout", "followers", "leaders", "strategist"),
        lambda c: {k: c[k] for k in ("name", "baseline", "evaluation", "crossed_region")},
        kept=kept_baseline_run,
    ),
)
"""The steps, in order."""
