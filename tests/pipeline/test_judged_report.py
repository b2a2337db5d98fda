"""The pipeline report judges the CTMA team and the learned leaders on the score the strategist optimises, its
sentences generated from the evaluation rows (ctma.report.judged_section), and words its headings from the game's
declared success metric."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ctma.eval.protocol import SuccessInfo
from ctma.pipeline.config import PipelineConfig
from ctma.pipeline.results import LeaderScoreRow, LeadersResult
from ctma.report import PipelineReport, first_words, judged_section, success_gerund
from ctma.roles.strategist.objective import lexicographic, objective_of
from ctma.roles.trainable import LeaderTraining

CROSSED = SuccessInfo(name="crossed", label="agents crossed", latch=True)


def _row(crossed: float, crossed_ci: float, apples: float, apples_ci: float) -> dict[str, float | int]:
    return {
        "crossed_mean": crossed,
        "crossed_ci": crossed_ci,
        "apples_per_agent_mean": apples,
        "apples_per_agent_ci": apples_ci,
        "first_crossing_mean": 100.0,
        "majority_crossing_mean": 300.0,
        "episodes": 30,
        "steps": 500,
    }


def _leaders(learned: str, hand_set: list[str], sim_rows: dict[str, dict] | None = None) -> LeadersResult:
    """Step 3's rows: every leader 5.0 ± 1.0 crossed and 10.0 ± 1.0 apples in the sim, unless ``sim_rows`` says."""

    def scored(training: LeaderTraining | None, name: str) -> LeaderScoreRow:
        return LeaderScoreRow(
            **(sim_rows or {}).get(name, _row(5.0, 1.0, 10.0, 1.0)) | {"episodes": 4},
            score_mean=5.0,
            score_ci=1.0,
            episodes_with_crossing=4,
            with_zone_mean=0.5,
            training=training,
        )

    training = LeaderTraining(method="CEM", initial_score=1.0, final_score=2.0, generations=3)
    rows = {name: scored(None, name) for name in hand_set} | {learned: scored(training, learned)}
    return LeadersResult(sim="leader", follower="zone_follower", leaders=rows)


def _report(rows: dict, team: str, objective, sim_rows: dict[str, dict] | None = None) -> PipelineReport:  # noqa: ANN001
    return PipelineReport(
        config=PipelineConfig(),
        rows=rows,
        team=team,
        scout=None,  # type: ignore[arg-type]  # the judgement reads the rows and the leaders only
        leaders=_leaders("learned", ["none", "T8"], sim_rows),
        strategist=None,  # type: ignore[arg-type]
        objective=objective,
    )


@pytest.fixture
def results_file(tmp_path: Path) -> Path:
    """A crafted eval.json: the strategist's pick crosses fewest, the learned leader trails T8."""
    rows = {
        "temperature baseline": _row(5.27, 0.28, 26.97, 0.78),
        "fixed: none+zone_follower": _row(4.40, 0.48, 13.42, 1.40),
        "fixed: T8+zone_follower": _row(6.10, 0.28, 12.63, 0.62),
        "fixed: learned+zone_follower": _row(5.03, 0.41, 15.79, 1.34),
        "CTMA team (none+food-seeking)": _row(4.03, 0.51, 24.34, 1.59),
    }
    path = tmp_path / "eval.json"
    path.write_text(json.dumps(rows))
    return path


def test_the_report_says_which_pair_beat_the_team_by_how_much_and_against_the_ci(results_file: Path) -> None:
    rows = json.loads(results_file.read_text())
    text = "\n".join(
        judged_section(_report(rows, "CTMA team (none+food-seeking)", lexicographic("crossed", "food")), CROSSED)
    )
    assert "The score the strategist optimises: agents crossed, then apples per agent (lexicographic)." in text
    # T8 beats the team by 2.07 crossed; sqrt(0.28^2 + 0.51^2) = 0.58 is the CI of the difference.
    assert (
        "The CTMA team is not the best on it: `fixed: T8+zone_follower` beats it on agents crossed: 6.10 against "
        "4.03 (+2.07, outside the episodes' 95% CI of the difference (±0.58)) (2 other fixed pairs beat it too)."
    ) in text
    assert (
        "The learned leader `learned` (with `zone_follower`) is not as good as the best hand-set leader with the "
        "same followers: `fixed: T8+zone_follower` beats it on agents crossed: 6.10 against 5.03 (+1.07, outside "
        "the episodes' 95% CI of the difference (±0.50))."
    ) in text


