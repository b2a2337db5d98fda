"""Trade-off curves of a pipeline's candidate designs: one candidate pair varied along a setting (the late call's
step, a split team's agents at home, the step at which a late call's keepers of the home pile follow), each point
played in every run's evaluate step as it plays a pair.

:func:`tradeoff_sweeps` evaluates the curves (it needs the pipeline run directories; ``examples/moonshot/moonshot.py``
commits them in docs/results/moonshot.json); :func:`curve_table` and :func:`curve_points` read them back from
that dict alone. A point that is one of a run's own candidate pairs must reproduce the run's recorded row of it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from comparisons import meets_goal_against_baseline

from ctma.config import ConfigError
from ctma.eval.metrics import plus_minus
from ctma.experiments.results import seed_summary
from ctma.roles.strategist.candidates import FollowerCandidate, LeaderCandidate

CALL_STEPS = (100, 150, 200, 250, 300, 350, 400)
"""The late call's sweep: the step at which the zone leaves the goal and the agents not yet in it follow."""
HOME_EATERS = (0, 1, 2, 3, 5, 7, 10)
"""The split team's sweep: how many agents (0..k-1) act with the eaters' networks and stay home."""
KEEPERS_FIRST_CALL = 150
"""The keepers' curve: the step at which the zone first leads and the agents not eating at home follow."""
KEEPERS_RECALL_DWELL = 20
"""The keepers' curve: steps per waypoint of the zone's second lead (the keepers have little time left)."""
KEEPER_STEPS = (150, 250, 300, 350, 400, 450, 500)
"""The keepers' curve: the step of the second call, at which the keepers follow (150: at the first call, like
every other agent; 500, the episode's end: never)."""
KEEPERS_SWEEP = ("goal_call", "late_handoff", "step the keepers follow", KEEPER_STEPS)
SWEEPS = {
    "late_call": ("goal_call", "late_handoff", "step of the call", CALL_STEPS),
    "home_eaters": ("goal_park", "mixed2", "agents eating at home", HOME_EATERS),
}
"""Each trade-off curve: the pipeline's (leader, follower) candidates it varies, what it varies, its values."""


def late_call_pair(leader: LeaderCandidate, follower: FollowerCandidate, step: int) -> tuple[LeaderCandidate,
                                                                                                 FollowerCandidate]:
    """A late call (a leader whose zone waits on the goal first, a ``follow_from`` handoff team) moved to ``step``:
    a segment-form leader's first segment ``{at: goal, steps: N}`` holds ``step`` steps (a leader of the deprecated
    fields gets ``hold_goal_until``).

    Raises:
        ConfigError: If a segment-form leader's first segment is no wait on the goal.
    """
    params = dict(leader.params)
    if "segments" in params:
        segments = [dict(segment) for segment in params["segments"]]
        if not segments or segments[0].get("at") != "goal" or "steps" not in segments[0]:
            raise ConfigError(f"leader {leader.name!r} is no late call: its first segment must wait on the goal, "
                              "{at: goal, steps: N}")
        segments[0]["steps"] = step
        params["segments"] = segments
    else:
        params["hold_goal_until"] = step
    return (leader.model_copy(update={"params": params}),
            follower.model_copy(update={"params": {**follower.params, "follow_from": step}}))


def recall_segments(segments: Sequence[Mapping[str, Any]], step: int, dwell: int) -> list[dict[str, Any]]:
    """A late call's segments (a wait on the goal, the route, the park on the goal) with a second call: after the
    route, the zone waits on the goal until ``step`` and leads along the route once more, ``dwell`` steps per
    waypoint, before it parks.

    Raises:
        ConfigError: If the segments are not a wait, a route and a park.
    """
    if len(segments) != 3 or "route" not in segments[1] or segments[2].get("at") != "goal":
        raise ConfigError("a second call needs a late call's three segments: {at: goal, ...}, {route: ...}, "
                          f"{{at: goal, ...}}; got {len(segments)} segments")
    wait, route, park = (dict(segment) for segment in segments)
    return [wait, route, {"at": "goal", "until": step}, {**route, "steps": dwell}, park]


