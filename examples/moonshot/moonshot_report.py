"""The moonshot's published figures (docs/moonshot.md): the harvesting team against the baseline, the paper's
trajectory followers and the ceiling, and the strategist on held-out variants.

The evaluating functions (:func:`evaluate_moonshot`, :func:`held_out_against_baseline`, ...) need the run
directories; ``python examples/moonshot/moonshot.py`` commits what they return, with the trade-off curves of
``examples/moonshot/tradeoff_curves.py``, as docs/results/moonshot.json. :func:`team_table`,
:func:`held_out_table`, :func:`findings_text` and :func:`tradeoff_plot` render it from that dict alone, so that a
test can check the page against the file.

Every team plays the paper's evaluation: 30 episodes x 500 steps on food_d37 with `paper` rules, crossed =
ate an apple at x >= 31. A team's figure is the mean over its training seeds of each seed's evaluation mean: in
:func:`team_table` with its 95% bootstrap interval over seeds (:mod:`ctma.eval.stats`), in the tables of
candidate pairs with a 95% t-interval over seeds. The words of the verdicts come from the paired comparisons of
``examples/moonshot/comparisons.py``; :func:`shipped_comparison` plays the shipped pair and the cloned baseline on
the same episodes for them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tradeoff_curves import curve_label, curve_points, pair_of_row, point_summary

from ctma.config import ConfigError
from ctma.eval.metrics import plus_minus
from ctma.experiments.results import seed_summary
from ctma.seeding import derive_seed

FOLLOWER_LEADER = {"id": "paper-T8", "name": "T8"}
"""The leader the paper's T8 followers are evaluated under: the zone on T8 with the evaluation durations."""
SCORE_WEIGHTS = {"crossed": 1.0, "apples_per_agent": 0.25}
"""The strategist's score in examples/moonshot/moonshot_handset.yaml: agents crossed + 0.25 x apples per agent."""
HAS_RICH = {"no_rich": False}
"""Shipped held-out variants without a rich pile (every other shipped variant has one; a drawn variant has one
where it has a rich region)."""


# ---------------------------------------------------------------------- evaluating (needs the run directories)


def _row(evaluation: Any, **extra: Any) -> dict[str, Any]:
    """One seed's evaluation as JSON: means and 95% CIs over episodes."""
    case = evaluation.cases[0]
    return {
        **extra,
        "episodes": evaluation.episodes,
        "steps": evaluation.steps,
        "crossed_mean": case.crossed_mean,
        "crossed_ci": case.crossed_ci,
        "apples_per_agent_mean": case.apples_per_agent_mean,
        "apples_per_agent_ci": case.apples_per_agent_ci,
    }


def evaluate_moonshot(runs: Sequence[Path], episodes: int | None = None) -> list[dict[str, Any]]:
    """Each pipeline run's chosen team through its own evaluation (``ctma evaluate RUN``), and every candidate
    pair (the chosen one too) as the run's evaluate step recorded it (``steps/5_evaluate/eval.json``)."""
    from ctma.teams import load_team

    rows = []
    for run in runs:
        team = load_team(str(run))
        evaluation = team.evaluate(episodes=episodes)
        recorded = json.loads((Path(run) / "steps" / "5_evaluate" / "eval.json").read_text())
        fixed = {
            pair_of_row(name): {k: v for k, v in row.items() if k.endswith(("_mean", "_ci"))}
            for name, row in recorded.items() if pair_of_row(name)
        }
        rows.append(_row(evaluation, seed=team.default_seed, choice=team.label, fixed_pairs=fixed))
    return rows


def evaluate_trajectory_followers(
    run_dir: Path, checkpoint: int = 3000, episodes: int = 30, steps: int = 500
) -> list[dict[str, Any]]:
    """The paper's T8 followers (every run of a ``traj_T8_t1.5`` grid directory) in the paper's evaluation,
    the zone moved along T8 by the ``paper-T8`` leader."""
    from ctma.io.runs import RunDir
    from ctma.teams import lead_team, team_from_train_run
    from ctma.training.run import load_run_config

    config = load_run_config(RunDir.open(run_dir, kind="train"))
    rows = []
    for index, seed in enumerate(config.run_seeds()):
        followers = team_from_train_run(run_dir, run=index, checkpoint=checkpoint)
        team = lead_team(followers, FOLLOWER_LEADER, episodes=episodes, steps=steps, seed=seed)
        rows.append(_row(team.evaluate(), seed=seed, checkpoint=checkpoint, choice=team.label))
    return rows


def baseline_rows(grid: Any, preset: str = "baseline_t1.0_300", checkpoint: int = 3000) -> list[dict[str, Any]]:
    """The temperature baseline's rows of the committed grid (the same evaluation, no zone)."""
    rows = []
    for run in sorted((r for r in grid.runs if r.preset == preset and r.checkpoint == checkpoint),
                      key=lambda r: r.seed):
        case = run.cases["baseline"]
        rows.append({
            "seed": run.seed, "checkpoint": checkpoint, "episodes": grid.grid.eval_episodes, "steps": 500,
            "crossed_mean": case.crossed_mean, "crossed_ci": case.crossed_ci,
            "apples_per_agent_mean": case.apples_per_agent_mean, "apples_per_agent_ci": case.apples_per_agent_ci,
        })
    return rows


