"""Where the moonshot teams' apples come from: each team's harvest of pile 1 and pile 2 against the pile's bound,
the ripe pile-2 apples it leaves standing and the agents it keeps there
(:class:`ctma.games.crossing.harvest.HarvestMetrics`),
played on pipeline runs as their evaluate step plays a pair (``examples/moonshot/moonshot_harvest.py`` commits them in
docs/results/moonshot_harvest.json; :func:`harvest_table` and :func:`harvest_verdicts` read that dict alone).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tradeoff_curves import KEEPERS_FIRST_CALL, _RunEvaluation, home_keepers_pair, late_call_pair

from ctma.config import ConfigError
from ctma.eval.metrics import plus_minus
from ctma.experiments.results import seed_summary
from ctma.games.crossing.ceiling import ceiling
from ctma.games.crossing.harvest import HARVEST_KEYS, HarvestMetrics
from ctma.roles.strategist.candidates import FollowerCandidate, LeaderCandidate

Pair = tuple[LeaderCandidate, FollowerCandidate]
TeamBuilder = Callable[[Any], Pair]
"""``builder(candidates) -> (leader, follower)``: a team made of a run's candidates."""


def _pair(leader: str, follower: str) -> TeamBuilder:
    return lambda candidates: (candidates.leader(leader), candidates.follower(follower))


def _late_call(step: int) -> TeamBuilder:
    return lambda c: late_call_pair(c.leader("goal_call"), c.follower("late_handoff"), step)


def _keepers(step: int) -> TeamBuilder:
    return lambda c: home_keepers_pair(c.leader("goal_call"), c.follower("late_handoff"), step)


HARVEST_TEAMS: dict[str, TeamBuilder] = {
    "eaters alone (`none+eater`)": _pair("none", "eater"),
    "everyone across, then eaters (`goal_park+handoff`)": _pair("goal_park", "handoff"),
    f"late call at {KEEPERS_FIRST_CALL} (`goal_call+late_handoff`)": _late_call(KEEPERS_FIRST_CALL),
    "late call at 300 (`goal_call+late_handoff`)": _pair("goal_call", "late_handoff"),
    "keepers follow at 400": _keepers(400),
    "keepers never follow (500)": _keepers(500),
    "keepers follow at 350, best members' clones (`goal_keepers350+keepers_clones350`)": _pair(
        "goal_keepers350", "keepers_clones350"),
    "keepers follow at 400, best members' clones (`goal_keepers400+keepers_clones400`)": _pair(
        "goal_keepers400", "keepers_clones400"),
}
"""The teams whose harvest the page accounts for, by label: the eaters alone, the whole team across at the start,
the late call, the keepers' curve and the keepers' late calls played by the best members' clones
(docs/moonshot.md)."""


def _harvest_row(evaluation: _RunEvaluation, pair: Pair, episodes: int | None) -> dict[str, Any]:
    """One team on one run's evaluate-step episodes: its two numbers and its harvest (means over episodes)."""
    config = evaluation.config
    count = episodes or config.evaluation.episodes
    harvest = HarvestMetrics(count, config.game.num_agents, config.crossed_region)
    row = evaluation.play(pair, episodes, on_step=harvest.observe)
    summary = harvest.summary()
    for key in HARVEST_KEYS:
        values = summary[key][~np.isnan(summary[key])]
        row[key] = float(values.mean()) if values.size else None
    return row


