"""The moonshot's comparisons with its baselines, matched and paired (docs/moonshot.md, the README).

Every baseline is given what the team was given, or the page says it was not measured:

* the plain temperature baseline (``baseline_t1.0_300``, the grid's 3000 episodes x 300 steps per seed);
* the *cloned baseline*: the team's member selection applied to the baseline's networks, nothing trained
  (``moonshot_report.cloned_baseline``); only training seed 0's networks are shipped, so it
  is compared on the shipped pair, episode by episode (docs/results/moonshot_cloned_baseline.json);
* the *compute-matched baseline*: the baseline trained for the team's environment steps, trials and rehearsal
  included (:func:`team_env_steps`); a row that says "not yet measured" until results hold it;
* and, beside them, the paper's T8 followers.

Compute is counted in environment steps: one step of one game with all its agents acting
(:func:`pipeline_env_steps`). A team's figures over training seeds are the mean and the IQM with 95%
stratified-bootstrap intervals; a comparison pairs the team's seed with the baseline's seed of the same number
(on the shipped pair: the same evaluation episode), and its words come from the paired interval
(:func:`ctma.eval.stats.compared_word`: "more" only where it excludes zero). Everything here renders from the
results dicts alone, so the tests check the page against the files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ctma.eval.stats import PairedComparison, compared_word, paired_comparison, seed_statistics

GOAL_CROSSED = 9.5
"""The moonshot's crossing goal: at least this many of 10 agents crossed (mean over seeds)."""
GRID_PRESETS = {"baseline": "baseline_t1.0_300", "trajectory_followers": "traj_T8_t1.5"}
"""The grid presets of the moonshot results' grid teams (their training steps per episode)."""
METRICS = {"crossed_mean": "agents crossed", "apples_per_agent_mean": "apples per agent"}
PER_SEED_TEAMS = ("moonshot", "baseline", "cloned_baseline", "compute_matched_baseline", "trajectory_followers")
"""The teams of :func:`per_seed_rows`, in the order of the tables."""
NOT_YET_MEASURED = "not yet measured"
NOT_OVER_SEEDS = "not measured over training seeds"


# ---------------------------------------------------------------------- compute


def _steps_of_follower(spec: Any, sims: Any) -> int:
    """Steps per training episode of one trained follower: its own ``steps``, else its sim's episode length.

    Raises:
        ConfigError: For a follower of a sim kind whose episode length is not known here.
    """
    from ctma.config import ConfigError

    if spec.params.get("steps"):
        return int(spec.params["steps"])
    lengths = {"follower_harvest": sims.harvest_length, "leader": sims.leader_length}
    kinds = spec.params.get("sim_kinds") or []
    if len(kinds) == 1 and kinds[0] in lengths:
        return int(lengths[kinds[0]])
    raise ConfigError(f"follower {spec.label!r}: no episode length known for sim kinds {kinds}; give it `steps`")