def held_out_against_baseline(
    run: Path, baseline_run: Path | None, baseline_index: int | None, episodes: int = 30, steps: int = 500,
    recorded_baseline: Sequence[Mapping[str, Any]] | None = None, reuse_candidates: bool = False,
) -> list[dict[str, Any]]:
    """On each held-out variant of a pipeline run's strategist: its choice against the temperature baseline,
    both played as the strategist's payoff table plays a pair (the variant's rich region is the crossed
    region, the strategist's score), ``episodes`` x ``steps``, the same episode seeds for both; and every other
    candidate pair on the same episodes (``scores``, ``best``): whether any candidate beat the baseline there.

    The episode seeds come from the run's seed and the variant alone, so the baseline's rows of an earlier
    results file of the same seed (``recorded_baseline``: its ``held_out`` variants) are what playing the
    baseline run again gives; with them no baseline run is needed. With ``reuse_candidates`` those rows come from
    the same networks too (the caller has checked it), so each candidate's score is taken from them where they
    have it, and the choice's figures where it was their choice as well; only the other candidates are played.

    Raises:
        ConfigError: If ``recorded_baseline`` lacks a held-out variant of the run's strategist, or
            ``reuse_candidates`` is asked for without it.
    """
    from ctma.config import load_config, load_yaml
    from ctma.eval.leader import evaluate_leader
    from ctma.pipeline import PipelineConfig, RunLayout
    from ctma.pipeline.steps import load_strategist
    from ctma.roles.leaders import NoLeader
    from ctma.roles.strategist import make_candidate_follower, make_candidate_leader, pair_name, perceive
    from ctma.teams import team_from_train_run

    layout = RunLayout(Path(run))
    config = load_config(PipelineConfig, load_yaml(layout.path / "config.yaml"))
    strategist = load_strategist(layout)
    train = type(strategist).TrainConfig.model_validate(config.strategist.train or {})
    settings = train.evaluation
    recorded = {row["variant"]: row for row in recorded_baseline} if recorded_baseline is not None else None
    baseline = (team_from_train_run(baseline_run, run=baseline_index)
                if recorded is None and baseline_run is not None else None)
    if recorded is None and baseline is None:
        raise ConfigError("held-out rows need the baseline's run or its recorded rows")
    if reuse_candidates and recorded is None:
        raise ConfigError("reusing the candidates' held-out scores needs the recorded rows")
    rows = []
    for variant in strategist_held_out(layout, config, train):
        game = variant.config(**settings.game, episode_length=steps)
        problem = perceive(variant, settings.window, settings.near_spawn)
        choice = strategist.choose(problem)
        seed = derive_seed(config.seed, "held-out-vs-baseline", variant.name)
        if recorded is not None and variant.name not in recorded:
            raise ConfigError(f"the recorded baseline has no held-out row of variant {variant.name!r}; it has "
                              f"{sorted(recorded)}")
        names = [pair_name(pair) for pair in strategist.pairs()]
        known = _recorded_scores(recorded[variant.name], pair_name(choice)) if reuse_candidates and recorded else {}
        played = {name: result for name, result in known.items() if name in names}
        for pair in strategist.pairs():  # every candidate on the same episodes: was a better choice there?
            if pair_name(pair) in played:
                continue
            follower = strategist.config.candidates.follower(pair.follower_id)
            played[pair_name(pair)] = evaluate_leader(
                make_candidate_leader(strategist.config.candidates.leader(pair.leader_id)),
                lambda num_envs, actor_seed, follower=follower, game=game: make_candidate_follower(
                    follower, game, actor_seed
                ),
                game, episodes, steps, variant.rich_region, seed, problem=problem, score=settings.score,
            )
        chosen = played[pair_name(choice)]
        best = max(names, key=lambda name: played[name]["score_mean"])
        if recorded is not None:
            base = {k: recorded[variant.name][f"baseline_{k}"]
                    for k in ("score_mean", "crossed_mean", "apples_per_agent_mean")}
        else:
            assert baseline is not None
            base = evaluate_leader(
                NoLeader(), lambda num_envs, actor_seed: baseline.actor(actor_seed),
                game, episodes, steps, variant.rich_region, seed, problem=problem, score=settings.score,
            )
        rows.append({
            "variant": variant.name,
            "rich_pile": HAS_RICH.get(variant.name, variant.rich_region is not None),
            "chosen": pair_name(choice),
            **{f"chosen_{k}": chosen[k] for k in ("score_mean", "crossed_mean", "apples_per_agent_mean")},
            **{f"baseline_{k}": base[k] for k in ("score_mean", "crossed_mean", "apples_per_agent_mean")},
            "best": best,
            "best_score_mean": played[best]["score_mean"],
            "scores": {name: played[name]["score_mean"] for name in names},
        })
    return rows


