"""The score a strategist optimises, stated once (ctma.roles.strategist.objective): a lexicographic order that a
weighted sum gets wrong, its one-line refusals, the master policy fitted to it, and the held-out draws that never
hold the actual game's map."""

from __future__ import annotations

import numpy as np
import pytest

from ctma.config import ConfigError
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.strategist import MasterPolicyStrategist, MasterPolicyTrainConfig, PayoffTable
from ctma.games.crossing.strategist.payoffs import EvaluationSettings
from ctma.games.crossing.strategist.training import (
    HeldOutDraw,
    check_held_out,
    draw_held_out,
    held_out_variants,
    report_choices,
)
from ctma.games.crossing.variants import variant_family
from ctma.roles.strategist import FEATURE_NAMES, CandidateSetConfig, FollowerCandidate, LeaderCandidate
from ctma.roles.strategist.objective import lexicographic, objective_of
from ctma.roles.strategist.simulate import SimulationSettings, SimulationTable
from ctma.roles.trainable import StrategistLesson, train_settings

MOONSHOT = {"lexicographic": [{"metric": "crossed", "at_least": 9.5}, {"metric": "apples_per_agent"}]}
"""The moonshot's objective: 9.5 crossed is enough, then most apples."""

# Three pairs: A crosses a little more than 9.5 with few apples, B just 9.5 with more, C few with the most.
MEANS = {"crossed": [9.6, 9.5, 5.0], "apples_per_agent": [20.0, 30.0, 60.0]}


def test_a_lexicographic_objective_orders_pairs_a_weighted_sum_gets_wrong() -> None:
    ordered = objective_of(MOONSHOT)
    weighted = objective_of({"crossed": 1.0, "apples_per_agent": 0.25, "speed": 0.0})
    # Capped at 9.5, A and B tie on crossing and B's apples decide; C never reaches the cap.
    assert ordered.ranking(MEANS) == [1, 0, 2]
    # The weighted sum prefers C's apples to both teams that cross: 5 + 15 > 9.5 + 7.5 > 9.6 + 5.
    assert weighted.ranking(MEANS) == [2, 1, 0]
    assert weighted.scalar(MEANS).tolist() == pytest.approx([14.6, 17.0, 20.0])
    # Without the cap A's 0.1 more crossed wins, whatever the apples.
    assert lexicographic("crossed", "food").ranking(MEANS) == [0, 1, 2]
    assert ordered.describe() == "crossed (enough at 9.5), then apples per agent (lexicographic)"


def test_rank_scores_and_comparisons_follow_the_lexicographic_order() -> None:
    ordered = objective_of(MOONSHOT)
    assert ordered.rank_scores(MEANS).tolist() == [0.5, 1.0, 0.0]
    a, b = {"crossed": 9.6, "apples_per_agent": 20.0}, {"crossed": 9.5, "apples_per_agent": 30.0}
    assert ordered.compare(b, a) == 1 and ordered.compare(a, b) == -1 and ordered.compare(a, a) == 0
    assert ordered.deciding(b, a) == "apples_per_agent"
    assert lexicographic("crossed", "food").deciding(a, b) == "crossed"


@pytest.mark.parametrize(
    ("score", "message"),
    [
        (
            {"lexicographic": [{"metric": "crosed"}]},
            "unknown metric 'crosed'; allowed: crossed, apples_per_agent, speed",
        ),
        ({"crossed": 1.0, "apples": 0.25}, "unknown metric 'apples'; allowed: crossed, apples_per_agent, speed"),
        ({"lexicographic": [{"metric": "crossed"}, {"metric": "success"}]}, "names a metric twice"),
    ],
)
def test_a_score_naming_what_the_game_lacks_is_refused_in_one_line(score: dict, message: str) -> None:
    with pytest.raises(ConfigError) as error:
        train_settings(MasterPolicyStrategist, {"evaluation": {"score": score}}, "strategist.train")
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_the_game_free_objective_names_the_games_own_metric() -> None:
    caught = objective_of({"lexicographic": [{"metric": "caught"}, {"metric": "food"}]}, success="caught")
    assert caught.metrics() == ["caught", "apples_per_agent"]
    with pytest.raises(ConfigError, match=r"unknown metric 'crossed'; allowed: caught, apples_per_agent, speed"):
        objective_of({"lexicographic": [{"metric": "crossed"}]}, success="caught")
    with pytest.raises(Exception, match="either `objective`"):
        SimulationSettings(objective=["success"], score=MOONSHOT)


def test_the_simulate_table_ranks_by_the_shared_score() -> None:
    table = SimulationTable(
        sims=["leader"],
        pairs=["a+f", "b+f", "c+f"],
        success=[MEANS["crossed"]],
        food=[MEANS["apples_per_agent"]],
        speed=[[0.0, 0.0, 0.0]],
        success_label="agents crossed",
        success_name="crossed",
        episodes=1,
        steps=[10],
        seed=0,
    )
    settings = SimulationSettings(score=MOONSHOT)
    assert table.pairs[table.best(settings.ranked_by(table.success_name))] == "b+f"
    assert table.pairs[table.best(["success", "food"])] == "a+f"  # the criteria form: no cap