def pipeline_env_steps(config: Mapping[str, Any]) -> dict[str, int]:
    """The environment steps a pipeline run of ``config`` (a moonshot run's ``config.yaml``) spends on its team,
    by part.

    ``followers``: every trained follower's episodes x steps. ``member trials``: the clone trials of the
    candidate pairs' handoff (``clone_best``: the first team's members by crossing, the second's by harvest,
    both in the first's training game) and clone candidates (members x trials x the cloned team's training
    steps), each set played once. ``leaders``: each leader scored in the leader sim. ``rehearsal``: every pair
    played in the perceived map before the choice (0 for a strategist that does not rehearse). ``master
    policy``: its payoff tables on the drawn training variants. The held-out reports and the final evaluation
    are measurements, not counted.

    Raises:
        ConfigError: For a config whose leaders learn (their learning steps are not counted here), whose
            strategist is neither ``rehearsal`` nor ``master-policy``, or that names no ``pairs``.
    """
    from ctma.config import ConfigError, load_config
    from ctma.games.crossing.scouts.sims import SimBuildConfig
    from ctma.games.crossing.strategist.rehearsal import RehearsalTrainConfig
    from ctma.games.crossing.strategist.training import MasterPolicyTrainConfig
    from ctma.pipeline import PipelineConfig

    pipeline = load_config(PipelineConfig, dict(config))
    kinds = {"rehearsal": RehearsalTrainConfig, "master-policy": MasterPolicyTrainConfig}
    if pipeline.strategist.id not in kinds:
        raise ConfigError(f"strategist {pipeline.strategist.id!r}: env-steps are counted for {sorted(kinds)} only")
    learning = [spec.label for spec in pipeline.leaders if spec.train]
    if learning:
        raise ConfigError(f"leaders {learning} learn in the leader sim; their learning steps are not counted")
    sims = SimBuildConfig.model_validate(pipeline.scout.params.get("sims", {}))
    agents = int(pipeline.game.num_agents)
    steps = {spec.label: _steps_of_follower(spec, sims) for spec in pipeline.followers}
    train = kinds[pipeline.strategist.id].model_validate(pipeline.strategist.train or {})
    pairs = [tuple(pair) for pair in train.pairs] if train.pairs else None
    if pairs is None:
        raise ConfigError("a strategist without `pairs` plays every leader with every follower; name the pairs")
    used = {follower for _, follower in pairs}
    trial_sets = {(h.first, h.then, h.member_trials, h.temperature): 2 * agents * h.member_trials * steps[h.first]
                  for h in train.handoff_followers if h.clone_best and h.name in used}
    trial_sets.update({(c.of, c.by, c.trials, c.temperature): agents * c.trials * steps[c.of]
                       for c in train.clone_followers if c.name in used})
    rehearsal = getattr(train, "rehearsal", None) or train.evaluation
    rehearses = isinstance(train, RehearsalTrainConfig)
    variants = train.variants if isinstance(train.variants, int) else len(train.variants)
    return {
        "followers": sum(int(spec.params["episodes"]) * steps[spec.label] for spec in pipeline.followers),
        "member trials": sum(trial_sets.values()),
        "leaders": len(pipeline.leaders) * pipeline.leader_eval_episodes * sims.leader_length,
        "rehearsal": len(pairs) * rehearsal.episodes * rehearsal.steps if rehearses else 0,
        "master policy": variants * len(pairs) * train.evaluation.episodes * train.evaluation.steps,
    }


TEAM_PARTS = ("followers", "member trials", "leaders")
"""The parts of :func:`pipeline_env_steps` behind every chosen team; the choice adds the rehearsal, or the master
policy's tables for a strategist that does not rehearse (:func:`choice_part`)."""


def choice_part(parts: Mapping[str, int]) -> str:
    """The part the strategist's choice is made from: its rehearsal in the perceived map where it rehearses (a
    rehearsal's choice does not use the master policy), else its master policy's payoff tables."""
    return "rehearsal" if parts["rehearsal"] else "master policy"


def team_env_steps(parts: Mapping[str, int]) -> int:
    """The environment steps behind the team a pipeline chooses: training, trials, leader scores and what the
    choice is made from (:data:`TEAM_PARTS`, :func:`choice_part`)."""
    return sum(parts[part] for part in TEAM_PARTS) + parts[choice_part(parts)]


def grid_env_steps(row: Mapping[str, Any], team: str) -> int:
    """A grid team's training environment steps: its checkpoint's episodes x its preset's steps per episode."""
    from ctma.experiments.paper import PRESETS

    return int(row["checkpoint"]) * int(PRESETS[GRID_PRESETS[team]]["steps"])


def cloned_baseline_env_steps(cloned: Mapping[str, Any], baseline_steps: int) -> int:
    """The cloned baseline's environment steps: the baseline's training and its members' clone trials."""
    info = cloned["cloned_baseline"]
    return baseline_steps + len(info["member_scores"]) * int(info["trials"]) * int(info["trial_steps"])


# ---------------------------------------------------------------------- per-seed rows


