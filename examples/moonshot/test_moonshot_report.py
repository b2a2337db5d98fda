"""The moonshot page's tables and verdicts, rendered from a results dict alone (moonshot_report.py)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import tradeoff_curves
from moonshot_report import (
    SCORE_WEIGHTS,
    best_pair,
    findings,
    findings_text,
    held_out_losses,
    held_out_table,
    pair_of_row,
    seed_summary,
    seed_table,
    team_table,
    tradeoff_plot,
)
from tradeoff_curves import curve_table, home_eaters_pair, home_keepers_pair, late_call_pair

from ctma.config import ConfigError
from ctma.eval.metrics import mean_ci

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def _run(seed: int, crossed: float, apples: float, **extra: object) -> dict:
    return {"seed": seed, "episodes": 30, "steps": 500, "crossed_mean": crossed, "crossed_ci": 0.1,
            "apples_per_agent_mean": apples, "apples_per_agent_ci": 0.5, **extra}


def _results(moon_crossed: tuple[float, ...], moon_apples: tuple[float, ...]) -> dict:
    fixed = {"park+harvester": {"crossed_mean": 9.0, "crossed_ci": 0.2, "apples_per_agent_mean": 30.0,
                                "apples_per_agent_ci": 1.0}}
    held = [{"variant": "south_east", "rich_pile": True, "chosen": "park+harvester", "chosen_score_mean": 15.0,
             "chosen_crossed_mean": 9.0, "chosen_apples_per_agent_mean": 24.0, "baseline_score_mean": 11.0,
             "baseline_crossed_mean": 2.0, "baseline_apples_per_agent_mean": 36.0,
             "best": "park+harvester", "best_score_mean": 15.0,
             "scores": {"park+harvester": 15.0, "none+food-seeking": 9.0}},
            {"variant": "no_rich", "rich_pile": False, "chosen": "none+food-seeking", "chosen_score_mean": 2.0,
             "chosen_crossed_mean": 0.0, "chosen_apples_per_agent_mean": 8.0, "baseline_score_mean": 2.5,
             "baseline_crossed_mean": 0.0, "baseline_apples_per_agent_mean": 10.0,
             "best": "none+food-seeking", "best_score_mean": 2.0,
             "scores": {"park+harvester": 1.5, "none+food-seeking": 2.0}}]
    curve = {"pair": "goal_call+late_handoff", "parameter": "step of the call", "points": [
        {"value": 100, "pair": None, "runs": [_run(s, c, 30.0) for s, c in enumerate((9.4, 9.6, 9.8))]},
        {"value": 300, "pair": "goal_call+late_handoff",
         "runs": [_run(s, 8.0, a) for s, a in enumerate((33.0, 34.0, 35.0))]}]}
    results = {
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
        "tradeoff_curves": {"late_call": curve},
    }
    env_steps = {"moonshot": 1_588_000, "baseline": 900_000, "trajectory_followers": 1_500_000}
    results["per_seed"] = [
        {"team": team, "seed": run["seed"], "crossed_mean": run["crossed_mean"],
         "apples_per_agent_mean": run["apples_per_agent_mean"], "env_steps": steps}
        for team, steps in env_steps.items() for run in results["teams"][team]["runs"]]
    return results


def _cloned(moonshot_apples: float = 37.0, cloned_apples: float = 33.0) -> dict:
    """A shipped-pair comparison: two evaluation seeds of 3 episodes, the same episodes for every team."""

    def runs(crossed: float, apples: float) -> list[dict]:
        return [{"seed": seed, "crossed": [crossed + d for d in (-0.1, 0.0, 0.1)],
                 "apples_per_agent": [apples + d + level for d in (-1.0, 0.0, 1.0)]}
                for seed, level in ((0, 0.0), (777, 2.0))]

    return {"evaluation": {"map": "food_d37", "rules": "paper", "episodes": 3, "steps": 500, "seeds": [0, 777]},
            "cloned_baseline": {"member_scores": [1.0] * 10, "best_member": 3, "trials": 8, "trial_steps": 300},
            "teams": {"moonshot": {"runs": runs(9.6, moonshot_apples)}, "baseline": {"runs": runs(4.0, 39.0)},
                      "cloned_baseline": {"runs": runs(9.9, cloned_apples)}}}


def test_a_team_is_the_mean_over_seeds_with_a_bootstrap_interval_over_seeds() -> None:
    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    mean, half = seed_summary(results["teams"]["moonshot"]["runs"], "apples_per_agent_mean")
    assert (mean, half) == pytest.approx(mean_ci([37.0, 38.0, 39.0]))
    table = team_table(results)
    # With 3 seeds the 95% bootstrap interval of the mean runs from the lowest seed to the highest.
    assert "| 1,588,000 | 3 | 9.70 [9.60, 9.80] | 38.00 [37.00, 39.00] | 83% |" in table
    assert "| temperature baseline (T0 = 1.0, 300 steps) | 3000 episodes x 300 steps | 900,000 | 3 |" in table
    assert "| scripted planner `relay` (sees everything) | none | - | - | 10.00 | 46.00 | 100% |" in table
    assert ("best pair by the strategist's score: `park+harvester` | 1500 episodes x 500 steps | 1,588,000 | 3 | "
            "9.00") in table


def test_the_verdicts_follow_the_paired_intervals() -> None:
    # Apples -1.9, +2.4, +5.4 against the same seeds' baseline: a higher mean, the difference not resolved.
    mixed = findings(_results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0)))
    assert mixed == {"crossed_goal_met": True, "crossed_against_baseline": "more",
                     "apples_against_baseline": "not resolved", "crossed_against_trajectory_followers": "more",
                     "apples_against_trajectory_followers": "more", "held_out_beats_baseline_where_rich": True,
                     "held_out_ratio_min": 0.97, "curve_points_meeting_both_goals": []}
    assert findings(_results((9.6, 9.7, 9.8), (40.0, 38.0, 39.0)))["apples_against_baseline"] == "more"
    short = _results((9.0, 9.2, 9.4), (20.0, 21.0, 22.0))
    verdict = findings(short)
    assert not verdict["crossed_goal_met"] and verdict["apples_against_baseline"] == "fewer"
    # 9.0 / 9.2 / 9.4 against T8's 8.5 / 8.1 / 9.0: every seed crosses more.
    assert verdict["crossed_against_trajectory_followers"] == "more"
    text = findings_text(short, _cloned())
    assert "of 10 agents (mean [95% bootstrap CI over seeds]; goal ≥ 9.5: not met)" in text
    assert "apples per agent against the same-budget baseline's 36.03 [33.60, 38.90]: paired over seeds " in text
    assert "P(improvement) 0.00: fewer." in text and "it crosses more than the baseline (+5.77 [" in text
    assert "scores above the baseline in 1 of 1 (variant, seed) cells" in text and "97.0%" in text
    worse = copy.deepcopy(short)
    worse["held_out"][0]["variants"][0]["chosen_score_mean"] = 10.0  # below the baseline's 11
    assert not findings(worse)["held_out_beats_baseline_where_rich"]
    assert "in 0 of 1 (variant, seed) cells" in findings_text(worse, _cloned())


def test_the_goal_is_met_only_with_more_apples_than_every_baseline() -> None:
    results = _results((9.6, 9.7, 9.8), (40.0, 41.0, 42.0))  # more than the plain baseline in every seed
    text = findings_text(results, _cloned())
    assert ("* **The goal** (≥ 9.5 crossed and more apples per agent than every baseline, the paired 95% CI above "
            "zero): not met. Apples against each baseline: temperature baseline (T0 = 1.0, 300 steps): more; "
            "cloned baseline: not measured over training seeds; compute-matched baseline: not yet measured.") in text
    # The shipped pair: 37 against the shipped baseline's 39 and the cloned baseline's 33 in every episode; then
    # against a cloned baseline of 39 too.
    assert ("`pretrained:moonshot` eats fewer apples per agent than `pretrained:baseline` (-2.00 [-2.00, -2.00]) "
            "and more apples per agent than the cloned baseline (+4.00 [+4.00, +4.00])") in text
    assert "and fewer apples per agent than the cloned baseline (-2.00" in findings_text(results, _cloned(37.0, 39.0))


def test_a_held_out_variant_is_higher_only_where_its_seeds_pair_above_zero() -> None:
    from moonshot_report import held_out_paired, held_out_paired_text

    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    assert held_out_paired(results) == {"south_east": "not resolved"}  # one seed: no interval
    entry = results["held_out"][0]
    results["held_out"] = [copy.deepcopy(entry) for _ in range(3)]
    for seed, (chosen, base) in enumerate([(15.0, 11.0), (14.0, 12.0), (16.0, 11.5)]):
        results["held_out"][seed]["seed"] = seed
        results["held_out"][seed]["variants"][0].update(chosen_score_mean=chosen, baseline_score_mean=base)
    assert held_out_paired(results) == {"south_east": "higher"}
    assert held_out_paired_text(results) == ("paired over the 3 seeds, its score is higher (the interval above "
                                             "zero) on 1 of 1 such variants (south_east)")
    results["held_out"][1]["variants"][0]["chosen_score_mean"] = 11.0  # below the baseline's 12 in seed 1
    assert held_out_paired(results) == {"south_east": "not resolved"}


def test_seed_and_held_out_tables_list_every_row() -> None:
    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    seeds = seed_table(results)
    assert seeds.count("CTMA team (park+harvester) seed") == 3
    assert "| park+harvester | 9.00 ± 0.00 | 30.00 ± 0.00 |" in seeds
    held = held_out_table(results)
    assert ("| 0 | south_east | yes | park+harvester | 15.00 | 11.00 | 9.00 / 2.00 | 24.00 / 36.00 | "
            "park+harvester (15.00) |") in held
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
    config = yaml.safe_load((HERE / "moonshot_handset.yaml").read_text())  # the committed results' form
    score = config["strategist"]["train"]["evaluation"]["score"]
    assert {k: score[k] for k in SCORE_WEIGHTS} == SCORE_WEIGHTS and score["speed"] == 0.0


def test_a_held_out_loss_says_whether_any_candidate_beat_the_baseline_there() -> None:
    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    assert held_out_losses(results) == [] and "**Held-out, seed" not in findings_text(results, _cloned())
    cell = results["held_out"][0]["variants"][0]
    cell.update(chosen_score_mean=10.0, scores={"park+harvester": 10.0, "none+food-seeking": 9.0},
                best="park+harvester", best_score_mean=10.0)
    assert held_out_losses(results) == [{"seed": 0, "variant": "south_east", "chosen": 10.0, "baseline": 11.0,
                                         "best": "park+harvester", "best_score": 10.0, "candidates_above_baseline": 0}]
    assert "no candidate pair of that run scores above the baseline there (the best, park+harvester, 10.00)" in (
        findings_text(results, _cloned()))
    cell["scores"]["none+food-seeking"] = 12.0  # a better candidate existed: the choice missed it
    assert held_out_losses(results)[0]["candidates_above_baseline"] == 1
    assert "1 candidate pair(s) of that run score above the baseline there" in findings_text(results, _cloned())


def test_a_curve_point_meets_both_goals_only_with_9_5_crossed_and_more_apples_than_the_same_seeds_baseline() -> None:
    results = _results((9.0, 9.2, 9.4), (20.0, 21.0, 22.0))
    # The baseline eats 38.9 / 35.6 / 33.6: the call at 100 crosses 9.6 but eats 30, the call at 300 crosses 8.
    assert findings(results)["curve_points_meeting_both_goals"] == []
    table = curve_table(results)
    assert "**late call (`goal_call+late_handoff`), by the step of the call**" in table
    assert "more apples than the same seeds' baseline (paired 95% CI above 0) |" in table
    assert f"| 100 | - | 3 | 9.60 ± {mean_ci([9.4, 9.6, 9.8])[1]:.2f} | 30.00 ± 0.00 | no |" in table
    assert "| 300 | goal_call+late_handoff | 3 | 8.00 ± 0.00 |" in table
    text = findings_text(results, _cloned())
    assert "it crosses most at 100, 9.60" in text and "no point crosses ≥ 9.5 with more apples" in text
    # 37 per seed: a mean above the baseline's 36.03, but below seed 0's 38.9: not resolved, so not met.
    results["tradeoff_curves"]["late_call"]["points"][0]["runs"] = [_run(s, 9.6, 37.0) for s in range(3)]
    assert findings(results)["curve_points_meeting_both_goals"] == []
    assert "| 100 | - | 3 | 9.60 ± 0.00 | 37.00 ± 0.00 | no |" in curve_table(results)
    results["tradeoff_curves"]["late_call"]["points"][0]["runs"] = [_run(s, 9.6, 40.0) for s in range(3)]
    assert findings(results)["curve_points_meeting_both_goals"] == [("late_call", 100)]
    assert "| 100 | - | 3 | 9.60 ± 0.00 | 40.00 ± 0.00 | yes |" in curve_table(results)
    assert ("points crossing ≥ 9.5 with more apples than the same seeds' baseline (paired CI above 0): 100."
            in findings_text(results, _cloned()))


def test_results_made_before_the_curves_render_without_them() -> None:
    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    del results["tradeoff_curves"]
    assert curve_table(results) == "" and "Trade-off curve" not in findings_text(results, _cloned())


def test_a_late_call_moves_leader_and_followers_together_and_a_split_moves_its_agents() -> None:
    from ctma.config import ConfigError
    from ctma.roles.strategist import FollowerCandidate, LeaderCandidate

    leader = LeaderCandidate(id="trajectory", name="goal_call", params={"step_cells": 20, "hold_goal_until": 300})
    follower = FollowerCandidate(id="handoff", name="late_handoff",
                                 params={"first": {"run_dir": "h"}, "then": {"run_dir": "e"}, "follow_from": 300})
    moved_leader, moved_follower = late_call_pair(leader, follower, 150)
    assert moved_leader.params == {"step_cells": 20, "hold_goal_until": 150}
    assert moved_follower.params["follow_from"] == 150 and moved_follower.params["first"] == {"run_dir": "h"}
    assert leader.params["hold_goal_until"] == 300  # the run's own candidates are left as they were
    split = FollowerCandidate(id="split", name="mixed2", params={"temperature": 1.0, "parts": [
        {"run_dir": "e", "agents": [0, 1]}, {"run_dir": "h", "agents": list(range(2, 10))}]})
    assert home_eaters_pair(leader, split, 3)[1].params["parts"] == [
        {"run_dir": "e", "agents": [0, 1, 2]}, {"run_dir": "h", "agents": list(range(3, 10))}]
    assert home_eaters_pair(leader, split, 0)[1].params["parts"] == [{"run_dir": "h", "agents": list(range(10))}]
    assert home_eaters_pair(leader, split, 10)[1].params["parts"] == [{"run_dir": "e", "agents": list(range(10))}]
    with pytest.raises(ConfigError, match="no two-part split team whose first part holds agent 0"):
        home_eaters_pair(leader, follower.model_copy(update={"params": {"parts": []}}), 2)


def test_the_keepers_curve_is_a_late_call_at_150_that_keeps_the_home_pile_s_keepers_until_its_step() -> None:
    from tradeoff_curves import KEEPERS_FIRST_CALL, KEEPERS_RECALL_DWELL

    from ctma.roles.strategist import FollowerCandidate, LeaderCandidate

    leader = LeaderCandidate(id="trajectory", name="goal_call", params={"step_cells": 20, "hold_goal_until": 300})
    follower = FollowerCandidate(id="handoff", name="late_handoff",
                                 params={"first": {"run_dir": "h"}, "then": {"run_dir": "e"}, "follow_from": 300})
    assert home_keepers_pair(leader, follower, KEEPERS_FIRST_CALL) == late_call_pair(leader, follower, 150)
    kept_leader, kept_follower = home_keepers_pair(leader, follower, 400)
    assert kept_leader.params == {"step_cells": 20, "hold_goal_until": 150, "recall_at": 400,
                                  "recall_dwell": KEEPERS_RECALL_DWELL}
    assert kept_follower.params == {**follower.params, "follow_from": 150, "keepers_until": 400}


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_the_sweeps_edit_a_segment_form_leader_s_segments_and_set_the_zones_the_former_fields_did() -> None:
    """Each sweep of a segment-form late call (moonshot_handset.yaml's `goal_call`) edits its segments, never the
    deprecated fields the segment form refuses, and plays the zone its former fields' sweep played at every step
    of a 500-step episode on the paper's map."""
    import numpy as np
    import yaml

    from ctma.roles.base import make_role
    from ctma.roles.strategist import FollowerCandidate, LeaderCandidate
    from ctma.roles.world import Problem

    config = yaml.safe_load((HERE / "moonshot_handset.yaml").read_text())
    spec = next(leader for leader in config["leaders"] if leader.get("name") == "goal_call")
    segment = LeaderCandidate(id="trajectory", name="goal_call", params=spec["params"])
    former = LeaderCandidate(id="trajectory", name="goal_call", params={
        "step_cells": 20, "dwell": 40, "final_dwell": 420, "rule": "exact", "hold_goal_until": 300})
    follower = FollowerCandidate(id="handoff", name="late_handoff",
                                 params={"first": {"run_dir": "h"}, "then": {"run_dir": "e"}, "follow_from": 300})
    problem = Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), map_size=(60, 20))

    def zones(candidate: LeaderCandidate) -> np.ndarray:
        leader = make_role("leader", "trajectory", candidate.params)
        leader.reset(problem, num_envs=1, seed=0)
        return np.stack([leader.zone_array(frame) for frame in range(500)])

    for sweep, value in ((late_call_pair, 150), (late_call_pair, 400), (home_keepers_pair, 350),
                         (home_keepers_pair, 150)):
        moved, moved_follower = sweep(segment, follower, value)
        legacy, legacy_follower = sweep(former, follower, value)
        assert set(moved.params) == {"rule", "segments"}, sweep.__name__  # no deprecated field added
        assert moved_follower == legacy_follower
        assert np.array_equal(zones(moved), zones(legacy)), (sweep.__name__, value)
    assert late_call_pair(segment, follower, 150)[0].params["segments"][0] == {"at": "goal", "steps": 150}
    assert segment.params["segments"][0] == {"at": "goal", "steps": 300}  # the run's own candidate is left as it was
    parked = LeaderCandidate(id="trajectory", name="goal_park", params={"segments": [{"at": [15, 0], "steps": 40}]})
    with pytest.raises(ConfigError, match="'goal_park' is no late call: its first segment must wait on the goal"):
        late_call_pair(parked, follower, 150)


