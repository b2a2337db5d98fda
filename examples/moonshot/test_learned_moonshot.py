"""examples/moonshot/moonshot.yaml, the moonshot with a learned leader (PROTOCOL.md): the config validates at its full
budget and names no hand-set call, window, dwell or weight; at a tiny budget it runs through every step; the
comparison script judges its learned team against the hand-set leaders on the finished run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from learned_vs_handset import (
    COMPARISON_LEADERS,
    EVALUATION_SEEDS,
    HANDSET_PAIRS,
    LEARNED,
    compare,
    comparisons,
    objective_key,
)

from ctma.config import load_config
from ctma.pipeline import Pipeline, PipelineConfig
from ctma.roles.composed import RuleRef

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "moonshot.yaml"

TINY = [
    "followers.0.params.episodes=1",
    "followers.0.params.steps=30",
    "followers.0.params.checkpoint_every=1",
    "followers.1.params.episodes=1",
    "followers.1.params.steps=30",
    "followers.1.params.checkpoint_every=1",
    "scout.params.sims.leader_length=100",
    "leaders.0.train.episodes=6",
    "leaders.0.train.population=2",
    "leaders.0.train.episodes_per_candidate=2",
    "leaders.0.train.final_episodes=2",
    "leader_eval_episodes=1",
    "strategist.train.variants=[south_east]",
    "strategist.train.held_out=[north_east]",
    "strategist.train.evaluation.episodes=1",
    "strategist.train.evaluation.steps=50",
    "strategist.train.handoff_followers.1.member_trials=1",
    "strategist.train.policy={iterations: 50}",
    "baseline={episodes: 2, steps: 20, t0: 1.0}",
    "evaluation={episodes: 2, steps: 100, gif: false}",
    "game={map: variant_near_spawn, rules: paper}",  # food by the spawn: untrained agents eat some
]
"""Overrides (``ctma run --set`` syntax) that make every step of moonshot.yaml tiny: a few seconds a step."""

HAND_SET_KEYS = {
    "steps",
    "until",
    "follow_from",
    "keepers_until",
    "keeper_window",
    "window",
    "step",
    "dwell",
    "final_dwell",
    "hold_goal_until",
    "recall_at",
    "recall_dwell",
    "segments",
    "waypoints",
    "durations",
}
"""Fields that set a call's step, a window or a dwell by hand."""


def _keys(value: Any) -> set[str]:
    """Every mapping key anywhere in ``value``."""
    if isinstance(value, dict):
        return set(value) | {k for v in value.values() for k in _keys(v)}
    if isinstance(value, list):
        return {k for v in value for k in _keys(v)}
    return set()


def test_the_config_validates_and_sets_no_call_window_dwell_or_weight_by_hand() -> None:
    from ctma.pipeline.plan import make_plan

    config = load_config(PipelineConfig, CONFIG)
    plan = make_plan(config)  # what `ctma run` checks before step 1
    (leader,) = config.leaders
    assert (leader.id, leader.label, leader.params) == ("segment-policy", LEARNED, {})
    settings = plan.leaders[LEARNED]
    assert settings.episodes == 1024 and settings.generations == 15  # the budget, in sim episodes
    assert settings.team is not None and not _keys(settings.team.model_dump()) & HAND_SET_KEYS
    raw = yaml.safe_load(CONFIG.read_text())
    train = raw["strategist"]["train"]
    assert not _keys(train["handoff_followers"]) & HAND_SET_KEYS
    assert train["evaluation"]["score"] == {
        "lexicographic": [{"metric": "crossed", "at_least": 9.5}, {"metric": "apples_per_agent"}]
    }
    assert {leader for leader, _ in train["pairs"]} == {LEARNED}  # the team's result rests on the learned leader
    # The lesson's team is the strategist's `called` team: the same policies, views and rules.
    called = next(h for h in train["handoff_followers"] if h["name"] == "called")
    switch = settings.team.table[0].switch
    assert (called["first"], called["then"]) == ("harvester", "eater") == (settings.team.table[0].use, switch[0].use)
    assert [case.when.id for case in switch] == ["ate-in-zone", "not"]
    assert RuleRef.model_validate(switch[1].when.params["rule"]) == RuleRef.model_validate(called["follow_when"])


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("learned") / "run"
    Pipeline(load_config(PipelineConfig, CONFIG, TINY), path).run()
    return path


@pytest.mark.slow  # about 35 s on 2 shared cores: every step of the pipeline
def test_a_tiny_budget_runs_through_every_step_with_the_learned_leader(tiny_run: Path) -> None:
    leaders = json.loads((tiny_run / "steps" / "3_leaders" / "leaders.json").read_text())
    assert [(c["name"], c["id"]) for c in leaders] == [(LEARNED, "segment-policy")]
    assert set(leaders[0]["params"]) == {"policy"}  # what was learned; no call step, window or dwell
    step3 = json.loads((tiny_run / "steps" / "3_leaders" / "result.json").read_text())
    assert step3["leaders"][LEARNED]["training"]["generations"] == 1  # (6 - 2) // (2 x 2)
    choice = json.loads((tiny_run / "steps" / "4_strategist" / "result.json").read_text())["choice"]
    assert choice["leader"] == LEARNED
    rows = json.loads((tiny_run / "steps" / "5_evaluate" / "eval.json").read_text())
    assert f"CTMA team ({LEARNED}+{choice['follower']})" in rows and "temperature baseline" in rows