def home_eaters_pair(leader: LeaderCandidate, follower: FollowerCandidate, count: int) -> tuple[
        LeaderCandidate, FollowerCandidate]:
    """A split team of two parts with agents 0..count-1 in its first part (the part of agent 0: the eaters in
    examples/moonshot/moonshot_handset.yaml) and the rest in the second; a part left without agents is dropped."""
    parts = follower.params["parts"]
    if len(parts) != 2 or 0 not in parts[0]["agents"]:
        raise ConfigError(f"follower {follower.name!r} is no two-part split team whose first part holds agent 0")
    agents = [list(range(count)), list(range(count, 10))]
    split = [{**part, "agents": share} for part, share in zip(parts, agents, strict=True) if share]
    return leader, follower.model_copy(update={"params": {**follower.params, "parts": split}})


def home_keepers_pair(leader: LeaderCandidate, follower: FollowerCandidate, step: int) -> tuple[
        LeaderCandidate, FollowerCandidate]:
    """A late call at :data:`KEEPERS_FIRST_CALL` that keeps the agents eating at home (those that ate outside the
    zone in the last ``keeper_window`` steps) until ``step``, when the zone leads along the route once more
    (:data:`KEEPERS_RECALL_DWELL` steps per waypoint: :func:`recall_segments`, or the deprecated ``recall_at``
    for a leader of the deprecated fields); at the first call's step it is the plain late call."""
    leader, follower = late_call_pair(leader, follower, KEEPERS_FIRST_CALL)
    if step == KEEPERS_FIRST_CALL:
        return leader, follower
    if "segments" in leader.params:
        params = {**leader.params, "segments": recall_segments(leader.params["segments"], step, KEEPERS_RECALL_DWELL)}
    else:
        params = {**leader.params, "recall_at": step, "recall_dwell": KEEPERS_RECALL_DWELL}
    return (leader.model_copy(update={"params": params}),
            follower.model_copy(update={"params": {**follower.params, "keepers_until": step}}))


SWEEP_PAIRS = {"late_call": late_call_pair, "home_eaters": home_eaters_pair, "home_keepers": home_keepers_pair}
"""How each curve varies its pair: ``(leader, follower, value) -> (leader, follower)``."""


def strategist_candidates(config: Any, layout: Any) -> Any:
    """A run's candidate set as its strategist step has or will have it: the stored one once step 4 finished,
    else built from steps 1-3 as step 4 builds it, the member trials of its clone candidates played first
    (:func:`~ctma.games.crossing.strategist.training.member_trials`, on the strategist's seeds), so that a run
    stopped after its leaders step plays the teams of best members' clones the finished run would.

    Raises:
        ConfigError: If step 4 has not finished and the strategist does not learn, or step 3 has not finished.
    """
    from ctma.games.crossing.strategist.training import MasterPolicyTrainConfig, member_trials
    from ctma.pipeline.plan import make_plan
    from ctma.pipeline.steps import run_candidates, strategist_lesson

    candidates = run_candidates(config, layout)  # the stored set, or the checks and a set without trials
    settings = make_plan(config).strategist
    if layout.strategist.is_file() or not isinstance(settings, MasterPolicyTrainConfig):
        return candidates
    lesson = strategist_lesson(config, layout)
    trials = member_trials(settings, lesson)
    return settings.candidates(lesson, trials) if trials else candidates


@dataclass(frozen=True)
class _RunEvaluation:
    """A pipeline run's evaluate step, as a curve replays it: its game, episodes, seed, problem, crossed region,
    candidates and recorded rows (loaded once per run). A run whose leaders step (3) has finished will do: its
    candidates are built as its strategist step builds them, and it has no recorded rows before step 5."""

    path: Path
    config: Any
    candidates: Any
    problem: Any
    recorded: dict[str, Any]

    @classmethod
    def load(cls, run: Path) -> _RunEvaluation:
        from ctma.config import load_config, load_yaml
        from ctma.pipeline import PipelineConfig, RunLayout
        from ctma.pipeline.steps import load_strategist, load_world
        from ctma.roles import make_role

        layout = RunLayout(Path(run))
        config = load_config(PipelineConfig, load_yaml(layout.path / "config.yaml"))
        strategist: Any = (load_strategist(layout) if layout.strategist.is_file()
                           else make_role("strategist", config.strategist.id, config.strategist.params))
        return cls(
            path=layout.path,
            config=config,
            candidates=strategist_candidates(config, layout),
            problem=strategist.perceive(load_world(layout)),
            recorded=json.loads(layout.evaluation.read_text()) if layout.evaluation.is_file() else {},
        )

    def play(self, pair: tuple[LeaderCandidate, FollowerCandidate], episodes: int | None,
             on_step: Any = None) -> dict[str, Any]:
        """One pair on the evaluate step's episodes (``episodes`` of them, default the step's own); ``on_step``
        watches every step (:func:`ctma.eval.leader.evaluate_leader`'s hook)."""
        from ctma.eval.leader import evaluate_leader
        from ctma.pipeline.steps import evaluation_game, evaluation_seed
        from ctma.roles.strategist import candidate_team

        config = self.config
        episodes = episodes or config.evaluation.episodes
        game, seed = evaluation_game(config), evaluation_seed(config)
        leader, actor = candidate_team(*pair, self.problem, game, episodes, seed)
        result = evaluate_leader(leader, actor, game, episodes, config.evaluation.steps, config.crossed_region,
                                 seed, problem=self.problem, on_step=on_step)
        return {"seed": config.seed, **{k: result[k] for k in _SUMMARY_KEYS}}


