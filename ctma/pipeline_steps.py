"""The pipeline's steps. Each reads the stored results (and artifacts) of earlier steps and returns its own.

Kept apart from :mod:`ctma.pipeline` so the orchestration reads top to bottom and each step can be tested alone.
"""

from __future__ import annotations

import json
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ctma.config import ConfigError
from ctma.io.files import atomic_write_text
from ctma.roles.base import make_role
from ctma.roles.world import Problem, SimSpec, WorldModel
from ctma.seeding import derive_seed

if TYPE_CHECKING:
    from ctma.pipeline import Pipeline


# ---------------------------------------------------------------------------------------------- step 1


def scout_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Scouts explore the actual game; the strategist defines the problem; the scout builds the sims."""
    config = pipeline.config
    out = pipeline.step_dir("scout")
    scout = make_role("scout", config.scout.id, config.scout.params)
    strategist = make_role("strategist", config.strategist.id, config.strategist.params)
    pipeline.message(f"scout {config.scout.label}: exploring the actual game")
    world = scout.explore(config.game, seed=derive_seed(config.seed, "scout"))
    problem = strategist.perceive(world)
    sims = scout.build_sims(world, problem)
    world.save(out / "world_model.json")
    atomic_write_text(out / "problem.json", problem.model_dump_json(indent=2) + "\n")
    atomic_write_text(
        out / "sims.json", json.dumps([s.model_dump(mode="json") for s in sims], indent=2) + "\n"
    )
    return {
        "goal": list(problem.goal) if problem.goal is not None else None,
        "goal_zone": problem.goal_zone,
        "food_in_goal": problem.food_in_goal,
        "apples_seen": len(world.apples()),
        "cells_known": len(world.known_cells()),
        "sims": [{"name": s.name, "kind": s.kind, "episode_length": s.episode_length} for s in sims],
    }


def load_world(pipeline: Pipeline) -> WorldModel:
    return WorldModel.load(pipeline.step_dir("scout") / "world_model.json")


def load_problem(pipeline: Pipeline) -> Problem:
    return Problem.model_validate_json((pipeline.step_dir("scout") / "problem.json").read_text())


def load_sims(pipeline: Pipeline) -> list[SimSpec]:
    path = pipeline.step_dir("scout") / "sims.json"
    if not path.is_file():
        raise ConfigError(f"the scout step's artifact {str(path)!r} is missing; rerun the scout step")
    return [SimSpec.model_validate(item) for item in json.loads(path.read_text())]


# ---------------------------------------------------------------------------------------------- step 2


def followers_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Every follower candidate trains in the scouts' sims (each is a training run directory)."""
    config = pipeline.config
    sims = load_sims(pipeline)
    summaries = {}
    for spec in config.followers:
        follower = make_role("follower", spec.id, spec.params)
        run_dir = pipeline.step_dir("followers") / spec.label
        resume = (run_dir / "run.json").is_file()
        pipeline.message(f"follower {spec.label}: {'resuming' if resume else 'training'} in the scouts' sims")
        summaries[spec.label] = follower.train(
            sims,
            seed=derive_seed(config.seed, "followers", spec.label),
            run_dir=run_dir,
            resume=resume,
            callbacks=[episode_progress(pipeline, f"follower {spec.label}", follower.config.episodes)],
            **device_options(pipeline),
        )
    return {"followers": summaries}


def load_follower(pipeline: Pipeline, label: str) -> Any:
    """The trained follower candidate ``label`` (loaded from its run directory)."""
    for spec in pipeline.config.followers:
        if spec.label == label:
            follower = make_role("follower", spec.id, spec.params)
            run_dir = pipeline.step_dir("followers") / label
            if not (run_dir / "run.json").is_file():
                raise ConfigError(f"follower {label!r} has no trained run in {str(run_dir)!r}")
            return follower.load(run_dir, **device_options(pipeline))
    raise ConfigError(f"unknown follower {label!r}; candidates: {[s.label for s in pipeline.config.followers]}")


def episode_progress(pipeline: Pipeline, task: str, episodes: int) -> Callable[[list[dict[str, Any]]], None]:
    """A training callback that reports episodes done (and run 0's crossed EMA) as the pipeline's progress."""

    def report(metrics: list[dict[str, Any]]) -> None:
        first = metrics[0]
        pipeline.progress(task, int(first["episode"]) + 1, episodes, "episodes",
                          f"crossed EMA {first['crossed_ema']:.2f}")

    return report