@pytest.fixture(scope="module")
def late_call_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny finished pipeline whose candidates are a late call (call at step 30) and a two-part split team."""
    import sys

    if str(ROOT / "tests") not in sys.path:  # the library's tiny pipeline budget, kept in one place
        sys.path.insert(0, str(ROOT / "tests"))
    from test_pipeline import TINY

    from ctma.commands.demo import demo_config_path
    from ctma.config import load_config
    from ctma.pipeline import Pipeline, PipelineConfig

    tiny = "episodes: 2, steps: 20, checkpoint_every: 1"
    overrides = [
        *TINY,
        f"followers=[{{id: reinforce, name: harvester, params: {{{tiny}, t0: 1.5}}}}, "
        f"{{id: reinforce, name: eater, params: {{{tiny}, t0: 1.0, sim_kinds: [leader], culture: {{id: pacifist}}}}}}]",
        "leaders=[{id: none}, {id: trajectory, name: goal_park, params: {step_cells: 20, dwell: 10, final_dwell: 60}},"
        " {id: trajectory, name: goal_call,"
        " params: {step_cells: 20, dwell: 10, final_dwell: 60, hold_goal_until: 30}}]",
        "strategist.train.split_followers=[{name: mixed2,"
        " parts: {eater: [0, 1], harvester: [2, 3, 4, 5, 6, 7, 8, 9]}}]",
        "strategist.train.handoff_followers=[{name: late_handoff, first: harvester, then: eater, follow_from: 30}]",
        # A team of the best eater's clones: its member is chosen by trials in step 4.
        "strategist.train.clone_followers=[{name: eater_clones, of: eater, trials: 1}]",
        "strategist.train.pairs=[[goal_call, late_handoff], [goal_park, mixed2], [none, eater]]",
        "game={map: variant_near_spawn, rules: paper}",  # food by the spawn: untrained agents eat some
        "evaluation={episodes: 3, steps: 300, gif: true, gif_every: 30}",  # finished, as moonshot.py wants
    ]
    path = tmp_path_factory.mktemp("curves") / "pipeline"
    Pipeline(load_config(PipelineConfig, demo_config_path(), overrides), path).run()
    return path


SMALL_SWEEPS = {"late_call": ("goal_call", "late_handoff", "step of the call", (10, 30)),
                "home_eaters": ("goal_park", "mixed2", "agents eating at home", (0, 2, 10))}


def test_a_curve_point_that_is_a_pipeline_pair_reproduces_its_evaluation(late_call_run: Path) -> None:
    import json

    from tradeoff_curves import tradeoff_sweeps

    curves = tradeoff_sweeps([late_call_run], sweeps=SMALL_SWEEPS)
    recorded = json.loads((late_call_run / "steps" / "5_evaluate" / "eval.json").read_text())
    rows = {pair_of_row(name): row for name, row in recorded.items()}
    late, home = curves["late_call"]["points"], curves["home_eaters"]["points"]
    assert [p["pair"] for p in late] == [None, "goal_call+late_handoff"]
    assert [p["pair"] for p in home] == [None, "goal_park+mixed2", None]
    for point in (late[1], home[1]):
        run = point["runs"][0]
        assert run["apples_per_agent_mean"] > 0  # episodes that tell teams apart
        assert run["seed"] == 0 and {k: run[k] for k in run if k != "seed"} == {
            k: rows[point["pair"]][k] for k in ("crossed_mean", "crossed_ci", "apples_per_agent_mean",
                                                "apples_per_agent_ci")}
    # Fewer episodes than the run's evaluation: nothing to compare against, no pair named.
    assert [p["pair"] for p in tradeoff_sweeps([late_call_run], episodes=1, sweeps=SMALL_SWEEPS)["late_call"]
            ["points"]] == [None, None]


def test_the_keepers_curve_plays_its_first_point_as_the_late_call_and_keeps_keepers_at_the_others(
    late_call_run: Path,
) -> None:
    from tradeoff_curves import tradeoff_sweeps

    curves = tradeoff_sweeps([late_call_run], sweeps={
        "late_call": ("goal_call", "late_handoff", "step of the call", (150,)),
        "home_keepers": ("goal_call", "late_handoff", "step the keepers follow", (150, 300))})
    (late,), (first, kept) = curves["late_call"]["points"], curves["home_keepers"]["points"]
    assert first["runs"] == late["runs"]  # at the first call's step, the keepers follow with everyone
    assert first["pair"] is None and kept["pair"] is None and kept["runs"][0]["seed"] == 0
    # The point at 300 plays a team that keeps the keepers and a zone that leads twice (their behaviour:
    # tests/roles/test_handoff.py, tests/roles/test_leaders.py).
    from ctma.pipeline.steps import evaluation_game
    from ctma.roles.strategist import candidate_team
    from ctma.roles.strategist.candidates import LeaderCandidate

    run = tradeoff_curves._RunEvaluation.load(late_call_run)
    candidates = run.candidates
    pair = home_keepers_pair(candidates.leader("goal_call"), candidates.follower("late_handoff"), 300)
    leader, actor = candidate_team(*pair, run.problem, evaluation_game(run.config), 1, 0)
    assert (actor.follow_from, actor.keepers_until) == (150, 300)
    once, _ = candidate_team(LeaderCandidate(**{**pair[0].model_dump(), "params": {
        k: v for k, v in pair[0].params.items() if k not in ("recall_at", "recall_dwell")}}), pair[1], run.problem,
        evaluation_game(run.config), 1, 0)
    route = once.trajectory.waypoints[1:]
    assert leader.trajectory.waypoints == (*once.trajectory.waypoints, *route)


def test_a_run_stopped_after_its_leaders_step_plays_the_curves_as_the_finished_run_does(
    late_call_run: Path, tmp_path: Path
) -> None:
    import json
    import shutil

    from tradeoff_curves import strategist_candidates, tradeoff_sweeps

    from ctma.config import load_config, load_yaml
    from ctma.pipeline import PipelineConfig, RunLayout
    from ctma.pipeline.steps import load_strategist, run_candidates

    early = tmp_path / "early"
    shutil.copytree(late_call_run, early)
    for step in ("4_strategist", "5_evaluate"):
        shutil.rmtree(early / "steps" / step)
    config = load_config(PipelineConfig, load_yaml(early / "config.yaml"))
    stored = load_strategist(RunLayout(late_call_run)).config.candidates
    built = strategist_candidates(config, RunLayout(early))
    # The strategist step's candidates, each trained follower's run directory the copy's own, the clone team's
    # member chosen by the same trials (played here: nothing builds them as a side effect).
    assert json.dumps(built.model_dump()).replace(str(early), str(late_call_run)) == json.dumps(stored.model_dump())
    clones = next(f for f in stored.followers if f.name == "eater_clones")
    assert len(set(clones.params["parts"][0]["members"])) == 1
    untried = next(f for f in run_candidates(config, RunLayout(early)).followers if f.name == "eater_clones")
    assert "members" not in untried.params["parts"][0]  # the library's plain candidate set plays no trials
    sweeps = {"late_call": SMALL_SWEEPS["late_call"]}
    finished, stopped = tradeoff_sweeps([late_call_run], sweeps=sweeps), tradeoff_sweeps([early], sweeps=sweeps)
    assert stopped == finished  # same rows; the own pair named (unchecked: no recorded evaluation yet)
    shutil.rmtree(early / "steps" / "3_leaders")
    with pytest.raises(ConfigError, match="the leaders step"):
        strategist_candidates(config, RunLayout(early))


def test_the_keepers_results_set_the_curve_beside_the_same_runs_late_call_and_eaters(late_call_run: Path) -> None:
    import json

    from tradeoff_curves import KEEPER_STEPS, keepers_results, keepers_table, keepers_verdicts

    keepers = keepers_results([late_call_run])
    assert [p["value"] for p in keepers["curve"]["points"]] == list(KEEPER_STEPS)
    assert keepers["runs"] == [{"seed": 0, "followers": {"harvester": {"episodes": 2, "steps": 20},
                                                         "eater": {"episodes": 2, "steps": 20}}}]
    recorded = json.loads((late_call_run / "steps" / "5_evaluate" / "eval.json").read_text())
    rows = {pair_of_row(name): row for name, row in recorded.items()}
    for pair, (row,) in keepers["references"].items():  # the references are the run's own evaluated rows
        assert {k: row[k] for k in row if k != "seed"} == {
            k: rows[pair][k] for k in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci")}
    table = keepers_table(keepers, [])
    assert table.count("\n") == 2 + len(KEEPER_STEPS) + 1
    assert "| keepers' curve, 150: everyone not yet across follows at the call | 1 |" in table
    assert "keepers' curve, 350: keepers never follow" in table  # the run's episodes have 300 steps
    assert "| the same runs' `none+eater` | 1 |" in table
    verdicts = keepers_verdicts(keepers)
    assert verdicts["apples"] == max(p["runs"][0]["apples_per_agent_mean"] for p in keepers["curve"]["points"])


def test_the_keepers_table_judges_each_row_against_both_goals() -> None:
    from tradeoff_curves import keepers_table, keepers_verdicts

    def rows(crossed: float, apples: float) -> list[dict]:
        return [{"seed": s, "crossed_mean": crossed + d, "apples_per_agent_mean": apples + d}
                for s, d in enumerate((-0.1, 0.0, 0.1))]

    keepers = {"evaluation": {"steps": 500},
               "curve": {"points": [{"value": 150, "runs": rows(9.6, 37.0)}, {"value": 500, "runs": rows(6.0, 38.0)}]},
               "references": {"goal_call+late_handoff": rows(9.0, 30.0), "none+eater": rows(4.0, 37.5)}}
    def baseline(apples: float) -> list[dict]:
        return [{"seed": s, "apples_per_agent_mean": apples} for s in range(3)]

    lines = keepers_table(keepers, baseline(36.5)).splitlines()
    assert lines[2].startswith("| keepers' curve, 150: everyone") and lines[2].endswith("| yes |")
    assert lines[3].startswith("| keepers' curve, 500: keepers never follow") and lines[3].endswith("| no |")
    assert keepers_table(keepers, baseline(37.5)).splitlines()[2].endswith("| no |")
    # A higher mean is not enough: seed 0's baseline eats more than the curve's seed 0.
    uneven = [{"seed": 0, "apples_per_agent_mean": 37.0}, *baseline(30.0)[1:]]
    assert keepers_table(keepers, uneven).splitlines()[2].endswith("| no |")
    verdicts = keepers_verdicts(keepers)
    assert verdicts["most_apples_at"] == 500 and verdicts["beats_eaters_on_both"]
    keepers["references"]["none+eater"] = rows(4.0, 38.5)
    assert not keepers_verdicts(keepers)["beats_eaters_on_both"]


def test_a_curve_refuses_a_run_whose_evaluation_it_does_not_reproduce(late_call_run: Path, tmp_path: Path) -> None:
    import json
    import shutil

    from tradeoff_curves import tradeoff_sweeps

    from ctma.config import ConfigError

    changed = tmp_path / "changed"
    shutil.copytree(late_call_run, changed)
    evaluation = changed / "steps" / "5_evaluate" / "eval.json"
    rows = json.loads(evaluation.read_text())
    name = next(n for n in rows if pair_of_row(n) == "goal_park+mixed2")
    rows[name]["apples_per_agent_mean"] += 1.0
    evaluation.write_text(json.dumps(rows))
    with pytest.raises(ConfigError, match="goal_park\\+mixed2 does not reproduce the run's evaluation of it "
                                          "\\(apples_per_agent_mean differ\\)"):
        tradeoff_sweeps([changed], sweeps=SMALL_SWEEPS)
    with pytest.raises(ConfigError, match="the late_call curve varies goal_call\\+absent"):
        tradeoff_sweeps([late_call_run], sweeps={"late_call": ("goal_call", "absent", "step", (10,))})


def test_the_held_out_choice_is_measured_against_the_best_candidate_on_the_evaluation_episodes() -> None:
    from moonshot_report import held_out_evaluation_ratios

    results = _results((9.6, 9.7, 9.8), (37.0, 38.0, 39.0))
    assert held_out_evaluation_ratios(results) == [1.0]
    cell = results["held_out"][0]["variants"][1]  # no_rich: chosen 2.0, now a better candidate at 3.0
    cell.update(best="park+harvester", best_score_mean=3.0)
    assert held_out_evaluation_ratios(results) == [pytest.approx(17.0 / 18.0)]
    assert "the choice scores 94.4% of the best candidate pair per variant" in held_out_table(results)
    row = "| 0 | no_rich | no | none+food-seeking | 2.00 | 2.50 | 0.00 / 0.00 | 8.00 / 10.00 | park+harvester (3.00) |"
    assert row in held_out_table(results)
    del cell["best_score_mean"]  # results made before every candidate was played: no such line
    assert held_out_evaluation_ratios(results) == [] and "of the best candidate pair" not in held_out_table(results)
    assert "| 8.00 / 10.00 | - |" in held_out_table(results)
    for row in results["held_out"][0]["variants"]:
        del row["scores"]
    row = results["held_out"][0]["variants"][0]
    row["chosen_score_mean"] = 10.0  # a loss, but without every candidate's scores nothing is said of them
    assert held_out_losses(results) == [] and "**Held-out, seed" not in findings_text(results, _cloned())


def test_the_held_out_rows_are_played_on_the_variants_the_strategist_was_reported_on(
    late_call_run: Path, tmp_path: Path
) -> None:
    """held_out_against_baseline plays the variants of the run's step-4 report: the config's named ones, a fresh
    draw regenerated, or (a run made while the default was a named list) the shipped ones its report names."""
    import json

    from moonshot_report import strategist_held_out

    from ctma.config import load_config, load_yaml
    from ctma.games.crossing.strategist import HeldOutDraw, RehearsalTrainConfig
    from ctma.games.crossing.strategist.training import held_out_variants
    from ctma.pipeline import PipelineConfig, RunLayout
    from ctma.pipeline.plan import planned_lesson

    layout = RunLayout(late_call_run)
    config = load_config(PipelineConfig, load_yaml(late_call_run / "config.yaml"))
    train = RehearsalTrainConfig.model_validate(config.strategist.train)
    report = json.loads(layout.strategist_report_json.read_text())
    assert [v.name for v in strategist_held_out(layout, config, train)] == report["test"]["variants"] == ["north_east"]
    # A fresh draw: its variants regenerated from the seed, the maps the strategist was reported on.
    drawn = train.model_copy(update={"held_out": HeldOutDraw(draw=2, seed=99)})
    expected = held_out_variants(planned_lesson(config), drawn)
    elsewhere = RunLayout(tmp_path / "run")
    elsewhere.strategist_report_json.parent.mkdir(parents=True)
    elsewhere.strategist_report_json.write_text(json.dumps({"test": {"variants": [v.name for v in expected]}}))
    got = strategist_held_out(elsewhere, config, drawn)
    assert [(v.name, v.map_text) for v in got] == [(v.name, v.map_text) for v in expected]
    assert not {v.name for v in got} & {"food_d37", "south_east", "north_east", "no_rich", "walled_east"}
    # The same run read with the default family (a draw of five): its report's shipped variant, not the draw.
    default = RehearsalTrainConfig.model_validate({k: v for k, v in config.strategist.train.items() if k != "held_out"})
    assert isinstance(default.held_out, HeldOutDraw)
    assert [v.name for v in strategist_held_out(layout, config, default)] == ["north_east"]
    # A report naming a variant that is neither the config's nor shipped: refused, naming both lists.
    elsewhere.strategist_report_json.write_text(json.dumps({"test": {"variants": ["rich_pile-nowhere-000000"]}}))
    with pytest.raises(ConfigError, match=r"reported on \['rich_pile-nowhere-000000'\], not on its config's"):
        strategist_held_out(elsewhere, config, drawn)


def test_the_harvest_of_a_pipelines_pairs_adds_up_to_their_evaluation(late_call_run: Path) -> None:
    import json

    from harvest_report import HARVEST_TEAMS, harvest_results, harvest_table, harvest_verdicts

    from ctma.games.crossing import CrossingConfig
    from ctma.games.crossing.ceiling import ceiling

    eaters = "eaters alone (`none+eater`)"
    teams = {eaters: HARVEST_TEAMS[eaters], "late call at 300 (`goal_call+late_handoff`)":
             HARVEST_TEAMS["late call at 300 (`goal_call+late_handoff`)"]}
    results = harvest_results([late_call_run], teams=teams)
    recorded = {pair_of_row(name): row for name, row in
                json.loads((late_call_run / "steps" / "5_evaluate" / "eval.json").read_text()).items()}
    for label, pair in ((eaters, "none+eater"), ("late call at 300 (`goal_call+late_handoff`)",
                                                 "goal_call+late_handoff")):
        (row,) = results["teams"][label]
        # Watching the harvest changes nothing of the play: the run's own evaluation of the pair, exactly.
        assert {k: row[k] for k in ("crossed_mean", "apples_per_agent_mean")} == {
            k: recorded[pair][k] for k in ("crossed_mean", "apples_per_agent_mean")}
        # Apples at home and across are the team's apples, split.
        assert abs(row["apples_home"] + row["apples_across"] - 10 * row["apples_per_agent_mean"]) < 1e-9
        assert (row["apples_across"] > 0) == (row["crossed_mean"] > 0)
    bound = ceiling(CrossingConfig(map="variant_near_spawn", episode_length=300), "free")
    assert results["bounds"] == {"home": bound.near_total, "across": bound.far_total, "agents": 10}
    table = harvest_table(results)
    assert table.count("\n") == 3 and f"bound {bound.far_total}" in table
    verdicts = harvest_verdicts(results)
    assert verdicts["eaters_home_share"] == results["teams"][eaters][0]["apples_home"] / bound.near_total
    assert bound.far_total == 0 and verdicts["eaters_across_share"] is None  # no apples across on this map
    assert "| — |" in table


def test_the_moonshot_script_reuses_recorded_grid_rows_and_merges_runs_played_side_by_side(
    late_call_run: Path, tmp_path: Path
) -> None:
    """moonshot.py --grid-rows: the grid's teams and the baseline's held-out rows come from the file;
    runs evaluated in processes side by side (--jobs) give what one process gives, run by run."""
    import json


    script = _moonshot_script("moonshot_script")
    recorded, grid_rows, variants = _recorded_grid_file(tmp_path / "recorded.json")
    one, two = tmp_path / "one" / "m.json", tmp_path / "two" / "m.json"
    assert script.main(["--runs", str(late_call_run), "--grid-rows", str(recorded), "--episodes", "1",
                        "--out", str(one)]) == 0
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(HERE / "moonshot.py"), "--runs", str(late_call_run),
                           str(late_call_run), "--grid-rows", str(recorded), "--episodes", "1", "--jobs", "2",
                           "--out", str(two)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    single, double = json.loads(one.read_text()), json.loads(two.read_text())
    assert single["teams"]["baseline"]["runs"] == single["teams"]["trajectory_followers"]["runs"] == [grid_rows]
    held = single["held_out"][0]["variants"]
    assert held and {row["variant"] for row in held} <= {row["variant"] for row in variants}
    assert all(row["baseline_score_mean"] == 1.5 for row in held)
    assert double["teams"]["moonshot"]["runs"] == 2 * single["teams"]["moonshot"]["runs"]
    assert double["held_out"] == 2 * single["held_out"]
    for name, curve in single["tradeoff_curves"].items():
        for point, doubled in zip(curve["points"], double["tradeoff_curves"][name]["points"], strict=True):
            assert doubled["runs"] == 2 * point["runs"] and doubled["pair"] == point["pair"]
    assert (tmp_path / "one" / "moonshot" / "s0" / "eval.json").is_file()
    # Every row of the file per seed, with its env-steps: the run's as its config counts them, the grid's teams at
    # 3000 episodes of their presets' steps.
    from comparisons import pipeline_env_steps, team_env_steps

    from ctma.config import load_yaml

    per_seed = {row["team"]: row for row in single["per_seed"]}
    assert sorted(per_seed) == ["baseline", "moonshot", "trajectory_followers"]
    assert per_seed["baseline"]["env_steps"] == 3000 * 300
    assert per_seed["trajectory_followers"]["env_steps"] == 3000 * 500
    moon = single["teams"]["moonshot"]["runs"][0]
    assert {k: per_seed["moonshot"][k] for k in ("seed", "crossed_mean", "apples_per_agent_mean")} == {
        k: moon[k] for k in ("seed", "crossed_mean", "apples_per_agent_mean")}
    run_config = load_yaml(late_call_run / "config.yaml")
    parts = pipeline_env_steps(run_config)
    # A rehearsing strategist (the demo config's) plays its 3 pairs x 1 episode x 50 steps; a master policy none.
    rehearses = run_config["strategist"]["id"] == "rehearsal"
    assert parts["followers"] == 2 * 2 * 20 and parts["rehearsal"] == (3 * 1 * 50 if rehearses else 0)
    # A rehearsal's choice does not use the master policy's tables: they are not the team's compute then.
    counted = sum(v for k, v in parts.items() if not (rehearses and k == "master policy"))
    assert per_seed["moonshot"]["env_steps"] == team_env_steps(parts) == counted
    with pytest.raises(SystemExit):
        script.main(["--runs", str(late_call_run), "--grid-rows", str(recorded), "--episodes", "3",
                     "--out", str(tmp_path / "x.json")])  # the file was evaluated on 1 episode
    assert not (tmp_path / "x.json").exists()


def test_the_moonshot_script_reuses_an_earlier_file_of_the_same_networks_and_plays_only_what_it_lacks(
    late_call_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """moonshot.py --reuse: the curves and the candidates' held-out scores come from the earlier file of
    the same networks; a candidate it lacks is played (the same figure as before); an evaluation that differs
    from the one beside the file is refused, naming the team, and nothing is written."""
    import json


    script = _moonshot_script("moonshot_script_reuse")
    seed_file, grid_rows, _ = _recorded_grid_file(tmp_path / "seed.json")
    first = tmp_path / "first" / "m.json"
    assert script.main(["--runs", str(late_call_run), "--grid-rows", str(seed_file), "--episodes", "1",
                        "--out", str(first)]) == 0
    earlier = json.loads(first.read_text())
    # Doctor the earlier file: a mark on one candidate's score (reused, so it stays) and another candidate
    # removed (played again, so its figure comes back), the curves marked too.
    row = earlier["held_out"][0]["variants"][0]
    order = list(row["scores"])
    others = [name for name in row["scores"] if name != row["chosen"]]
    marked, dropped = others[0], others[-1]
    assert marked != dropped
    truth = row["scores"][dropped]
    row["scores"][marked] = 123.0
    del row["scores"][dropped]
    earlier["tradeoff_curves"]["late_call"]["points"][0]["runs"][0]["crossed_mean"] = -1.0
    first.write_text(json.dumps(earlier))
    again = tmp_path / "again.json"
    assert script.main(["--runs", str(late_call_run), "--reuse", str(first), "--episodes", "1",
                        "--out", str(again)]) == 0
    reused = json.loads(again.read_text())
    new_row = reused["held_out"][0]["variants"][0]
    assert new_row["scores"][marked] == 123.0 and new_row["scores"][dropped] == truth
    assert list(new_row["scores"]) == order  # every candidate, in the strategist's order
    assert reused["tradeoff_curves"]["late_call"]["points"][0]["runs"][0]["crossed_mean"] == -1.0
    assert reused["teams"]["baseline"]["runs"] == [grid_rows]
    # Other networks: the evaluation beside the file differs, so nothing is reused or written.
    beside = first.parent / "moonshot" / "s0" / "eval.json"
    evaluation = json.loads(beside.read_text())
    team = next(iter(evaluation))
    evaluation[team]["crossed_mean"] += 0.5
    beside.write_text(json.dumps(evaluation))
    with pytest.raises(SystemExit):
        script.main(["--runs", str(late_call_run), "--reuse", str(first), "--episodes", "1",
                     "--out", str(tmp_path / "refused.json")])
    assert f"its evaluation of {team!r} differs from {beside}: not the same networks" in capsys.readouterr().err
    assert not (tmp_path / "refused.json").exists()


def _moonshot_script(name: str):  # type: ignore[no-untyped-def]
    """moonshot.py, imported as module ``name``."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, HERE / "moonshot.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def _recorded_grid_file(path: Path) -> tuple[Path, dict, list[dict]]:
    """A results file with only the grid's rows (1 episode, seed 0) and the baseline's held-out rows: the file, the
    grid row and the held-out rows."""
    import json

    from ctma.games.crossing.strategist.training import HELD_OUT_VARIANTS
    from ctma.games.crossing.variants import variant_family

    grid_rows = {"seed": 0, "checkpoint": 3000, "episodes": 1, "steps": 500, "crossed_mean": 1.0, "crossed_ci": 0.1,
                 "apples_per_agent_mean": 2.0, "apples_per_agent_ci": 0.2}
    variants = [{"variant": v.name, "baseline_score_mean": 1.5, "baseline_crossed_mean": 0.5,
                 "baseline_apples_per_agent_mean": 4.0} for v in variant_family(list(HELD_OUT_VARIANTS))]
    path.write_text(json.dumps({
        "evaluation": {"episodes": 1},
        "teams": {"trajectory_followers": {"runs": [grid_rows]}, "baseline": {"runs": [grid_rows]}},
        "held_out": [{"seed": 0, "variants": variants}],
    }))
    return path, grid_rows, variants