def harvest_results(runs: Sequence[Path], episodes: int | None = None,
                    teams: dict[str, TeamBuilder] = HARVEST_TEAMS) -> dict[str, Any]:
    """Every team of ``teams`` played on every run, with the piles' bounds, for docs/results/moonshot_harvest.json.

    Args:
        runs: Pipeline run directories trained at least through their leaders step.
        episodes: Episodes per team and run (default: the runs' evaluate step's).
        teams: Label -> how the team is made of a run's candidates (default :data:`HARVEST_TEAMS`).

    Raises:
        ConfigError: If a run lacks a candidate a team is made of.
    """
    evaluations = [_RunEvaluation.load(run) for run in runs]
    rows: dict[str, list[dict[str, Any]]] = {label: [] for label in teams}
    for evaluation in evaluations:
        for label, build in teams.items():
            try:
                pair = build(evaluation.candidates)
            except KeyError as error:
                raise ConfigError(f"{evaluation.path}: the team {label!r} needs a candidate: {error}") from None
            rows[label].append(_harvest_row(evaluation, pair, episodes))
    first = evaluations[0].config
    from ctma.pipeline.steps import evaluation_game

    bound = ceiling(evaluation_game(first), "free", first.evaluation.steps, first.crossed_region)
    return {
        "evaluation": {"map": first.game.map, "rules": first.game.rules,
                       "episodes": episodes or first.evaluation.episodes, "steps": first.evaluation.steps},
        "bounds": {"home": bound.near_total, "across": bound.far_total, "agents": bound.num_agents},
        "runs": [{"seed": e.config.seed} for e in evaluations],
        "teams": rows,
    }


def team_summary(rows: list[dict[str, Any]], key: str) -> tuple[Any, Any]:
    """Mean over seeds ± 95% t half-width of ``key``, over the seeds that have it ((None, None) if none)."""
    present = [row for row in rows if row[key] is not None]
    return seed_summary(present, key) if present else (None, None)


def _ratio(eaten: float | None, bound: int) -> float | None:
    """The share of a pile's bound eaten (None without a bound: a map without apples there)."""
    return None if eaten is None or bound <= 0 else eaten / bound


def _share(eaten: float | None, bound: int) -> str:
    share = _ratio(eaten, bound)
    return "—" if share is None else f"{100 * share:.0f}%"


def harvest_table(results: dict[str, Any]) -> str:
    """Each team's two numbers and harvest: means over seeds ± 95% t-intervals, piles against their bounds."""
    home, across = results["bounds"]["home"], results["bounds"]["across"]
    lines = [f"| team | seeds | agents crossed | apples per agent | apples at pile 1 (bound {home}) | apples at "
             f"pile 2 (bound {across}) | share of pile 2's bound | ripe pile-2 apples standing per step | agents at "
             "pile 2 per step |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, rows in results["teams"].items():
        across_mean = team_summary(rows, "apples_across")
        lines.append(
            f"| {label} | {len(rows)} | {plus_minus(*team_summary(rows, 'crossed_mean'))} | "
            f"{plus_minus(*team_summary(rows, 'apples_per_agent_mean'))} | "
            f"{plus_minus(*team_summary(rows, 'apples_home'), 1)} | "
            f"{plus_minus(*across_mean, 1)} | {_share(across_mean[0], across)} | "
            f"{plus_minus(*team_summary(rows, 'ripe_across'))} | {plus_minus(*team_summary(rows, 'agents_across'))} |")
    return "\n".join(lines)


def harvest_verdicts(results: dict[str, Any]) -> dict[str, Any]:
    """What the page says of the harvest, as numbers: the eaters' harvest of each pile, the pile-2 apples they
    leave standing, the apples per agent a full pile-2 harvest would add to them, and the team harvesting pile 2
    most."""
    eaters = results["teams"]["eaters alone (`none+eater`)"]
    home, across = results["bounds"]["home"], results["bounds"]["across"]
    eaten_across = team_summary(eaters, "apples_across")[0]
    eaten_home = team_summary(eaters, "apples_home")[0]
    best_team = max(results["teams"], key=lambda label: team_summary(results["teams"][label], "apples_across")[0])
    best_across = team_summary(results["teams"][best_team], "apples_across")[0]
    return {
        "best_across_team": best_team,
        "best_ripe_standing": team_summary(results["teams"][best_team], "ripe_across")[0],
        "eaters_home_share": _ratio(eaten_home, home),
        "eaters_across_share": _ratio(eaten_across, across),
        "eaters_ripe_standing": team_summary(eaters, "ripe_across")[0],
        "eaters_agents_across": team_summary(eaters, "agents_across")[0],
        "best_across_share": _ratio(best_across, across),
        "missing_across_per_agent": (across - eaten_across) / results["bounds"]["agents"],
    }


__all__ = ["HARVEST_TEAMS", "TeamBuilder", "harvest_results", "harvest_table", "harvest_verdicts", "team_summary"]