def device_options(pipeline: Pipeline) -> dict[str, Any]:
    """``{"device": ...}`` for a role's train/load when the pipeline runs off the CPU, else nothing (so that
    roles without a device option keep working on the CPU)."""
    return {} if pipeline.device.type == "cpu" else {"device": pipeline.device}


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise ConfigError(f"artifact {str(path)!r} is missing")
    return json.loads(path.read_text())


def follower_factory(pipeline: Pipeline, label: str) -> Any:
    """``factory(num_envs, seed) -> actor`` of a trained follower candidate (a fresh seeded actor per call)."""
    follower = load_follower(pipeline, label)

    def factory(num_envs: int, seed: int) -> Any:
        return follower.actor(seed=seed)

    return factory


def perceived_problem(pipeline: Pipeline) -> Any:
    """The strategist's problem for the actual game, perceived from the scouts' world model."""
    strategist = make_role("strategist", pipeline.config.strategist.id, pipeline.config.strategist.params)
    return strategist.perceive(load_world(pipeline))


# ---------------------------------------------------------------------------------------------- step 3


def leaders_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Learned leaders train in the leader sim with the followers frozen; every leader is scored there."""
    from ctma.roles.leaders import CEMConfig, evaluate_leader, train_feedback_leader

    config = pipeline.config
    sims = load_sims(pipeline)
    leader_sims = [s for s in sims if s.kind == "leader"]
    if not leader_sims:
        raise ConfigError("the scout built no leader sim; leaders need one to train and be scored in")
    sim = leader_sims[0]
    problem = perceived_problem(pipeline)
    default_follower = config.followers[0].label
    candidates, scores = [], {}
    for spec in config.leaders:
        params = dict(spec.params)
        follower_label = (spec.train or {}).get("follower", default_follower)
        factory = follower_factory(pipeline, follower_label)
        training = None
        if spec.train is not None and spec.id == "feedback":
            cem = {k: v for k, v in spec.train.items() if k != "follower"}
            cem.setdefault("seed", derive_seed(config.seed, "leaders", spec.label))
            pipeline.message(f"leader {spec.label}: learning with the {follower_label!r} followers frozen (CEM)")
            settings = CEMConfig(**cem)

            def on_generation(entry: dict[str, Any], task: str = f"leader {spec.label}",
                              total: int = settings.generations) -> None:
                pipeline.progress(task, int(entry["generation"]) + 1, total, "generations",
                                  f"best score {entry['best_score']:.2f}")

            learned = train_feedback_leader(sim, factory, settings, callback=on_generation)
            params = {k: v for k, v in learned.config.model_dump(mode="json").items() if k != "goal"}
            training = {
                "initial_score": learned.initial_score,
                "final_score": learned.final_score,
                "generations": len(learned.history),
                "history": [{k: h[k] for k in ("generation", "mean_score", "best_score")} for h in learned.history],
            }
        elif spec.train is not None:
            raise ConfigError(f"leader {spec.label!r}: the pipeline trains only 'feedback' leaders (got {spec.id!r})")
        leader = make_role("leader", spec.id, params)
        score = evaluate_leader(
            leader, factory, sim.config, config.leader_eval_episodes, sim.episode_length,
            sim.goal_zone, derive_seed(config.seed, "leader-eval", spec.label), problem=problem,
        )
        scores[spec.label] = {k: v for k, v in score.items() if k not in ("crossed", "apples_per_agent")}
        if training is not None:
            scores[spec.label]["training"] = training
        candidates.append({"name": spec.label, "id": spec.id, "params": params})
    atomic_write_text(pipeline.step_dir("leaders") / "leaders.json", json.dumps(candidates, indent=2) + "\n")
    return {"sim": sim.name, "follower": default_follower, "leaders": scores}


def load_leader_candidates(pipeline: Pipeline) -> list[dict[str, Any]]:
    return _read_json(pipeline.step_dir("leaders") / "leaders.json")


# ---------------------------------------------------------------------------------------------- step 4


def strategist_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The strategist learns its master policy over a family of game variants, then picks the actual game's pair."""
    from ctma.roles.strategist import LeaderCandidate, train_strategist

    config = pipeline.config
    leaders = [LeaderCandidate(**c) for c in load_leader_candidates(pipeline)]
    candidates, train_variants, test_variants, settings = strategist_plan(
        config, leaders, lambda label: str(pipeline.step_dir("followers") / label)
    )
    pipeline.message(
        f"strategist: {len(candidates.pair_list())} pairs x {len(train_variants)} training + "
        f"{len(test_variants)} held-out variants"
    )
    cells = (len(train_variants) + len(test_variants)) * len(candidates.pair_list())
    played = iter(range(1, cells + 1))

    def on_cell(variant: str, pair: str, result: dict[str, Any]) -> None:
        pipeline.progress("strategist", next(played), cells, "variant x pair games", f"{variant}: {pair}")

    strategist, report = train_strategist(train_variants, test_variants, candidates, settings, on_cell)
    out = pipeline.step_dir("strategist")
    atomic_write_text(out / "strategist.json", json.dumps(strategist.state_dict(), indent=2) + "\n")
    atomic_write_text(out / "report.json", report.to_json() + "\n")
    atomic_write_text(out / "strategist.md", report.to_markdown() + "\n")
    choice = strategist.choose(strategist.perceive(load_world(pipeline)))
    summary = json.loads(report.to_json())
    return {
        "choice": {"leader": choice.leader_id, "follower": choice.follower_id},
        "held_out_ratio": summary["ratio"],
        "best_fixed": summary["best_fixed"],
        "best_fixed_ratio": summary["best_fixed_ratio"],
        "report": "strategist.md",
    }