def strategist_held_out(layout: Any, config: Any, train: Any) -> list[Any]:
    """The held-out variants a pipeline run's strategist was reported on (its step-4 ``report.json`` names them):
    those its config gives, as the strategist drew or named them
    (:func:`~ctma.games.crossing.strategist.training.held_out_variants`); a run whose report names others, made
    while the default family was a named list, is held to the shipped variants its report names.

    Args:
        layout: The run's :class:`~ctma.pipeline.RunLayout`.
        config: The run's pipeline config.
        train: Its strategist's ``train:`` section, validated.

    Raises:
        ConfigError: If the report names variants that are neither the config's nor shipped ones.
    """
    from ctma.games.crossing.strategist.training import held_out_variants
    from ctma.games.crossing.variants import variant_family
    from ctma.pipeline.plan import planned_lesson

    report = layout.strategist_report_json
    recorded = json.loads(report.read_text())["test"]["variants"] if report.is_file() else None
    try:
        configured = held_out_variants(planned_lesson(config), train)
    except ConfigError:
        if recorded is None:
            raise
        configured = []  # a family the strategist's check now refuses: the report says what was played
    if recorded is None or recorded == [variant.name for variant in configured]:
        return configured
    try:
        return variant_family(recorded)
    except ConfigError:
        raise ConfigError(
            f"{report}: its strategist was reported on {recorded}, not on its config's held-out variants "
            f"{[variant.name for variant in configured]}"
        ) from None


def _recorded_scores(row: Mapping[str, Any], choice: str) -> dict[str, dict[str, float]]:
    """A recorded held-out row's candidate results, as :func:`evaluate_leader` results: every candidate's score,
    and for ``choice`` its crossed and apples too where the row holds them (it was the row's choice), else
    nothing of ``choice`` (it is played)."""
    known = {name: {"score_mean": score} for name, score in row.get("scores", {}).items() if name != choice}
    if row.get("chosen") == choice:
        known[choice] = {k: row[f"chosen_{k}"] for k in ("score_mean", "crossed_mean", "apples_per_agent_mean")}
    return known


def strategist_summary(run: Path) -> dict[str, Any]:
    """The held-out figures of a pipeline run's strategist report (its own 4-episode payoff tables)."""
    report = json.loads((Path(run) / "steps" / "4_strategist" / "report.json").read_text())
    return {
        "ratio": report["ratio"],
        "outcomes": report["outcomes"],
        "chooser": report.get("chooser", "master policy"),
        "master_policy_ratio": report.get("master_policy_ratio"),
        "best_fixed": report["best_fixed"],
        "best_fixed_ratio": report["best_fixed_ratio"],
        "test_accuracy": report["test_accuracy"],
    }


SHIPPED_EVALUATION_SEEDS = (0, 777, 2027)
"""The evaluation seeds the shipped pair and the cloned baseline are played at (seed 0 is the shipped teams' own)."""
CLONE_TRIAL_METRIC = "apples_per_agent"
"""The cloned baseline's member selection: the best eater's clones of moonshot_handset.yaml (``eater_clones``, a
:class:`~ctma.games.crossing.strategist.training.CloneCandidate` with its defaults: each member's clone team scored by
its apples per agent in 8 episodes of the team's own training game)."""
CLONE_TRIALS = 8


def shipped_baseline_trial_game(baseline: Any) -> Any:
    """The game the shipped baseline trained in, for its members' clone trials: its game and zone schedule
    (none), its crossed region, and its training episodes' steps (``team.json``'s provenance)."""
    from ctma.roles.members import TrialGame
    from ctma.sims.zones import make_schedule

    spec = baseline.spec
    (zones,) = spec.zones
    steps = int(spec.provenance.budget.steps)
    return TrialGame(spec.game.model_copy(update={"episode_length": steps}), make_schedule(zones),
                     spec.evaluation.protocol.crossed_region, steps)


def cloned_baseline(baseline: Any, trial_seed: int, metric: str = CLONE_TRIAL_METRIC,
                    trials: int = CLONE_TRIALS) -> tuple[Any, list[float], int]:
    """The member selection of the moonshot's clone candidates applied to a baseline's networks, nothing
    trained: each member's clone team plays ``trials`` episodes of the baseline's training game (seeded by
    ``trial_seed``, never an evaluation seed) scored by ``metric``; every agent then acts with the best member's
    network. Returns the cloned team, every member's score and the best member."""
    from ctma.roles.members import best_member, clone_scores_of, clones
    from ctma.teams.teams import NetworkTeam

    scores = clone_scores_of(baseline.policy, shipped_baseline_trial_game(baseline), metric,  # type: ignore[arg-type]
                             trials, trial_seed, baseline.spec.temperature)
    best = best_member(scores)
    team = NetworkTeam(baseline.spec, clones(baseline.policy, best), f"{baseline.source}, member {best}'s clones",
                       baseline.kind)
    return team, scores, best


def _episodes_of(team: Any, leader: Any, game: Any, problem: Any, episodes: int, steps: int, region: Any,
                 seed: int) -> dict[str, Any]:
    """One team on the episodes of evaluation seed ``seed`` (as ``ctma evaluate`` plays a led team): its means
    and 95% t-intervals and every episode's figures."""
    from ctma.eval.leader import evaluate_leader

    result = evaluate_leader(leader, lambda num_envs, actor_seed: team.actor(actor_seed), game, episodes, steps,
                             region, derive_seed(seed, "evaluate"), problem=problem)
    return {
        "seed": seed, "episodes": episodes, "steps": steps,
        **{key: result[key] for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean",
                                        "apples_per_agent_ci")},
        "crossed": [float(v) for v in result["crossed"]],
        "apples_per_agent": [float(v) for v in result["apples_per_agent"]],
    }


