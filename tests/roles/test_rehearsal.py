"""The rehearsal strategist (``ctma.games.crossing.strategist.rehearsal``): every candidate pair played in a sim of the
perceived map, the best one chosen; its fallback, its held-out report and its place in a pipeline."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ctma.games.crossing.strategist import EvaluationSettings, RehearsalStrategist, perceived_variant, rehearse
from ctma.games.crossing.variants import VariantSpec, make_variant
from ctma.roles import make_role
from ctma.roles.strategist import CandidateSetConfig, pair_name, perceive
from ctma.roles.world import Problem, perceived_map
from ctma.seeding import derive_seed


def tiny_variant(place: str, seed: int):  # type: ignore[no-untyped-def]
    return make_variant(
        VariantSpec(
            kind="rich_pile",
            parameters={
                "place": place, "radius": 1, "small_pile": (10, 6), "small_size": (3, 1), "width": 30, "height": 12,
            },
            seed=seed,
        )
    )


CANDIDATES = CandidateSetConfig(
    leaders=[{"name": "straight", "id": "goal-straight", "params": {"step_cells": 6, "dwell": 20}},
             {"name": "none", "id": "none"}],
    followers=[{"name": "zone", "id": "zone-seeking"}, {"name": "food", "id": "food-seeking"}],
    pairs=[("straight", "zone"), ("none", "food"), ("none", "zone")],
)
REHEARSAL = {"episodes": 2, "steps": 80, "game": {"num_agents": 4}}


def strategist() -> RehearsalStrategist:
    made = make_role(
        "strategist", "rehearsal", {"candidates": CANDIDATES.model_dump(), "rehearsal": REHEARSAL, "rehearsal_seed": 3}
    )
    assert isinstance(made, RehearsalStrategist)
    return made


def test_the_perceived_variant_is_the_perceived_map_with_the_goal_zone_as_its_rich_region() -> None:
    variant = make_variant("food_d37")
    problem = perceive(variant)
    assert problem.map_text == variant.map_text
    game = perceived_variant(problem)
    assert game.map_text == variant.map_text and game.rich_region == problem.goal_zone == ((54, 4), (5, 5))
    # With no pile richer than the one by the spawn the trip is worth nothing: nobody can cross.
    no_rich = perceive(make_variant("no_rich"))
    assert no_rich.features["food_gain"] == 0 and perceived_variant(no_rich).rich_region is None
    with pytest.raises(ValueError, match="carries no perceived map"):
        perceived_variant(problem.model_copy(update={"map_text": ""}))


def test_a_world_models_perception_carries_what_the_scout_saw() -> None:
    from ctma.testing.roles import food_d37_world

    world = food_d37_world()
    assert perceive(world).map_text == perceived_map(world)


def test_it_chooses_the_best_pair_of_its_rehearsal_in_the_perceived_map() -> None:
    chooser = strategist()
    for variant in (tiny_variant("east", 1), tiny_variant("near_spawn", 2)):
        problem = perceive(variant)
        by_hand = rehearse(
            problem, CANDIDATES, EvaluationSettings(**REHEARSAL), derive_seed(3, "rehearsal", variant.name)
        )
        scores = by_hand.score_array()[0]
        assert len(set(scores.round(9))) > 1  # the pairs score differently: the choice is a real one
        choice = chooser.choose(problem)
        assert pair_name(choice) == by_hand.pairs[int(np.argmax(scores))]
        assert chooser.choose(problem) == choice  # seeded: the same rehearsal, the same choice


def test_without_a_perceived_map_it_falls_back_on_its_master_policy() -> None:
    chooser = strategist()
    assert chooser.policy is None
    assert chooser.choose(Problem(goal=(20, 3), goal_zone=((20, 3), (5, 5)))) == chooser.pairs()[0]


def test_a_pipeline_rehearsal_strategist_reports_both_choosers_and_its_team_is_its_rehearsals_best(
    tmp_path: Path,
) -> None:
    from test_pipeline import tiny_config

    from ctma.games.crossing.strategist.training import StrategistReport
    from ctma.pipeline import Pipeline, RunLayout
    from ctma.pipeline.steps import load_strategist, load_world

    config = tiny_config(
        "strategist.id=rehearsal",
        "strategist.train.rehearsal={episodes: 1, steps: 50}",
        "evaluation.gif=false",
    )
    path = tmp_path / "pipeline"
    results = Pipeline(config, path).run()
    step = path / "steps" / "4_strategist"
    report = StrategistReport.model_validate_json((step / "report.json").read_text())
    assert report.chooser == "rehearsal" and report.master_policy_ratio is not None
    assert "chooses by rehearsal; its master policy alone reaches" in (step / "strategist.md").read_text()
    assert results["strategist"].held_out_ratio == pytest.approx(report.ratio)
    stored = json.loads((step / "strategist.json").read_text())
    assert stored["id"] == "rehearsal" and stored["config"]["rehearsal"]["steps"] == 50
    # The held-out choice is the rehearsal's best on the held-out variant's map.
    rebuilt = load_strategist(RunLayout(path))
    assert isinstance(rebuilt, RehearsalStrategist)
    assert [outcome.variant for outcome in report.outcomes] == ["north_east"]  # the tiny config's held-out one
    problem = perceive(make_variant("north_east"))
    table = rebuilt.rehearsal(problem)
    assert report.outcomes[0].chosen == table.pairs[int(np.argmax(table.score_array()[0]))]
    choice = results["strategist"].choice
    picked = rebuilt.choose(rebuilt.perceive(load_world(RunLayout(path))))
    assert (choice.leader, choice.follower) == (picked.leader_id, picked.follower_id)