def strategist_plan(
    config: Any, leaders: list[Any], follower_run_dir: Callable[[str], str]
) -> tuple[Any, list[Any], list[Any], Any]:
    """The strategist's candidate pairs, training and held-out variants and settings, from its ``train`` section.

    Args:
        config: The pipeline config.
        leaders: The leader candidates (:class:`~ctma.roles.strategist.LeaderCandidate`).
        follower_run_dir: The run directory of a follower candidate, by label.

    Raises:
        ConfigError: For an unknown variant name, scripted follower, pair, or setting (naming the allowed ones).
    """
    from ctma.config import build
    from ctma.roles.strategist import CandidateSetConfig, FollowerCandidate, StrategistTrainConfig
    from ctma.sims.crossing.variants import variant_family

    train = dict(config.strategist.train or {})
    followers = [
        FollowerCandidate(name=f.label, id=f.id, params={**f.params, "run_dir": follower_run_dir(f.label)})
        for f in config.followers
    ]
    followers += [FollowerCandidate(name=name, id=name) for name in train.pop("scripted_followers", [])]
    candidates = CandidateSetConfig(leaders=leaders, followers=followers, pairs=train.pop("pairs", None))
    variant_seed = train.pop("variant_seed", config.seed)
    train_variants = variant_family(train.pop("variants", 8), seed=variant_seed)
    test_variants = variant_family(
        train.pop("held_out", ["food_d37", "south_east", "north_east", "no_rich", "walled_east"]),
        seed=derive_seed(variant_seed, "held-out"),
    )
    settings = build(StrategistTrainConfig, {"seed": derive_seed(config.seed, "strategist"), **train})
    return candidates, train_variants, test_variants, settings


def check_step_configs(config: Any) -> None:
    """Build everything the steps build from ``config`` alone, so a typo fails before step 1, not in step 4.

    Checks the learned leaders' CEM settings and follower, the strategist's ``train`` section (variant names,
    scripted followers, pairs, settings) and the temperature baseline's training config. What needs the
    scouts' sims (the sims a follower trains in) can only be checked when step 1 has run.

    Raises:
        ConfigError: Naming the role and what is wrong.
    """
    from pydantic import ValidationError

    from ctma.config import build
    from ctma.experiments.train import check_config
    from ctma.roles.leaders import CEMConfig
    from ctma.roles.strategist import LeaderCandidate

    follower_labels = [f.label for f in config.followers]
    for spec in config.leaders:
        if spec.train is None:
            continue
        if spec.id != "feedback":
            raise ConfigError(f"leader {spec.label!r}: the pipeline trains only 'feedback' leaders (got {spec.id!r})")
        follower = spec.train.get("follower", follower_labels[0])
        if follower not in follower_labels:
            raise ConfigError(
                f"leader {spec.label!r}: train.follower {follower!r} is not a follower candidate; "
                f"candidates: {', '.join(follower_labels)}"
            )
        try:
            build(CEMConfig, {k: v for k, v in spec.train.items() if k != "follower"})
        except ConfigError as error:
            raise ConfigError(f"leader {spec.label!r} train: {error}") from None
    try:
        leaders = [LeaderCandidate(name=s.label, id=s.id, params=s.params) for s in config.leaders]
        strategist_plan(config, leaders, lambda label: label)
    except ValidationError as error:
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc'])) or error.title}: {e['msg'].removeprefix('Value error, ')}"
            for e in error.errors()
        )
        raise ConfigError(f"strategist.train: {problems}") from None
    except ConfigError as error:
        raise ConfigError(f"strategist.train: {error}") from None
    check_config(baseline_train_config(config))