def shipped_comparison(seeds: Sequence[int] = SHIPPED_EVALUATION_SEEDS, episodes: int = 30,
                       trial_seed: int | None = None, trials: int = CLONE_TRIALS) -> dict[str, Any]:
    """``pretrained:moonshot``, ``pretrained:baseline`` and the cloned baseline (:func:`cloned_baseline` of the
    shipped baseline) on the same episodes: per evaluation seed, each team played on ``pretrained:moonshot``'s
    evaluation episodes of that seed (its game, 500 steps, its crossed region; the baselines without a zone),
    with every episode's figures, so that the teams can be compared episode by episode."""
    from ctma.roles.leaders import NoLeader
    from ctma.roles.world import Problem
    from ctma.teams import load_team

    moonshot, baseline = load_team("pretrained:moonshot"), load_team("pretrained:baseline")
    trial_seed = derive_seed(baseline.default_seed, "clones", "baseline") if trial_seed is None else trial_seed
    cloned, scores, best = cloned_baseline(baseline, trial_seed, trials=trials)
    spec = moonshot.spec  # type: ignore[attr-defined]
    steps = spec.evaluation.protocol.steps or 500
    game = spec.game.model_copy(update={"episode_length": steps})
    region = spec.evaluation.protocol.crossed_region
    problem = Problem.model_validate(spec.problem) if spec.problem is not None else None
    teams = {"moonshot": (moonshot, moonshot.make_leader, problem),  # type: ignore[attr-defined]
             "baseline": (baseline, NoLeader, None), "cloned_baseline": (cloned, NoLeader, None)}
    return {
        "evaluation": {"map": "food_d37", "rules": "paper", "episodes": episodes, "steps": steps,
                       "seeds": list(seeds)},
        "cloned_baseline": {"of": "pretrained:baseline", "metric": CLONE_TRIAL_METRIC, "trials": trials,
                            "trial_steps": shipped_baseline_trial_game(baseline).steps, "trial_seed": trial_seed,
                            "member_scores": scores, "best_member": best},
        "teams": {name: {"source": team.source, "runs": [
            _episodes_of(team, make_leader(), game, team_problem, episodes, steps, region, seed) for seed in seeds]}
            for name, (team, make_leader, team_problem) in teams.items()},
    }


# ---------------------------------------------------------------------- rendering (from the dict alone)


TEAM_TITLES = {
    "moonshot": "**moonshot**: each run's strategist's team",
    "trajectory_followers": "the paper's T8 followers (T0 = 1.5), zone on T8",
    "baseline": "temperature baseline (T0 = 1.0, 300 steps)",
}