_SUMMARY_KEYS = ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci")


def tradeoff_sweeps(
    runs: Sequence[Path],
    episodes: int | None = None,
    sweeps: Mapping[str, tuple[str, str, str, Sequence[int]]] = SWEEPS,
) -> dict[str, Any]:
    """The trade-off curves: for each pipeline run, its candidates varied along each curve and played as its
    evaluate step plays a pair. A point whose pair is one of the run's own candidate pairs names it
    (``pair``), and must equal that pair's recorded row where the run has one (its evaluate step finished, and
    the point played on as many episodes).

    Args:
        runs: Finished pipeline run directories.
        episodes: Episodes per point (default: the runs' evaluate step's).
        sweeps: Curve name (a key of :data:`SWEEP_PAIRS`) -> (leader candidate, follower candidate, what is
            varied, its values); default :data:`SWEEPS`.

    Raises:
        ConfigError: If a run lacks a candidate a curve varies, or a point that is one of the run's own pairs
            does not reproduce the run's recorded evaluation of it.
    """
    curves = _empty_curves(sweeps)
    for run in runs:
        _sweep_run(_RunEvaluation.load(run), episodes, sweeps, curves)
    return curves


def _empty_curves(sweeps: Mapping[str, tuple[str, str, str, Sequence[int]]]) -> dict[str, Any]:
    """Each curve of ``sweeps`` with its points and no run played yet."""
    return {
        name: {"pair": f"{leader}+{follower}", "parameter": parameter,
               "points": [{"value": value, "runs": [], "pair": None} for value in values]}
        for name, (leader, follower, parameter, values) in sweeps.items()
    }


def _sweep_run(evaluation: _RunEvaluation, episodes: int | None,
               sweeps: Mapping[str, tuple[str, str, str, Sequence[int]]], curves: dict[str, Any]) -> None:
    """One run's points of every curve, appended to ``curves`` (see :func:`tradeoff_sweeps`)."""
    run, candidates = evaluation.path, evaluation.candidates
    comparable = bool(evaluation.recorded) and episodes in (None, evaluation.config.evaluation.episodes)
    for name, (leader_name, follower_name, _, values) in sweeps.items():
        try:
            leader, follower = candidates.leader(leader_name), candidates.follower(follower_name)
        except KeyError as error:
            raise ConfigError(f"{run}: the {name} curve varies {leader_name}+{follower_name}: {error}") from None
        for point, value in zip(curves[name]["points"], values, strict=True):
            pair = SWEEP_PAIRS[name](leader, follower, value)
            row = evaluation.play(pair, episodes)
            own = _own_pair(candidates, pair)
            if own is not None and comparable:
                _check_reproduces(run, own, row, evaluation.recorded)
            if own is not None and (comparable or not evaluation.recorded):
                point["pair"] = own
            point["runs"].append(row)


KEEPERS_SWEEPS = {"home_keepers": KEEPERS_SWEEP}
"""The keepers' curve alone (docs/results/moonshot_keepers.json, ``examples/moonshot/moonshot_keepers.py``)."""
KEEPERS_REFERENCES = ("goal_call+late_handoff", "none+eater")
"""The pairs of the same runs the keepers' curve is set against: the late call it starts from, the eaters alone."""


def play_pairs(runs: Sequence[Path], pairs: Sequence[str], episodes: int | None = None) -> dict[str, list[dict]]:
    """Candidate pairs (``leader+follower`` names) of each run played as its evaluate step plays them:
    ``{pair: [row per run]}``.

    Raises:
        ConfigError: If a run has no such candidate.
    """
    rows: dict[str, list[dict]] = {pair: [] for pair in pairs}
    for run in runs:
        _play_run(_RunEvaluation.load(run), pairs, episodes, rows)
    return rows