def per_seed_rows(results: Mapping[str, Any], configs: Mapping[int, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every training seed's row of every team with per-seed results: ``{team, seed, crossed_mean,
    apples_per_agent_mean, env_steps}`` (the moonshot's env-steps from its run's config, ``configs[seed]``)."""
    rows = []
    for run in results["teams"]["moonshot"]["runs"]:
        rows.append(_row("moonshot", run, team_env_steps(pipeline_env_steps(configs[run["seed"]]))))
    for team in ("baseline", "trajectory_followers"):
        rows += [_row(team, run, grid_env_steps(run, team)) for run in results["teams"][team]["runs"]]
    return rows


def _row(team: str, run: Mapping[str, Any], env_steps: int) -> dict[str, Any]:
    return {"team": team, "seed": run["seed"], "crossed_mean": run["crossed_mean"],
            "apples_per_agent_mean": run["apples_per_agent_mean"], "env_steps": env_steps}


def committed_rows(results: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """The results' ``per_seed`` rows (:func:`per_seed_rows`, written by examples/moonshot/moonshot.py).

    Raises:
        ValueError: For results without them.
    """
    if "per_seed" not in results:
        raise ValueError("the moonshot results have no per_seed rows: add them with "
                         "`python examples/moonshot/moonshot.py --per-seed FILE`")
    return list(results["per_seed"])


def rows_of(rows: Sequence[Mapping[str, Any]], team: str) -> list[Mapping[str, Any]]:
    """One team's per-seed rows, by seed."""
    return sorted((row for row in rows if row["team"] == team), key=lambda row: row["seed"])


def paired_over_seeds(rows: Sequence[Mapping[str, Any]], team: str, baseline: str, key: str) -> PairedComparison:
    """``team`` against ``baseline`` on ``key``, each seed against the baseline's seed of the same number (the
    seeds both have).

    Raises:
        ValueError: If they share no seed.
    """
    mine = {row["seed"]: row[key] for row in rows_of(rows, team)}
    theirs = {row["seed"]: row[key] for row in rows_of(rows, baseline)}
    seeds = sorted(set(mine) & set(theirs))
    if not seeds:
        raise ValueError(f"{team} and {baseline} share no training seed")
    return paired_comparison([mine[s] for s in seeds], [theirs[s] for s in seeds])


# ---------------------------------------------------------------------- tables


def _count(steps: int | None) -> str:
    return "-" if steps is None else f"{steps:,}"


def _signed(comparison: PairedComparison) -> str:
    d = comparison.difference
    if not d.has_interval:
        return f"{d.value:+.2f}"
    return f"{d.value:+.2f} [{d.low:+.2f}, {d.high:+.2f}]"


def _probability(comparison: PairedComparison) -> str:
    p = comparison.probability_of_improvement
    return p.text(2)


TEAM_LABELS = {
    "moonshot": "**moonshot**: each run's strategist's team",
    "baseline": "temperature baseline (T0 = 1.0, 300 steps)",
    "cloned_baseline": "cloned baseline: the baseline's best member's clones, nothing trained",
    "compute_matched_baseline": "compute-matched baseline: the baseline trained for the team's env-steps",
    "trajectory_followers": "the paper's T8 followers (T0 = 1.5), zone on T8",
}


def compute_text(results: Mapping[str, Any], configs: Mapping[int, Mapping[str, Any]]) -> str:
    """What the moonshot runs spent, by part (:func:`pipeline_env_steps` of each run's config, ``configs`` by
    seed), against the temperature baseline's training.

    Raises:
        ValueError: If the runs' configs spend different env-steps (one sentence cannot say them).
    """
    baseline = sorted({row["env_steps"] for row in rows_of(committed_rows(results), "baseline")})
    parts = {seed: pipeline_env_steps(config) for seed, config in sorted(configs.items())}
    first = next(iter(parts.values()))
    if any(p != first for p in parts.values()):
        raise ValueError("the moonshot runs' configs spend different env-steps; a table per seed is needed")
    choice = choice_part(first)
    spent = ", ".join(f"{part} {first[part]:,}" for part in (*TEAM_PARTS, choice))
    text = (f"Env-steps per moonshot run ({len(parts)} runs, the same in each): {spent}; in all "
            f"{team_env_steps(first):,}, {team_env_steps(first) / baseline[-1]:.2f}× the temperature baseline's "
            f"{baseline[-1]:,} of training.")
    if choice == "rehearsal":
        text += (f" Its strategist's master policy also played {first['master policy']:,} env-steps of payoff "
                 "tables on drawn training variants, which the rehearsal's choice on the perceived map does not "
                 "use (not counted).")
    return text + " The held-out reports and the evaluation are measurements, not counted."


def matched_table(results: Mapping[str, Any], cloned: Mapping[str, Any]) -> str:
    """Each team over its training seeds beside what it was given: env-steps, mean and IQM with 95%
    stratified-bootstrap intervals over seeds; the baselines not measured over seeds say so."""
    rows = committed_rows(results)
    team_steps = rows_of(rows, "moonshot")[0]["env_steps"]
    base_steps = rows_of(rows, "baseline")[0]["env_steps"]
    lines = [
        "| team | env-steps per seed | seeds | agents crossed: mean [95% CI] | IQM | apples per agent: mean [95% CI] "
        "| IQM |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for team in PER_SEED_TEAMS:
        mine = rows_of(rows, team)
        if mine:
            stats = [seed_statistics([r[key] for r in mine]) for key in METRICS]
            steps = sorted({r["env_steps"] for r in mine})
            cells = " | ".join(f"{s.mean.text()} | {s.iqm.value:.2f}" for s in stats)
            lines.append(f"| {TEAM_LABELS[team]} | {' / '.join(_count(s) for s in steps)} | {len(mine)} | {cells} |")
        elif team == "cloned_baseline":
            lines.append(f"| {TEAM_LABELS[team]} | {_count(cloned_baseline_env_steps(cloned, base_steps))} | 0 | "
                         "only seed 0's networks are shipped: on the shipped pair below | - | - | - |")
        else:
            lines.append(f"| {TEAM_LABELS[team]} | {_count(team_steps)} | 0 | {NOT_YET_MEASURED} | - | - | - |")
    return "\n".join(lines) + "\n"


def paired_table(results: Mapping[str, Any]) -> str:
    """The moonshot team against each baseline, seed by seed: the mean paired difference with its 95% bootstrap
    interval and P(team > baseline) per metric, and what the interval allows a claim to say."""
    rows = committed_rows(results)
    lines = [
        "| moonshot − | pairs (seeds) | agents crossed: difference [95% CI] | P(improvement) | apples per agent: "
        "difference [95% CI] | P(improvement) | the claim it allows |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for team in PER_SEED_TEAMS[1:]:
        if not rows_of(rows, team):
            why = ("over training seeds: not measured (one shipped seed; see the shipped pair)"
                   if team == "cloned_baseline" else NOT_YET_MEASURED)
            lines.append(f"| {TEAM_LABELS[team]} | 0 | - | - | - | - | {why} |")
            continue
        crossed, apples = (paired_over_seeds(rows, "moonshot", team, key) for key in METRICS)
        lines.append(f"| {TEAM_LABELS[team]} | {crossed.pairs} | {_signed(crossed)} | {_probability(crossed)} | "
                     f"{_signed(apples)} | {_probability(apples)} | {claim_words(crossed, apples)} |")
    return "\n".join(lines) + "\n"


def claim_words(crossed: PairedComparison, apples: PairedComparison) -> str:
    """What a claim may say of one comparison, from its paired intervals."""
    return (f"crosses {compared_word(crossed, 'more', 'fewer', 'a difference not resolved')}; "
            f"apples: {compared_word(apples, 'more', 'fewer', 'difference not resolved')}")


# ---------------------------------------------------------------------- the shipped pair, episode by episode


SHIPPED_LABELS = {
    "moonshot": "`pretrained:moonshot`",
    "baseline": "`pretrained:baseline`",
    "cloned_baseline": "cloned baseline: `pretrained:baseline`'s best member's clones",
}


def _episodes(cloned: Mapping[str, Any], team: str, metric: str) -> tuple[list[float], list[int]]:
    """A team's episode figures of the shipped comparison, and each episode's evaluation seed (its stratum)."""
    values: list[float] = []
    strata: list[int] = []
    for run in cloned["teams"][team]["runs"]:
        values += run[metric]
        strata += [run["seed"]] * len(run[metric])
    return values, strata


def shipped_paired(cloned: Mapping[str, Any], team: str, baseline: str, metric: str) -> PairedComparison:
    """Two teams of the shipped comparison episode by episode (the same episodes), stratified by evaluation
    seed."""
    mine, strata = _episodes(cloned, team, metric)
    theirs, their_strata = _episodes(cloned, baseline, metric)
    if strata != their_strata:
        raise ValueError(f"{team} and {baseline} were not played on the same evaluation seeds and episodes")
    return paired_comparison(mine, theirs, strata)


def shipped_table(results: Mapping[str, Any], cloned: Mapping[str, Any]) -> str:
    """The shipped moonshot team, the shipped baseline and the cloned baseline on the same episodes: each team's
    mean with its 95% interval over episodes (stratified by evaluation seed), and the moonshot against each
    baseline episode by episode (the env-steps are training seed 0's, whose networks are shipped)."""
    evaluation = cloned["evaluation"]
    rows = committed_rows(results)
    team_steps, baseline_steps = (next(r["env_steps"] for r in rows_of(rows, team) if r["seed"] == 0)
                                  for team in ("moonshot", "baseline"))
    steps = {"moonshot": team_steps, "baseline": baseline_steps,
             "cloned_baseline": cloned_baseline_env_steps(cloned, baseline_steps)}
    lines = ["| team | env-steps | episodes | agents crossed: mean [95% CI] | apples per agent: mean [95% CI] |",
             "|---|---:|---:|---:|---:|"]
    for team, label in SHIPPED_LABELS.items():
        stats = []
        for metric in ("crossed", "apples_per_agent"):
            values, strata = _episodes(cloned, team, metric)
            stats.append(seed_statistics(values, strata).mean.text())
        lines.append(f"| {label} | {steps[team]:,} | {len(values)} | {stats[0]} | {stats[1]} |")
    lines += ["", "| `pretrained:moonshot` − | agents crossed: difference [95% CI] | P(improvement) | "
              "apples per agent: difference [95% CI] | P(improvement) | the claim it allows |",
              "|---|---:|---:|---:|---:|---|"]
    for baseline in ("baseline", "cloned_baseline"):
        crossed, apples = (shipped_paired(cloned, "moonshot", baseline, m) for m in ("crossed", "apples_per_agent"))
        lines.append(f"| {SHIPPED_LABELS[baseline]} | {_signed(crossed)} | {_probability(crossed)} | "
                     f"{_signed(apples)} | {_probability(apples)} | {claim_words(crossed, apples)} |")
    info = cloned["cloned_baseline"]
    lines += ["", f"{evaluation['map']}, `{evaluation['rules']}` rules, {evaluation['episodes']} episodes × "
              f"{evaluation['steps']} steps at each evaluation seed ({', '.join(map(str, evaluation['seeds']))}): "
              "`pretrained:moonshot`'s evaluation episodes, the baselines without a zone. One training seed "
              "(the shipped networks of seed 0), so each interval is over the episodes (resampled within each "
              "evaluation seed), not over training seeds. The cloned baseline's member: "
              f"{info['best_member']}, whose clones ate most ({max(info['member_scores']):.2f} apples per agent) in "
              f"{info['trials']} trial episodes of {info['trial_steps']} steps of the baseline's training game."]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- the goal


def goal_verdict(results: Mapping[str, Any], cloned: Mapping[str, Any]) -> dict[str, Any]:
    """The moonshot goal, as the results show it: ≥ 9.5 agents crossed (mean over seeds) and more apples per
    agent than every baseline with the paired interval above zero. ``apples`` maps each baseline to its word
    over training seeds (``more``, ``fewer``, ``not resolved``, :data:`NOT_OVER_SEEDS` or
    :data:`NOT_YET_MEASURED`); ``met`` only where every one is ``more``. ``shipped`` holds the shipped team's
    apples against the shipped baseline and the cloned baseline, episode by episode (one training seed)."""
    rows = committed_rows(results)
    crossed = seed_statistics([r["crossed_mean"] for r in rows_of(rows, "moonshot")])
    apples: dict[str, str] = {}
    for team in ("baseline", "cloned_baseline", "compute_matched_baseline"):
        if rows_of(rows, team):
            apples[team] = compared_word(paired_over_seeds(rows, "moonshot", team, "apples_per_agent_mean"),
                                         "more", "fewer", "not resolved")
        else:
            apples[team] = NOT_OVER_SEEDS if team == "cloned_baseline" else NOT_YET_MEASURED
    shipped = {team: shipped_paired(cloned, "moonshot", team, "apples_per_agent")
               for team in ("baseline", "cloned_baseline")}
    return {
        "crossed": crossed.mean,
        "crossed_met": crossed.mean.value >= GOAL_CROSSED,
        "apples": apples,
        "shipped": shipped,
        "met": crossed.mean.value >= GOAL_CROSSED and all(word == "more" for word in apples.values()),
    }


def meets_goal_against_baseline(rows: Sequence[Mapping[str, Any]], baseline: Sequence[Mapping[str, Any]]) -> bool:
    """Whether per-seed rows (``seed``, ``crossed_mean``, ``apples_per_agent_mean``) cross ≥ 9.5 on average and
    eat more apples per agent than the same seeds' baseline rows, the paired interval above zero."""
    theirs = {row["seed"]: row["apples_per_agent_mean"] for row in baseline}
    paired = [row for row in rows if row["seed"] in theirs]
    if not paired:
        return False
    crossed = sum(row["crossed_mean"] for row in rows) / len(rows)
    apples = paired_comparison([row["apples_per_agent_mean"] for row in paired],
                               [theirs[row["seed"]] for row in paired])
    return crossed >= GOAL_CROSSED and apples.direction == "higher"


__all__ = [
    "GOAL_CROSSED",
    "NOT_OVER_SEEDS",
    "NOT_YET_MEASURED",
    "PER_SEED_TEAMS",
    "TEAM_PARTS",
    "choice_part",
    "claim_words",
    "cloned_baseline_env_steps",
    "committed_rows",
    "compute_text",
    "goal_verdict",
    "grid_env_steps",
    "matched_table",
    "meets_goal_against_baseline",
    "paired_over_seeds",
    "paired_table",
    "per_seed_rows",
    "pipeline_env_steps",
    "rows_of",
    "shipped_paired",
    "shipped_table",
    "team_env_steps",
]