def test_a_difference_inside_the_ci_is_said_so_and_a_best_team_is_said_best(results_file: Path) -> None:
    rows = json.loads(results_file.read_text())
    rows["fixed: learned+zone_follower"] = _row(6.00, 0.41, 15.79, 1.34)
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", lexicographic("crossed")), CROSSED))
    assert "6.10 against 6.00 (+0.10, inside the episodes' 95% CI of the difference (±0.50))" in text
    # Judged by apples alone, the food seekers' 24.34 beat every fixed pair, and the learned leader beats T8.
    apples = objective_of({"lexicographic": [{"metric": "food"}]})
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", apples), CROSSED))
    assert "The CTMA team is at least as good as every fixed pair of this report on it." in text
    assert "The learned leader `learned` (with `zone_follower`) is at least as good as the best hand-set leader" in text


def test_a_weighted_score_is_judged_on_its_sums(results_file: Path) -> None:
    rows = json.loads(results_file.read_text())
    weighted = objective_of({"crossed": 1.0, "apples_per_agent": 0.25, "speed": 0.0})
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", weighted), CROSSED))
    # 4.03 + 0.25 * 24.34 = 10.115 beats T8's 6.10 + 0.25 * 12.63 = 9.26, and every other fixed pair.
    assert "The CTMA team is at least as good as every fixed pair of this report on it." in text
    assert "`fixed: T8+zone_follower` scores 9.26 against 8.98 (+0.28)" in text  # T8 against learned's 5.03 + 3.95


def test_headings_are_worded_from_the_games_declared_label() -> None:
    assert success_gerund(CROSSED) == "crossing" and first_words(CROSSED) == "crossing"
    caught = SuccessInfo(name="caught", label="evaders caught", latch=False)
    assert success_gerund(caught) is None and first_words(caught) == "`caught`"
    assert first_words(SuccessInfo(name="scored", label="goals scored", latch=False)) == "scoring"


def test_a_trailing_learned_leader_is_explained_from_the_leader_sim_it_learned_in(results_file: Path) -> None:
    rows = json.loads(results_file.read_text())
    crossed_first = lexicographic("crossed", "food")
    # In its own sim it trails T8 too (4.50 against 4.75; sqrt(1.52^2 + 1.59^2) = 2.20 is the CI of the difference).
    trailing = {"T8": _row(4.75, 1.52, 10.12, 1.95), "learned": _row(4.50, 1.59, 14.12, 4.57)}
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", crossed_first, trailing), CROSSED))
    assert (
        "Why: in the leader sim it learned in (`leader`, followers frozen, 4 episodes a leader) it trails `T8` too — "
        "`T8` beats it on agents crossed: 4.75 against 4.50 (+0.25, inside the episodes' 95% CI of the difference "
        "(±2.20)) — so its training (CEM, 3 generations) found no schedule there better than the hand-set one."
    ) in text
    # Ahead in the sim, behind on the actual game: the sim ranks them otherwise.
    ahead = {"T8": _row(4.50, 1.0, 10.0, 1.0), "learned": _row(5.50, 1.0, 10.0, 1.0)}
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", crossed_first, ahead), CROSSED))
    assert "it is ahead of `T8` — `learned` beats it on agents crossed: 5.50 against 4.50" in text
    assert "the sim does not rank the two as the actual game does" in text
    # Level in the sim (the default rows: equal means): a tie, said so.
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", crossed_first), CROSSED))
    assert "it ties `T8`: the sim does not rank the two" in text


def test_a_learned_leader_at_least_as_good_gets_no_explanation(results_file: Path) -> None:
    rows = json.loads(results_file.read_text())
    rows["fixed: learned+zone_follower"] = _row(6.50, 0.41, 15.79, 1.34)
    text = "\n".join(judged_section(_report(rows, "CTMA team (none+food-seeking)", lexicographic("crossed")), CROSSED))
    assert "is at least as good as the best hand-set leader" in text and "Why:" not in text