def _play_run(evaluation: _RunEvaluation, pairs: Sequence[str], episodes: int | None,
              rows: dict[str, list[dict]]) -> None:
    """One run's row of each named pair, appended to ``rows`` (see :func:`play_pairs`)."""
    for pair in pairs:
        leader_name, _, follower_name = pair.partition("+")
        try:
            chosen = evaluation.candidates.leader(leader_name), evaluation.candidates.follower(follower_name)
        except KeyError as error:
            raise ConfigError(f"{evaluation.path}: no candidate pair {pair}: {error}") from None
        rows[pair].append(evaluation.play(chosen, episodes))


def keepers_results(runs: Sequence[Path], episodes: int | None = None) -> dict[str, Any]:
    """The keepers' curve of pipeline runs beside the same runs' :data:`KEEPERS_REFERENCES`, with what the runs
    trained (each follower's seed and budget), for docs/results/moonshot_keepers.json."""
    evaluations = [_RunEvaluation.load(run) for run in runs]  # each run loaded once for curve and references
    curves = _empty_curves(KEEPERS_SWEEPS)
    references: dict[str, list[dict]] = {pair: [] for pair in KEEPERS_REFERENCES}
    for evaluation in evaluations:
        _sweep_run(evaluation, episodes, KEEPERS_SWEEPS, curves)
        _play_run(evaluation, KEEPERS_REFERENCES, episodes, references)
    first = evaluations[0].config
    return {
        "evaluation": {"map": first.game.map, "rules": first.game.rules,
                       "episodes": episodes or first.evaluation.episodes, "steps": first.evaluation.steps},
        "runs": [{"seed": e.config.seed, "followers": {f.label: {k: f.params.get(k) for k in ("episodes", "steps")}
                                                      for f in e.config.followers}} for e in evaluations],
        "curve": curves["home_keepers"],
        "references": references,
    }


GOAL_COLUMN = "≥ 9.5 crossed and more apples than the same seeds' baseline (paired 95% CI above 0)"
"""The column judging a row against the moonshot goal
(``comparisons.meets_goal_against_baseline``)."""


def keepers_table(keepers: dict[str, Any], baseline: Sequence[Mapping[str, Any]]) -> str:
    """The keepers' curve and its references (means over seeds ± 95% t-intervals), each row judged against both
    goals (``baseline``: the same-budget temperature baseline's rows per seed, paired with the row's seeds)."""
    lines = [f"| team | seeds | agents crossed | apples per agent | {GOAL_COLUMN} |", "|---|---:|---:|---:|---|"]

    def row(label: str, rows: list[dict[str, Any]]) -> str:
        crossed, apples = seed_summary(rows, "crossed_mean"), seed_summary(rows, "apples_per_agent_mean")
        both = meets_goal_against_baseline(rows, baseline)
        return (f"| {label} | {len(rows)} | {plus_minus(*crossed)} | {plus_minus(*apples)} | "
                f"{'yes' if both else 'no'} |")

    for point in keepers["curve"]["points"]:
        step = point["value"]
        what = ("everyone not yet across follows at the call" if step == KEEPERS_FIRST_CALL else
                "keepers never follow" if step >= keepers["evaluation"]["steps"] else f"keepers follow at step {step}")
        lines.append(row(f"keepers' curve, {step}: {what}", point["runs"]))
    for pair, rows in keepers["references"].items():
        lines.append(row(f"the same runs' `{pair}`", rows))
    return "\n".join(lines)


def keepers_verdicts(keepers: dict[str, Any]) -> dict[str, Any]:
    """What the page says of the keepers' curve, as numbers: the point eating most, and whether it crosses more
    and eats at least as much as the same runs' eaters alone."""
    best = max(keepers["curve"]["points"], key=lambda point: point_summary(point, "apples_per_agent_mean")[0])
    eaters = keepers["references"]["none+eater"]
    crossed, apples = point_summary(best, "crossed_mean")[0], point_summary(best, "apples_per_agent_mean")[0]
    eaters_crossed = seed_summary(eaters, "crossed_mean")[0]
    eaters_apples = seed_summary(eaters, "apples_per_agent_mean")[0]
    return {"most_apples_at": best["value"], "crossed": crossed, "apples": apples, "eaters_crossed": eaters_crossed,
            "eaters_apples": eaters_apples,
            "beats_eaters_on_both": crossed > eaters_crossed and apples >= eaters_apples}