def test_the_cloned_baseline_is_one_member_s_clones_played_on_the_shipped_moonshot_s_episodes(tmp_path: Path,
                                                                                              capsys) -> None:
    """shipped_comparison (moonshot_cloned_baseline.py): every agent of the cloned baseline acts with the
    network of the member whose clones ate most in the trials, and every team plays pretrained:moonshot's
    evaluation episodes: its rows are `ctma evaluate pretrained:moonshot`'s."""
    import json

    import torch
    from moonshot_report import cloned_baseline, shipped_comparison

    from ctma.cli import main
    from ctma.teams import load_team

    baseline = load_team("pretrained:baseline")
    cloned, scores, best = cloned_baseline(baseline, trial_seed=5, trials=1)
    assert len(scores) == 10 and best == scores.index(max(scores))
    for name, tensor in cloned.policy.state_dict().items():  # one network per agent, each the best member's
        original = baseline.policy.state_dict()[name]
        assert all(torch.equal(tensor[i], original[best]) for i in range(tensor.shape[0])), name

    results = shipped_comparison(seeds=(0,), episodes=2, trial_seed=5, trials=1)
    assert results["cloned_baseline"]["member_scores"] == scores and results["cloned_baseline"]["best_member"] == best
    assert results["cloned_baseline"]["trial_steps"] == 300  # the baseline's training episodes
    out = tmp_path / "moonshot.json"
    assert main(["evaluate", "pretrained:moonshot", "--episodes", "2", "--json", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    alone = json.loads(out.read_text())
    (own,) = results["teams"]["moonshot"]["runs"]
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci"):
        assert own[key] == alone[key], key
    for team in ("baseline", "cloned_baseline"):
        (run,) = results["teams"][team]["runs"]
        assert run["seed"] == 0 and len(run["crossed"]) == len(run["apples_per_agent"]) == 2
        assert run["apples_per_agent_mean"] == pytest.approx(sum(run["apples_per_agent"]) / 2)


def test_the_cloned_baseline_script_refuses_bad_arguments_before_playing(tmp_path: Path) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("cloned_script", HERE / "moonshot_cloned_baseline.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "cloned.json"
    for argv in (["--episodes", "1"], ["--seeds", "0", "0"]):
        with pytest.raises(SystemExit):
            script.main([*argv, "--out", str(out)])
    assert not out.exists()


def test_the_actual_games_map_among_held_out_rows_is_marked_and_left_out_of_the_held_out_figures() -> None:
    from moonshot_report import actual_game_variants, held_out_only, held_out_paired, held_out_table

    def row(variant: str, chosen: float, base: float) -> dict:
        return {"variant": variant, "rich_pile": True, "chosen": "a+b", "chosen_score_mean": chosen,
                "chosen_crossed_mean": 1.0, "chosen_apples_per_agent_mean": 2.0, "baseline_score_mean": base,
                "baseline_crossed_mean": 1.0, "baseline_apples_per_agent_mean": 2.0}

    def outcome(variant: str, chosen: float, best: float) -> dict:
        return {"variant": variant, "chosen": "a+b", "chosen_score": chosen, "best": "c+d", "best_score": best}

    results = {"evaluation": {"map": "food_d37"}, "held_out": [
        {"seed": s, "variants": [row("food_d37", 1.0, 9.0), row("south_east", 9.0 + s, 1.0)],
         "strategist": {"ratio": 0.5, "master_policy_ratio": 0.4,
                        "outcomes": [outcome("food_d37", 1.0, 9.0), outcome("south_east", 4.0, 5.0)]}}
        for s in range(3)]}
    assert actual_game_variants(results) == ["food_d37"]
    held = held_out_only(results)
    assert [[r["variant"] for r in e["variants"]] for e in held["held_out"]] == [["south_east"]] * 3
    assert [e["strategist"]["ratio"] for e in held["held_out"]] == [0.8] * 3  # 4 of 5, without food_d37's 1 of 9
    assert results["held_out"][0]["strategist"]["ratio"] == 0.5  # the recorded results are not changed
    assert held_out_paired(results) == {"south_east": "higher"}
    table = held_out_table(results)
    assert table.count("| food_d37 (the actual game: not held out) |") == 3
    assert "share of the best per-variant choice per seed: 80.0%, 80.0%, 80.0%" in table
    assert "40.0%, 40.0%, 40.0% (as recorded, food_d37 included)." in table
    results["evaluation"]["map"] = "another_map"
    assert actual_game_variants(results) == [] and held_out_only(results) is results