def baseline_train_config(config: Any) -> Any:
    """The training config of the temperature baseline (the paper's pacifist team in the actual game)."""
    from ctma.experiments.config import TrainConfig

    return TrainConfig(
        name="temperature_baseline", seed=derive_seed(config.seed, "baseline"), episodes=config.baseline.episodes,
        steps=config.baseline.steps, env=config.game, culture={"id": "pacifist"}, zones={"kind": "none"},
        learn={"t0": config.baseline.t0, "lr": config.baseline.lr}, checkpoint_every=config.baseline.episodes,
    )


def load_strategist(pipeline: Pipeline) -> Any:
    data = _read_json(pipeline.step_dir("strategist") / "strategist.json")
    return make_role("strategist", data["id"], data["config"])


# ---------------------------------------------------------------------------------------------- step 5


def evaluate_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Train the temperature baseline in the actual game, then evaluate it and the team on the same episodes."""
    from ctma.experiments.train import load_trainer, train
    from ctma.io.runs import RunDir
    from ctma.roles.leaders import NoLeader, evaluate_leader
    from ctma.roles.strategist import pair_name

    config = pipeline.config
    out = pipeline.step_dir("evaluate")
    evaluation = config.evaluation
    game = config.game.model_copy(update={"episode_length": evaluation.steps})
    region = config.crossed_region

    baseline_dir = out / "baseline"
    baseline_config = baseline_train_config(config)
    resume = (baseline_dir / "run.json").is_file()
    pipeline.message(f"baseline: {'resuming' if resume else 'training'} the temperature baseline in the actual game")
    train(
        None if resume else baseline_config, baseline_dir, resume=resume, progress=False, device=pipeline.device,
        callbacks=[episode_progress(pipeline, "temperature baseline", baseline_config.episodes)],
    )
    _, baseline_trainer, _ = load_trainer(RunDir.open(baseline_dir), device=pipeline.device)

    def baseline_factory(num_envs: int, seed: int) -> Any:
        return baseline_trainer.actor(0, seed=seed)

    eval_seed = derive_seed(config.seed, "evaluate")
    rows: dict[str, dict[str, Any]] = {}
    pipeline.message(f"evaluating on the actual game: {evaluation.episodes} episodes x {evaluation.steps} steps")
    strategist = load_strategist(pipeline)
    teams = 1 + len(strategist.pairs())
    pipeline.progress("evaluate", 0, teams, "teams", "temperature baseline")
    rows["temperature baseline"] = _strip(evaluate_leader(
        NoLeader(), baseline_factory, game, evaluation.episodes, evaluation.steps, region, eval_seed
    ))
    problem = strategist.perceive(load_world(pipeline))
    choice = strategist.choose(problem)
    team_label = f"CTMA team ({pair_name(choice)})"
    for done, pair in enumerate(strategist.pairs(), start=1):
        pipeline.progress("evaluate", done, teams, "teams", pair_name(pair))
        leader, actor = strategist.team(pair, problem, game, evaluation.episodes, eval_seed)
        label = team_label if pair == choice else f"fixed: {pair_name(pair)}"
        rows[label] = _strip(evaluate_leader(
            leader, actor, game, evaluation.episodes, evaluation.steps, region, eval_seed, problem=problem
        ))
    pipeline.progress("evaluate", teams, teams, "teams")
    atomic_write_text(out / "eval.json", json.dumps(rows, indent=2) + "\n")
    from ctma.report import learning_curves_png, pipeline_report, team_gif

    curves = learning_curves_png(pipeline, out / "curves.png")
    gif = None
    if evaluation.gif:
        leader, actor = strategist.team(choice, problem, game, 1, eval_seed)
        gif = team_gif(leader, actor, game, out / "team.gif", every=evaluation.gif_every)
    report = pipeline_report(pipeline, rows, team_label, results, curves, gif)
    atomic_write_text(out / "report.md", report)
    team, base = rows[team_label], rows["temperature baseline"]
    return {
        "team": team_label,
        "team_crossed": team["crossed_mean"],
        "team_apples_per_agent": team["apples_per_agent_mean"],
        "baseline_crossed": base["crossed_mean"],
        "baseline_apples_per_agent": base["apples_per_agent_mean"],
        "report": str(out / "report.md"),
    }


def _strip(result: dict[str, Any]) -> dict[str, Any]:
    keep = ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "first_crossing_mean",
            "majority_crossing_mean", "episodes", "steps")
    return {k: result[k] for k in keep}
