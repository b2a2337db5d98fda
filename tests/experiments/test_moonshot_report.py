"""The moonshot page's tables and verdicts, rendered from a results dict alone (ctma.experiments.moonshot_report)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from ctma.eval.metrics import mean_ci
from ctma.experiments.moonshot_report import (
    SCORE_WEIGHTS,
    best_pair,
    findings,
    findings_text,
    held_out_table,
    pair_of_row,
    seed_summary,
    seed_table,
    team_table,
    tradeoff_plot,
)


def _run(seed: int, crossed: float, apples: float, **extra: object) -> dict:
    return {"seed": seed, "episodes": 30, "steps": 500, "crossed_mean": crossed, "crossed_ci": 0.1,
            "apples_per_agent_mean": apples, "apples_per_agent_ci": 0.5, **extra}


def _results(moon_crossed: tuple[float, ...], moon_apples: tuple[float, ...]) -> dict:
    fixed = {"park+harvester": {"crossed_mean": 9.0, "crossed_ci": 0.2, "apples_per_agent_mean": 30.0,
                                "apples_per_agent_ci": 1.0}}
    held = [{"variant": "south_east", "rich_pile": True, "chosen": "park+harvester", "chosen_score_mean": 15.0,
             "chosen_crossed_mean": 9.0, "chosen_apples_per_agent_mean": 24.0, "baseline_score_mean": 11.0,
             "baseline_crossed_mean": 2.0, "baseline_apples_per_agent_mean": 36.0},
            {"variant": "no_rich", "rich_pile": False, "chosen": "none+food-seeking", "chosen_score_mean": 2.0,
             "chosen_crossed_mean": 0.0, "chosen_apples_per_agent_mean": 8.0, "baseline_score_mean": 2.5,
             "baseline_crossed_mean": 0.0, "baseline_apples_per_agent_mean": 10.0}]
    return {
        "teams": {
            "moonshot": {"budget": "1500 episodes x 500 steps", "runs": [
                _run(s, c, a, choice=f"CTMA team (park+harvester) seed {s}", fixed_pairs=fixed)
                for s, (c, a) in enumerate(zip(moon_crossed, moon_apples, strict=True))]},
            "trajectory_followers": {"budget": "3000 episodes x 500 steps",
                                     "runs": [_run(s, c, a) for s, (c, a) in enumerate([(8.5, 13.8), (8.1, 11.5),
                                                                                       (9.0, 14.0)])]},
            "baseline": {"budget": "3000 episodes x 300 steps",
                         "runs": [_run(s, c, a) for s, (c, a) in enumerate([(4.2, 38.9), (3.6, 35.6), (2.5, 33.6)])]},
        },
        "ceiling": {"free": 46.0, "planners": {"relay": {"crossed_mean": 10.0, "apples_per_agent_mean": 46.0}}},
        "held_out": [{"seed": 0, "variants": held, "strategist": {"ratio": 0.97, "outcomes": []}}],
    }


def test_a_team_is_the_mean_over_seeds_with_a_t_interval_over_seeds() -> None:
    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    mean, half = seed_summary(results["teams"]["moonshot"]["runs"], "apples_per_agent_mean")
    assert (mean, half) == pytest.approx(mean_ci([37.0, 38.0, 39.0]))
    table = team_table(results)
    assert f"| 3 | 9.70 ± {mean_ci([9.6, 9.7, 9.8])[1]:.2f} | 38.00 ± {half:.2f} | 83% |" in table
    assert "| scripted planner `relay` (sees everything) | none | - | 10.00 | 46.00 | 100% |" in table
    assert "best pair by the strategist's score: `park+harvester` | 1500 episodes x 500 steps | 3 | 9.00" in table


def test_the_verdicts_follow_the_numbers() -> None:
    met = findings(_results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0)))
    assert met == {"crossed_goal_met": True, "apples_above_baseline": True,
                   "beats_trajectory_followers_on_both": True, "held_out_beats_baseline_where_rich": True,
                   "held_out_ratio_min": 0.97}
    short = _results((9.0, 9.2, 9.4), (20.0, 21.0, 22.0))
    verdict = findings(short)
    assert not verdict["crossed_goal_met"] and not verdict["apples_above_baseline"]
    assert verdict["beats_trajectory_followers_on_both"]  # 9.2 > 8.53 and 21 > 13.1
    text = findings_text(short)
    assert "(goal ≥ 9.5: not met)" in text and "(fewer)" in text and "better on both." in text
    assert "scores above the baseline in 1 of 1 (variant, seed) cells" in text and "97.0%" in text
    worse = copy.deepcopy(short)
    worse["held_out"][0]["variants"][0]["chosen_score_mean"] = 10.0  # below the baseline's 11
    assert not findings(worse)["held_out_beats_baseline_where_rich"]
    assert "in 0 of 1 (variant, seed) cells" in findings_text(worse)


def test_seed_and_held_out_tables_list_every_row() -> None:
    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    seeds = seed_table(results)
    assert seeds.count("CTMA team (park+harvester) seed") == 3
    assert "| park+harvester | 9.00 ± 0.00 | 30.00 ± 0.00 |" in seeds
    held = held_out_table(results)
    assert "| 0 | south_east | yes | park+harvester | 15.00 | 11.00 | 9.00 / 2.00 | 24.00 / 36.00 |" in held
    assert "| 0 | no_rich | no |" in held and "97.0%" in held


def test_the_tradeoff_plot_is_written(tmp_path: Path) -> None:
    from PIL import Image

    path = tradeoff_plot(_results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0)), tmp_path / "plot.png")
    with Image.open(path) as image:
        assert image.size[0] > 400 and image.size[1] > 300


def test_every_pair_of_a_pipeline_evaluation_is_found_the_chosen_one_too() -> None:
    names = ["temperature baseline", "CTMA team (park+harvester)", "fixed: none+food-seeking"]
    assert [pair_of_row(n) for n in names] == ["", "park+harvester", "none+food-seeking"]


def test_the_best_pair_is_the_highest_strategist_score_and_the_weights_are_the_config_s() -> None:
    import yaml

    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    for run in results["teams"]["moonshot"]["runs"]:
        run["fixed_pairs"]["none+food-seeking"] = {"crossed_mean": 4.0, "apples_per_agent_mean": 24.0}
        run["fixed_pairs"]["T8+harvester"] = {"crossed_mean": 9.8, "apples_per_agent_mean": 14.0}
    # 9 + 0.25 * 30 = 16.5 beats 9.8 + 3.5 = 13.3 and 4 + 6 = 10.
    assert best_pair(results)[0] == "park+harvester" and len(best_pair(results)[1]) == 3
    config = yaml.safe_load((Path(__file__).resolve().parents[2] / "examples" / "moonshot.yaml").read_text())
    score = config["strategist"]["train"]["evaluation"]["score"]
    assert {k: score[k] for k in SCORE_WEIGHTS} == SCORE_WEIGHTS and score["speed"] == 0.0