def _table(crossed: list[list[float]], apples: list[list[float]]) -> PayoffTable:
    features = [[float(v)] * len(FEATURE_NAMES) for v in range(len(crossed))]
    weighted = [[c + 0.25 * a for c, a in zip(cs, as_, strict=True)] for cs, as_ in zip(crossed, apples, strict=True)]
    return PayoffTable(
        variants=[f"v{v}" for v in range(len(crossed))],
        pairs=["none+f", "t8+f", "none+g"],
        scores=weighted,
        crossed=crossed,
        apples_per_agent=apples,
        features=features,
    )


def _strategist() -> MasterPolicyStrategist:
    candidates = CandidateSetConfig(
        leaders=[LeaderCandidate(name="none", id="none"), LeaderCandidate(name="t8", id="paper-T8")],
        followers=[FollowerCandidate(name="f", id="zone-seeking"), FollowerCandidate(name="g", id="food-seeking")],
        pairs=[("none", "f"), ("t8", "f"), ("none", "g")],
    )
    return MasterPolicyStrategist(candidates=candidates)


def test_the_master_policy_fits_the_lexicographic_order_not_a_weighted_one() -> None:
    # On both variants pair 1 is the lexicographic best (capped crossing, then apples); the weighted sum would
    # pick pair 2's apples on variant 0 and pair 0's crossing on variant 1.
    table = _table([[9.8, 9.5, 4.0], [9.9, 9.6, 9.0]], [[10.0, 20.0, 70.0], [4.0, 5.0, 2.0]])
    ordered = objective_of(MOONSHOT)
    assert table.best_pairs(ordered).tolist() == [1, 1]
    assert table.score_array().argmax(axis=1).tolist() == [2, 0]
    strategist = _strategist()
    fit = strategist.fit(table, objective=ordered)
    assert strategist.policy is not None
    assert strategist.policy.choose(table.feature_array()).tolist() == [1, 1]
    assert fit["accuracy"] == 1.0
    # Its report's best per variant is the objective's too, and its share is of the capped crossing.
    report = report_choices(np.asarray([0, 1]), table, table, fit, objective=ordered)
    assert [o.best for o in report.outcomes] == ["t8+f", "t8+f"]
    assert report.test_accuracy == 0.5
    assert report.ratio == pytest.approx(1.0)  # both choices cross at least 9.5: the cap counts them equal


def _lesson(game: CrossingConfig) -> StrategistLesson:
    return StrategistLesson(leaders=[], followers=[], seed=1, root_seed=0, game=game)


def test_a_held_out_draw_never_holds_the_actual_games_map() -> None:
    draw = HeldOutDraw(draw=3, seed=4127)
    plain = variant_family(3, seed=4127)
    # Ban the first draw's map (as if it were the actual game's): the next draw takes its place.
    drawn = draw_held_out(draw, [plain[0].map_text])
    assert [v.map_text for v in drawn] == [v.map_text for v in variant_family(4, seed=4127)[1:]]
    # On the paper's map, no held-out variant is food_d37, nor a training variant's map.
    game = CrossingConfig(map="food_d37")
    settings = MasterPolicyTrainConfig(variants=6, held_out={"draw": 4, "seed": 4127})
    held_out = held_out_variants(_lesson(game), settings)
    training = {v.map_text for v in variant_family(6, seed=0)}
    assert len(held_out) == 4
    assert all(v.map_text != game.grid.to_text() and v.map_text not in training for v in held_out)


def test_a_held_out_draw_from_the_training_variants_seed_is_refused() -> None:
    settings = MasterPolicyTrainConfig(variants=6, held_out={"draw": 4, "seed": 0})
    with pytest.raises(ConfigError, match=r"^held_out.seed 0 is the seed the training variants are drawn from"):
        check_held_out(_lesson(CrossingConfig(map="food_d37")), settings)
    with pytest.raises(Exception, match="draw"):
        MasterPolicyTrainConfig(held_out={"draw": 0, "seed": 3})


def test_the_crossing_evaluation_settings_keep_the_weighted_default() -> None:
    # A config that states no score keeps today's weighted score (and its dump), so published runs stay current.
    assert EvaluationSettings().model_dump()["score"] == {"crossed": 1.0, "apples_per_agent": 0.05, "speed": 1.0}
    assert not EvaluationSettings().objective().lexicographic
    assert EvaluationSettings(score=MOONSHOT).objective().lexicographic


def test_a_rehearsal_that_states_no_score_ranks_by_the_evaluations() -> None:
    from ctma.games.crossing.strategist import RehearsalTrainConfig

    settings = RehearsalTrainConfig(evaluation={"score": MOONSHOT}, rehearsal={"episodes": 8})
    assert settings.scored_by().ranking(MEANS) == [1, 0, 2]  # the moonshot's order, not a weighted sum's
    own = RehearsalTrainConfig(
        evaluation={"score": MOONSHOT}, rehearsal={"score": {"crossed": 1.0, "apples_per_agent": 0.0, "speed": 0.0}}
    )
    assert own.scored_by().ranking(MEANS) == [0, 1, 2]