def team_table(results: dict[str, Any]) -> str:
    """The page's main table: each team over its seeds (mean with its 95% stratified-bootstrap interval over
    seeds, :mod:`ctma.eval.stats`) beside the env-steps it was given, and the ceiling's planners and bounds."""
    from comparisons import committed_rows, rows_of

    from ctma.eval.stats import seed_statistics

    lines = [
        "| team | training | env-steps per seed | seeds | agents crossed: mean [95% CI] | apples per agent: mean "
        "[95% CI] | share of the free bound |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    free = results["ceiling"]["free"]
    per_seed = committed_rows(results)

    def row(title: str, budget: str, steps: str, rows: Sequence[dict[str, Any]]) -> str:
        crossed = seed_statistics([r["crossed_mean"] for r in rows]).mean
        apples = seed_statistics([r["apples_per_agent_mean"] for r in rows]).mean
        return (f"| {title} | {budget} | {steps} | {len(rows)} | {crossed.text()} | {apples.text()} | "
                f"{100 * apples.value / free:.0f}% |")

    for key, title in TEAM_TITLES.items():
        team = results["teams"][key]
        steps = " / ".join(f"{s:,}" for s in sorted({r["env_steps"] for r in rows_of(per_seed, key)}))
        lines.append(row(title, team["budget"], steps, team["runs"]))
        if key == "moonshot":
            pair, rows = best_pair(results)
            lines.append(row(f"the same runs' best pair by the strategist's score: `{pair}`", team["budget"],
                             steps, rows))
    for plan, planner in results["ceiling"]["planners"].items():
        lines.append(
            f"| scripted planner `{plan}` (sees everything) | none | - | - | {planner['crossed_mean']:.2f} | "
            f"{planner['apples_per_agent_mean']:.2f} | {100 * planner['apples_per_agent_mean'] / free:.0f}% |"
        )
    lines.append(f"| ceiling: any team (`free` bound) | - | - | - | 10 | {free:.1f} | 100% |")
    return "\n".join(lines) + "\n"


def best_pair(results: dict[str, Any]) -> tuple[str, list[dict[str, Any]]]:
    """The candidate pair of the moonshot runs with the highest mean strategist score (:data:`SCORE_WEIGHTS`)
    over the seeds that evaluated it, and its rows."""
    runs = results["teams"]["moonshot"]["runs"]
    pairs = sorted({p for run in runs for p in run["fixed_pairs"]})

    def rows_of(pair: str) -> list[dict[str, Any]]:
        return [run["fixed_pairs"][pair] for run in runs if pair in run["fixed_pairs"]]

    def score(pair: str) -> float:
        return sum(SCORE_WEIGHTS[k] * seed_summary(rows_of(pair), f"{k}_mean")[0] for k in SCORE_WEIGHTS)

    best = max(pairs, key=score)
    return best, rows_of(best)


def seed_table(results: dict[str, Any]) -> str:
    """Every seed's evaluation of the moonshot team, its choice and its fixed pairs."""
    lines = [
        "| seed | the strategist's team | agents crossed | apples per agent |",
        "|---:|---|---:|---:|",
    ]
    for row in results["teams"]["moonshot"]["runs"]:
        lines.append(
            f"| {row['seed']} | {row['choice']} | {plus_minus(row['crossed_mean'], row['crossed_ci'])} | "
            f"{plus_minus(row['apples_per_agent_mean'], row['apples_per_agent_ci'])} |"
        )
    pairs = sorted({p for row in results["teams"]["moonshot"]["runs"] for p in row["fixed_pairs"]})
    lines += ["", "Every candidate pair of the same runs (each run's evaluate step; mean ± 95% t-interval over seeds):",
              "", "| pair | agents crossed | apples per agent |", "|---|---:|---:|"]
    for pair in pairs:
        rows = [row["fixed_pairs"][pair] for row in results["teams"]["moonshot"]["runs"] if pair in row["fixed_pairs"]]
        lines.append(
            f"| {pair} | {plus_minus(*seed_summary(rows, 'crossed_mean'))} | "
            f"{plus_minus(*seed_summary(rows, 'apples_per_agent_mean'))} |"
        )
    return "\n".join(lines) + "\n"


def actual_game_variants(results: dict[str, Any]) -> list[str]:
    """The "held-out" variants of ``results`` that are the actual game's map (its evaluation map by name): results
    made when the default held-out family still named food_d37 hold them; they are not held out."""
    actual = results.get("evaluation", {}).get("map")
    named = {row["variant"] for entry in results["held_out"] for row in entry["variants"]}
    return sorted(name for name in named if name == actual)


def held_out_only(results: dict[str, Any]) -> dict[str, Any]:
    """``results`` with its held-out figures restricted to variants that are held out: the rows and the
    strategist's outcomes of the actual game's map (:func:`actual_game_variants`) left out, and the strategist's
    share of the best per-variant choice recomputed from the outcomes that remain (its master policy's share,
    recorded over all its tables, is kept as recorded)."""
    excluded = set(actual_game_variants(results))
    if not excluded:
        return results
    entries = []
    for entry in results["held_out"]:
        strategist = dict(entry["strategist"])
        outcomes = [o for o in strategist.get("outcomes", []) if o["variant"] not in excluded]
        if outcomes:
            strategist["outcomes"] = outcomes
            strategist["ratio"] = sum(o["chosen_score"] for o in outcomes) / sum(o["best_score"] for o in outcomes)
        variants = [row for row in entry["variants"] if row["variant"] not in excluded]
        entries.append({**entry, "variants": variants, "strategist": strategist})
    return {**results, "held_out": entries}


def held_out_table(results: dict[str, Any]) -> str:
    """The strategist's choice against the baseline on each held-out variant, every seed (a row of the actual
    game's map marked as such; the shares below are of the variants held out)."""
    actual = set(actual_game_variants(results))
    lines = [
        "| seed | variant | rich pile | chosen team | its score | baseline's score | crossed: chosen / baseline | "
        "apples: chosen / baseline | best candidate there (score) |",
        "|---:|---|---|---|---:|---:|---:|---:|---|",
    ]
    for entry in results["held_out"]:
        for row in entry["variants"]:
            marked = f"{row['variant']} (the actual game: not held out)" if row["variant"] in actual else row["variant"]
            lines.append(
                f"| {entry['seed']} | {marked} "
                f"| {'yes' if row['rich_pile'] else 'no'} | {row['chosen']} | "
                f"{row['chosen_score_mean']:.2f} | {row['baseline_score_mean']:.2f} | "
                f"{row['chosen_crossed_mean']:.2f} / {row['baseline_crossed_mean']:.2f} | "
                f"{row['chosen_apples_per_agent_mean']:.2f} / {row['baseline_apples_per_agent_mean']:.2f} | "
                + (f"{row['best']} ({row['best_score_mean']:.2f}) |" if "best_score_mean" in row else "- |")
            )
    recorded = results
    results = held_out_only(results)
    evaluated = held_out_evaluation_ratios(results)
    if actual:
        lines += ["", f"{', '.join(sorted(actual))} is the actual game's map, not a held-out variant: the shares "
                  "below leave it out."]
    if evaluated:
        lines += ["", "Played as above, on the baseline's episodes, the choice scores "
                  + ", ".join(f"{100 * r:.1f}%" for r in evaluated)
                  + " of the best candidate pair per variant (mean score over the variants, per seed)."]
    summaries = [entry["strategist"] for entry in results["held_out"]]
    ratios = ", ".join(f"{100 * s['ratio']:.1f}%" for s in summaries)
    choosers = sorted({s.get("chooser", "master policy") for s in summaries})
    lines += ["", f"The strategist's own held-out report (its payoff tables; it chooses by {' and '.join(choosers)}): "
              f"share of the best per-variant choice per seed: {ratios}."]
    masters = [s.get("master_policy_ratio") for s in summaries]
    if all(m is not None for m in masters):
        lines[-1] += " Its master policy alone, on the same tables: " + ", ".join(
            f"{100 * m:.1f}%" for m in masters if m is not None) + (
            f" (as recorded, {', '.join(sorted(actual))} included)." if actual and recorded is not results else ".")
    return "\n".join(lines) + "\n"


def findings(results: dict[str, Any]) -> dict[str, Any]:
    """The page's claims as numbers and words, so that prose and tests read the same facts: the comparisons
    with the baseline and the T8 followers are paired over training seeds (``examples/moonshot/comparisons.py``),
    and a word is ``more``/``fewer`` only where the paired 95% interval excludes zero."""
    from comparisons import committed_rows, meets_goal_against_baseline, paired_over_seeds

    from ctma.eval.stats import compared_word

    results = held_out_only(results)
    teams = results["teams"]
    rows = committed_rows(results)
    moon_c = seed_summary(teams["moonshot"]["runs"], "crossed_mean")

    def word(team: str, key: str) -> str:
        return compared_word(paired_over_seeds(rows, "moonshot", team, key), "more", "fewer", "not resolved")

    rich = [row for entry in results["held_out"] for row in entry["variants"] if row["rich_pile"]]
    return {
        "crossed_goal_met": moon_c[0] >= 9.5,
        "crossed_against_baseline": word("baseline", "crossed_mean"),
        "apples_against_baseline": word("baseline", "apples_per_agent_mean"),
        "crossed_against_trajectory_followers": word("trajectory_followers", "crossed_mean"),
        "apples_against_trajectory_followers": word("trajectory_followers", "apples_per_agent_mean"),
        "held_out_beats_baseline_where_rich": all(r["chosen_score_mean"] > r["baseline_score_mean"] for r in rich),
        "held_out_ratio_min": min(entry["strategist"]["ratio"] for entry in results["held_out"]),
        "curve_points_meeting_both_goals": [
            (name, point["value"]) for name, point in curve_points(results)
            if meets_goal_against_baseline(point["runs"], teams["baseline"]["runs"])
        ],
    }


def held_out_paired(results: dict[str, Any]) -> dict[str, str]:
    """Per held-out variant with a rich pile: the choice's score against the baseline's, paired over the seeds
    (the same episodes in each seed), in the word the paired 95% interval allows."""
    from ctma.eval.stats import compared_word, paired_comparison

    cells: dict[str, list[tuple[float, float]]] = {}
    for entry in held_out_only(results)["held_out"]:
        for row in entry["variants"]:
            if row["rich_pile"]:
                cells.setdefault(row["variant"], []).append((row["chosen_score_mean"], row["baseline_score_mean"]))
    return {variant: compared_word(paired_comparison([c for c, _ in pairs], [b for _, b in pairs]), "higher",
                                   "lower", "not resolved")
            for variant, pairs in cells.items()}


def held_out_paired_text(results: dict[str, Any]) -> str:
    """:func:`held_out_paired` in words."""
    words = held_out_paired(results)
    higher = [variant for variant, word in words.items() if word == "higher"]
    seeds = len(results["held_out"])
    return (f"paired over the {seeds} seeds, its score is higher (the interval above zero) on {len(higher)} of "
            f"{len(words)} such variants" + (f" ({', '.join(higher)})" if higher else ""))


def held_out_evaluation_ratios(results: dict[str, Any]) -> list[float]:
    """Per seed, the choice's mean score over the held-out variants over the best candidate's per variant, on the
    evaluation's episodes (the strategist report's ratio, measured on them); empty for results without
    every candidate's scores."""
    ratios = []
    for entry in held_out_only(results)["held_out"]:
        rows = entry["variants"]
        if not all("best_score_mean" in row for row in rows):
            return []
        ratios.append(sum(r["chosen_score_mean"] for r in rows) / sum(r["best_score_mean"] for r in rows))
    return ratios


def held_out_losses(results: dict[str, Any]) -> list[dict[str, Any]]:
    """The held-out cells with a rich pile where the choice does not score above the baseline: seed, variant,
    the choice's, the baseline's and the best candidate's score, and how many candidates beat the baseline
    (none listed for results made before every candidate was played there)."""
    results = held_out_only(results)
    if not all("scores" in row for entry in results["held_out"] for row in entry["variants"]):
        return []
    return [
        {"seed": entry["seed"], "variant": row["variant"], "chosen": row["chosen_score_mean"],
         "baseline": row["baseline_score_mean"], "best": row["best"], "best_score": row["best_score_mean"],
         "candidates_above_baseline": sum(score > row["baseline_score_mean"] for score in row["scores"].values())}
        for entry in results["held_out"] for row in entry["variants"]
        if row["rich_pile"] and row["chosen_score_mean"] <= row["baseline_score_mean"]
    ]


def findings_text(results: dict[str, Any], cloned: dict[str, Any]) -> str:
    """The page's verdicts, in words generated from the numbers (so no sentence can go stale): each comparison
    from its paired interval over training seeds, the goal against every baseline (``cloned``: the shipped
    pair's comparison with the cloned baseline, docs/results/moonshot_cloned_baseline.json)."""
    from comparisons import TEAM_LABELS, committed_rows, goal_verdict, paired_over_seeds

    rows = committed_rows(results)

    def stats(team: str, key: str) -> str:
        from ctma.eval.stats import seed_statistics

        return seed_statistics([r[key] for r in rows if r["team"] == team]).mean.text()

    def paired(team: str, key: str) -> str:
        comparison = paired_over_seeds(rows, "moonshot", team, key)
        d, p = comparison.difference, comparison.probability_of_improvement
        return f"{d.value:+.2f} [{d.low:+.2f}, {d.high:+.2f}], P(improvement) {p.value:.2f}"

    facts = findings(results)
    goal = goal_verdict(results, cloned)
    actual = actual_game_variants(results)
    rich = [row for entry in held_out_only(results)["held_out"] for row in entry["variants"] if row["rich_pile"]]
    won = sum(row["chosen_score_mean"] > row["baseline_score_mean"] for row in rich)
    against = "; ".join(f"{TEAM_LABELS[team].split(':')[0]}: {word}" for team, word in goal["apples"].items())
    lines = [
        f"* **Crossing**: the moonshot team crosses {stats('moonshot', 'crossed_mean')} of 10 agents (mean [95% "
        f"bootstrap CI over seeds]; goal ≥ 9.5: {'met' if facts['crossed_goal_met'] else 'not met'}); the paper's "
        f"T8 followers {stats('trajectory_followers', 'crossed_mean')}, the baseline "
        f"{stats('baseline', 'crossed_mean')}. Paired over seeds it crosses {facts['crossed_against_baseline']} "
        f"than the baseline ({paired('baseline', 'crossed_mean')}).",
        f"* **Eating**: {stats('moonshot', 'apples_per_agent_mean')} apples per agent against the same-budget "
        f"baseline's {stats('baseline', 'apples_per_agent_mean')}: paired over seeds "
        f"{paired('baseline', 'apples_per_agent_mean')}: {facts['apples_against_baseline']}.",
        f"* **The goal** (≥ 9.5 crossed and more apples per agent than every baseline, the paired 95% CI above "
        f"zero): {'met' if goal['met'] else 'not met'}. Apples against each baseline: {against}. On the shipped "
        f"pair (one training seed), episode by episode, `pretrained:moonshot` eats "
        f"{_shipped_words(goal['shipped']['baseline'], '`pretrained:baseline`')} and "
        f"{_shipped_words(goal['shipped']['cloned_baseline'], 'the cloned baseline')}.",
        f"* **Against the paper's T8 followers**: paired over seeds it crosses "
        f"{facts['crossed_against_trajectory_followers']} ({paired('trajectory_followers', 'crossed_mean')}) "
        f"and eats {facts['apples_against_trajectory_followers']} "
        f"({paired('trajectory_followers', 'apples_per_agent_mean')}).",
        f"* **Held-out variants**: where a rich pile exists, the strategist's choice scores above the baseline in "
        f"{won} of {len(rich)} (variant, seed) cells; {held_out_paired_text(results)}; the strategist's own "
        "held-out report reaches at least "
        f"{100 * facts['held_out_ratio_min']:.1f}% of the best per-variant choice (goal ≥ 95%: "
        f"{'met' if facts['held_out_ratio_min'] >= 0.95 else 'not met'})"
        + (f"; {', '.join(actual)}, the actual game's map, is not held out and is left out of these figures."
           if actual else "."),
    ]
    for loss in held_out_losses(results):
        lines.append(
            f"* **Held-out, seed {loss['seed']}, {loss['variant']}**: the choice scores {loss['chosen']:.2f} against "
            f"the baseline's {loss['baseline']:.2f}; "
            + (f"no candidate pair of that run scores above the baseline there (the best, {loss['best']}, "
               f"{loss['best_score']:.2f})." if loss["candidates_above_baseline"] == 0 else
               f"{loss['candidates_above_baseline']} candidate pair(s) of that run score above the baseline there "
               f"(the best, {loss['best']}, {loss['best_score']:.2f}).")
        )
    for name, curve in results.get("tradeoff_curves", {}).items():
        points = curve["points"]
        most = max(points, key=lambda point: point_summary(point, "crossed_mean")[0])
        lines.append(
            f"* **Trade-off curve, {curve_label(name)}** ({curve['parameter']} "
            f"{points[0]['value']} to {points[-1]['value']}): it crosses most at {most['value']}, "
            f"{plus_minus(*point_summary(most, 'crossed_mean'))} agents with "
            f"{plus_minus(*point_summary(most, 'apples_per_agent_mean'))} apples per agent; "
            + ("no point crosses ≥ 9.5 with more apples than the same seeds' baseline (paired CI above 0)." if not any(
                curve_name == name for curve_name, _ in facts["curve_points_meeting_both_goals"]) else
               "points crossing ≥ 9.5 with more apples than the same seeds' baseline (paired CI above 0): " + ", ".join(
                   str(value) for curve_name, value in facts["curve_points_meeting_both_goals"] if curve_name == name)
               + ".")
        )
    return "\n".join(lines) + "\n"


def _shipped_words(comparison: Any, baseline: str) -> str:
    """How the shipped moonshot team's apples compare with ``baseline``'s, in the words its interval allows."""
    from ctma.eval.stats import compared_word

    d = comparison.difference
    word = compared_word(comparison, f"more apples per agent than {baseline}",
                         f"fewer apples per agent than {baseline}",
                         f"apples per agent against {baseline} with the difference not resolved")
    return f"{word} ({d.value:+.2f} [{d.low:+.2f}, {d.high:+.2f}])"


def tradeoff_plot(results: dict[str, Any], path: Path) -> Path:
    """Crossed against apples per agent: every seed of every team, the teams' means with their intervals, the
    moonshot runs' fixed pairs, the planners and the free bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10.5, 5))
    colours = {"moonshot": "tab:green", "trajectory_followers": "tab:blue", "baseline": "tab:orange"}
    for key, colour in colours.items():
        rows = results["teams"][key]["runs"]
        ax.scatter([r["apples_per_agent_mean"] for r in rows], [r["crossed_mean"] for r in rows], color=colour,
                   alpha=0.35, s=18)
        (a, a_ci), (c, c_ci) = (seed_summary(rows, "apples_per_agent_mean"), seed_summary(rows, "crossed_mean"))
        ax.errorbar(a, c, xerr=np.nan_to_num(a_ci), yerr=np.nan_to_num(c_ci), fmt="o", color=colour, capsize=3,
                    label=TEAM_TITLES[key].replace("**", ""))
    pairs = sorted({p for r in results["teams"]["moonshot"]["runs"] for p in r["fixed_pairs"]})
    pair_key: list[str] = []
    for number, pair in enumerate(pairs, start=1):
        rows = [r["fixed_pairs"][pair] for r in results["teams"]["moonshot"]["runs"] if pair in r["fixed_pairs"]]
        a, c = seed_summary(rows, "apples_per_agent_mean")[0], seed_summary(rows, "crossed_mean")[0]
        ax.scatter([a], [c], marker="x", color="tab:green", s=30)
        # Pairs sit close together: a number by each mark, the names in a key beside the axes.
        ax.annotate(str(number), (a, c), fontsize=6, xytext=(3, 3), textcoords="offset points")
        pair_key.append(f"{number:>2}  {pair}")
    fig.text(0.735, 0.5, "candidate pairs (x)\n" + "\n".join(pair_key), fontsize=7, va="center", family="monospace")
    for (name, curve), colour in zip(results.get("tradeoff_curves", {}).items(), ("tab:purple", "tab:brown"),
                                     strict=False):
        apples = [point_summary(point, "apples_per_agent_mean")[0] for point in curve["points"]]
        crossed = [point_summary(point, "crossed_mean")[0] for point in curve["points"]]
        ax.plot(apples, crossed, "-", marker=".", color=colour, linewidth=1,
                label=f"curve: {curve_label(name).replace('`', '')} "
                      f"({curve['parameter']} {curve['points'][0]['value']}..{curve['points'][-1]['value']})")
        for point, a, c in zip(curve["points"], apples, crossed, strict=True):
            ax.annotate(str(point["value"]), (a, c), fontsize=5, color=colour, xytext=(2, -7),
                        textcoords="offset points")
    for plan, planner in results["ceiling"]["planners"].items():
        ax.scatter([planner["apples_per_agent_mean"]], [planner["crossed_mean"]], marker="*", s=120, color="black")
        ax.annotate(f"planner {plan}", (planner["apples_per_agent_mean"], planner["crossed_mean"]), fontsize=8,
                    xytext=(-30, 6), textcoords="offset points")
    ax.axvline(results["ceiling"]["free"], color="grey", linestyle="--", linewidth=1)
    ax.axhline(9.5, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel("apples per agent (30 x 500 steps, food_d37)")
    ax.set_ylabel("agents crossed (of 10)")
    ax.set_xlim(0, results["ceiling"]["free"] + 3)
    ax.set_ylim(0, 10.5)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Crossing against eating: every seed (dots), team means with 95% intervals over seeds,\n"
                 "the moonshot runs' candidate pairs (x) and trade-off curves (lines), means over seeds", fontsize=9)
    fig.tight_layout(rect=(0, 0, 0.725, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = [
    "FOLLOWER_LEADER",
    "TEAM_TITLES",
    "SCORE_WEIGHTS",
    "baseline_rows",
    "cloned_baseline",
    "CLONE_TRIALS",
    "CLONE_TRIAL_METRIC",
    "SHIPPED_EVALUATION_SEEDS",
    "best_pair",
    "evaluate_moonshot",
    "evaluate_trajectory_followers",
    "findings",
    "findings_text",
    "actual_game_variants",
    "held_out_against_baseline",
    "held_out_evaluation_ratios",
    "held_out_losses",
    "held_out_only",
    "held_out_paired",
    "held_out_paired_text",
    "held_out_table",
    "seed_summary",
    "seed_table",
    "shipped_baseline_trial_game",
    "shipped_comparison",
    "strategist_held_out",
    "strategist_summary",
    "team_table",
    "tradeoff_plot",
]