def _own_pair(candidates: Any, pair: tuple[LeaderCandidate, FollowerCandidate]) -> str | None:
    """The name of the run's own candidate pair with exactly these leader and follower settings, if any."""
    leader, follower = pair
    for choice in candidates.pair_list():
        own_leader, own_follower = candidates.leader(choice.leader_id), candidates.follower(choice.follower_id)
        if (own_leader.id, own_leader.params, own_follower.id, own_follower.params) == (
                leader.id, leader.params, follower.id, follower.params):
            return f"{choice.leader_id}+{choice.follower_id}"
    return None


def _check_reproduces(run: Path, pair: str, row: dict[str, Any], recorded: dict[str, Any]) -> None:
    name = next(n for n in recorded if pair_of_row(n) == pair)
    differs = [k for k in _SUMMARY_KEYS if recorded[name][k] != row[k]]
    if differs:
        raise ConfigError(f"{run}: the curve's point {pair} does not reproduce the run's evaluation of it "
                          f"({', '.join(differs)} differ): was the run's code or checkpoint changed?")


def pair_of_row(row_name: str) -> str:
    """The (leader+follower) pair of a pipeline eval.json row: ``fixed: P`` or the chosen ``CTMA team (P)``."""
    if row_name.startswith("fixed: "):
        return row_name.removeprefix("fixed: ")
    if row_name.startswith("CTMA team (") and row_name.endswith(")"):
        return row_name.removeprefix("CTMA team (").removesuffix(")")
    return ""  # the temperature baseline


def curve_points(results: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """Every (curve name, point) of the trade-off curves (none in results made before they were added)."""
    return [(name, point) for name, curve in results.get("tradeoff_curves", {}).items() for point in curve["points"]]


def point_summary(point: dict[str, Any], key: str) -> tuple[float, float]:
    """A curve point's mean over seeds of ``key`` and its 95% t half-width."""
    return seed_summary(point["runs"], key)


CURVE_TITLES = {
    "late_call": "late call (`goal_call+late_handoff`), by the step of the call",
    "home_eaters": "split team under `goal_park`, by the agents (0..k-1) that eat at home with the eaters' networks",
}


def curve_label(name: str) -> str:
    """A curve's short name: its title up to the comma (``name`` for a curve without one)."""
    return CURVE_TITLES.get(name, name).split(",")[0]


def curve_table(results: dict[str, Any]) -> str:
    """The trade-off curves: each point's agents crossed and apples per agent over the seeds."""
    baseline = results["teams"]["baseline"]["runs"]
    lines = []
    for name, curve in results.get("tradeoff_curves", {}).items():
        lines += [f"**{CURVE_TITLES.get(name, name)}**", "",
                  f"| {curve['parameter']} | the pipeline's own pair | seeds | agents crossed | apples per agent | "
                  f"{GOAL_COLUMN} |",
                  "|---:|---|---:|---:|---:|---|"]
        for point in curve["points"]:
            crossed, apples = point_summary(point, "crossed_mean"), point_summary(point, "apples_per_agent_mean")
            both = meets_goal_against_baseline(point["runs"], baseline)
            lines.append(f"| {point['value']} | {point['pair'] or '-'} | {len(point['runs'])} | "
                         f"{plus_minus(*crossed)} | {plus_minus(*apples)} | {'yes' if both else 'no'} |")
        lines.append("")
    return "\n".join(lines)


__all__ = [
    "CALL_STEPS",
    "CURVE_TITLES",
    "GOAL_COLUMN",
    "HOME_EATERS",
    "KEEPERS_FIRST_CALL",
    "KEEPERS_RECALL_DWELL",
    "KEEPERS_REFERENCES",
    "KEEPERS_SWEEPS",
    "KEEPER_STEPS",
    "SWEEPS",
    "SWEEP_PAIRS",
    "curve_label",
    "curve_points",
    "curve_table",
    "home_eaters_pair",
    "home_keepers_pair",
    "keepers_results",
    "keepers_table",
    "keepers_verdicts",
    "late_call_pair",
    "pair_of_row",
    "play_pairs",
    "point_summary",
    "tradeoff_sweeps",
]