@pytest.mark.slow  # about a minute: 7 teams x 3 evaluation seeds
def test_the_comparison_plays_every_hand_set_leader_with_the_same_run_s_followers(tiny_run: Path) -> None:
    result = compare([tiny_run])  # refuses if the learned row does not reproduce the run's own evaluation
    choice = json.loads((tiny_run / "steps" / "4_strategist" / "result.json").read_text())["choice"]["follower"]
    teams = {LEARNED, *(f"{name}+{choice}" for name in COMPARISON_LEADERS), *(f"{a}+{b}" for a, b in HANDSET_PAIRS)}
    assert {row["team"] for row in result["rows"]} == teams
    assert len(result["rows"]) == len(teams) * EVALUATION_SEEDS
    assert any(row["apples_per_agent_mean"] > 0 for row in result["rows"])  # episodes that tell teams apart
    recorded = json.loads((tiny_run / "steps" / "5_evaluate" / "eval.json").read_text())
    own = recorded[f"CTMA team ({LEARNED}+{choice})"]
    first = next(r for r in result["rows"] if r["team"] == LEARNED and r["evaluation_seed"] == 0)
    assert (first["crossed_mean"], first["apples_per_agent_mean"]) == (
        own["crossed_mean"],
        own["apples_per_agent_mean"],
    )
    per_seed = {row["team"]: row for row in result["per_seed"]}
    for team, entry in result["comparisons"].items():
        if team == "best hand-set":
            continue
        theirs, ours = per_seed[team], per_seed[LEARNED]
        assert entry["apples_per_agent_mean"]["difference"] == pytest.approx(
            ours["apples_per_agent_mean"] - theirs["apples_per_agent_mean"]
        )
        assert entry["at_least_as_good"]["0"] == (tuple(ours["objective"]) >= tuple(theirs["objective"]))
        assert entry["crossed_mean"]["ci95"] is None  # one training seed: no interval


def test_the_objective_counts_crossed_up_to_9_5_then_apples() -> None:
    assert objective_key(9.6, 30.0) == objective_key(10.0, 30.0) > objective_key(9.4, 45.0)
    assert objective_key(9.9, 37.1) > objective_key(10.0, 36.7)
    assert objective_key(8.0, 10.0) > objective_key(7.0, 40.0)


def test_paired_differences_over_seeds_carry_bootstrap_intervals() -> None:
    def rows(team: str, values: list[tuple[float, float]]) -> list[dict[str, Any]]:
        return [
            {
                "seed": 100 + s,
                "team": team,
                "crossed_mean": c,
                "apples_per_agent_mean": a,
                "objective": list(objective_key(c, a)),
            }
            for s, (c, a) in enumerate(values)
        ]

    per_seed = [
        *rows(LEARNED, [(9.8, 38.0), (9.6, 37.5), (10.0, 39.0)]),
        *rows("T8+called", [(8.5, 13.0), (8.6, 12.0), (8.4, 14.0)]),
        *rows("keepers", [(9.9, 37.0), (9.7, 38.0), (9.9, 36.0)]),
    ]
    result = comparisons(per_seed)
    apples = result["T8+called"]["apples_per_agent_mean"]
    assert apples["difference"] == pytest.approx((25.0 + 25.5 + 25.0) / 3)
    low, high = apples["ci95"]
    assert 0 < low <= apples["difference"] <= high
    assert result["keepers"]["at_least_as_good"] == {"100": True, "101": False, "102": True}
    # The best hand-set team per seed by the objective: the keepers' call in every seed (T8 crosses < 9.5).
    assert result["best hand-set"]["teams"] == {"100": "keepers", "101": "keepers", "102": "keepers"}
    assert result["best hand-set"]["at_least_as_good"] == result["keepers"]["at_least_as_good"]


def test_the_committed_protocol_cost_is_the_config_s_budget_at_the_timed_rates() -> None:
    from protocol_cost import TRAINING_SEEDS, env_steps

    committed = json.loads((HERE / "protocol_cost.json").read_text())
    full = env_steps(yaml.safe_load(CONFIG.read_text()))
    # harvester 1000 x 500 + eater 3000 x 300; the leader's 1024 sim episodes and 4 scoring episodes x 500; member
    # trials 10 x 8 x 2 x 500, (16 + 5) variants' and (1 + 5) rehearsals' tables of 3 pairs x 8 x 500; baseline
    # 300 x 300 and 4 teams x 30 x 500; the comparison's trials and 7 teams x 3 seeds x 30 x 500.
    assert full == {
        "followers": 1_400_000,
        "leaders": 514_000,
        "strategist": 404_000,
        "evaluate": 150_000,
        "comparison": 395_000,
    }
    assert committed["protocol"]["env_steps_per_seed"] == full
    per_seed = committed["protocol"]["seconds_per_seed"]
    rates = committed["seconds_per_env_step"]
    assert all(per_seed[part] == pytest.approx(full[part] * rates[part]) for part in full)
    assert committed["protocol"]["core_hours"] == pytest.approx(sum(per_seed.values()) * len(TRAINING_SEEDS) / 3600)
