"""The ceiling (ctma.games.crossing.ceiling) against hand-counted cases and the real engine, the scripted planners, and
the published page docs/ceiling.md against the committed docs/results/ceiling.json."""

from __future__ import annotations

import importlib.util
import itertools
import json
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from ctma.eval.protocol import EvalProtocolConfig, evaluate
from ctma.games.crossing.ceiling import (
    PLANS,
    ceiling,
    max_eats,
    max_weight_assignment,
    merge_intervals,
    plan_windows,
    regrowth_period,
    tag_out_duration,
)
from ctma.games.crossing.ceiling_report import build_bounds, ceiling_table
from ctma.games.crossing.config import LASER, NOOP, STEP_LEFT, STEP_RIGHT, CrossingConfig
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.planners import HarvestPlanner
from ctma.games.crossing.scripted import RandomActor, ZoneSeekingActor

ROOT = Path(__file__).resolve().parents[2]


def _tiny(text: str, spawns: list[tuple[int, int]], **fields: object) -> CrossingConfig:
    return CrossingConfig(map=text, num_agents=len(spawns), spawn_points=spawns, **fields)


def _play(config: CrossingConfig, plan: list[list[int]], steps: int) -> int:
    """Apples eaten by a fixed action plan (one list per step, one action per agent; NOOP after its end)."""
    env = CrossingVecEnv(1, config=config)
    env.reset()
    apples = 0
    for t in range(steps):
        actions = plan[t] if t < len(plan) else [NOOP] * config.num_agents
        apples += int(env.step(np.array([actions])).events.ate.sum())
    return apples


# ---------------------------------------------------------------------- counting


def test_max_eats_counts_period_spaced_steps_greedily() -> None:
    assert max_eats([(0, 499)], 16) == 32  # 0, 16, ..., 496
    assert max_eats([(50, 499)], 16) == 29  # 50 .. 498
    assert max_eats([(52, 499)], 16) == 28
    assert max_eats([(9, 9), (84, 499)], 16) == 1 + 26
    assert max_eats([(0, 3), (10, 12)], 5) == 2  # 0, then 10 (5 is in no interval)
    assert max_eats([(0, 10)], 1, first=4) == 7
    assert max_eats([], 16) == 0
    with pytest.raises(ValueError, match="period"):
        max_eats([(0, 1)], 0)


def test_merge_intervals_joins_overlapping_and_adjacent_ranges() -> None:
    assert merge_intervals([(5, 9), (0, 2), (3, 4), (12, 11), (8, 20)]) == [(0, 20)]
    assert merge_intervals([(0, 1), (3, 4)]) == [(0, 1), (3, 4)]


def test_the_period_is_the_regrowth_plus_one_as_the_engine_regrows() -> None:
    config = _tiny(".O\n", [(0, 0)], episode_length=40)
    assert regrowth_period(config) == 16
    env = CrossingVecEnv(1, config=config)
    env.reset()
    eaten = [t for t in range(40) if env.step(np.array([[STEP_RIGHT if t == 0 else NOOP]])).events.ate[0, 0]]
    assert eaten == [0, 16, 32]


@pytest.mark.parametrize("shape", [(1, 1), (2, 3), (3, 3), (3, 5), (4, 4)])
def test_max_weight_assignment_matches_brute_force(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    for _ in range(20):
        weight = rng.integers(0, 10, size=shape).astype(float)
        weight[rng.random(shape) < 0.2] = -np.inf
        weight[:, 0] = 0.0  # column 0 is always allowed, so some assignments are feasible ...
        if shape[0] > 1:
            weight[np.arange(shape[0]), np.arange(shape[0])] = 0.0  # ... in fact the diagonal one
        best = max(
            sum(weight[i, c] for i, c in enumerate(cols))
            for cols in itertools.permutations(range(shape[1]), shape[0])
        )
        cols = max_weight_assignment(weight)
        assert len(set(cols)) == shape[0]
        assert sum(weight[i, c] for i, c in enumerate(cols)) == best


def test_max_weight_assignment_rejects_more_rows_than_columns() -> None:
    with pytest.raises(ValueError, match="columns"):
        max_weight_assignment(np.zeros((3, 2)))


# ---------------------------------------------------------------------- tiny maps, counted by hand


def test_one_apple_one_agent_bound_equals_what_the_engine_allows() -> None:
    config = _tiny(".O\n", [(0, 0)])
    bound = ceiling(config, "free", steps=40)
    assert bound.total == 3  # steps 0, 16, 32
    assert _play(config, [[STEP_RIGHT]], 40) == 3


def test_first_eats_compete_for_one_agent_and_the_bound_sees_it() -> None:
    # Two apples one step either side of the agent, 17 steps: first eaten at step 0 an apple is worth 2 (0, 16),
    # at any later step 1. Per cell both could be first eaten at step 0 (4); one agent eats one apple per step.
    config = _tiny("O.O\n", [(1, 0)])
    bound = ceiling(config, "free", steps=17)
    assert bound.simple_total == 4
    assert bound.total == 3
    # Reaching it: west at step 0, east over two steps (eats at step 2), back west by step 16.
    plan = [[STEP_LEFT], [STEP_RIGHT], [STEP_RIGHT], [STEP_LEFT], [STEP_LEFT]]
    assert _play(config, plan, 17) == 3


def _exact_optimum(config: CrossingConfig, steps: int) -> int:
    """The most apples one agent can eat, by exhaustive search over the engine's states.

    One agent cannot tag itself and rotations only rename its moves, so its four moves and NOOP (facing UP, a
    move action is a world direction) reach every state: the search is exact.
    """
    import copy

    env = CrossingVecEnv(1, config=config)
    env.reset()
    layer = {b"": (env, 0)}
    for _ in range(steps):
        following: dict[bytes, tuple[CrossingVecEnv, int]] = {}
        for state, eaten in layer.values():
            for action in (0, 1, 2, 3, NOOP):
                child = copy.deepcopy(state)
                ate = int(child.step(np.array([[action]])).events.ate.sum())
                key = child.positions.tobytes() + child.apple_values.tobytes()
                if key not in following or following[key][1] < eaten + ate:
                    following[key] = (child, eaten + ate)
        layer = following
    return max(eaten for _, eaten in layer.values())


@pytest.mark.parametrize(
    "text, spawn, steps, regrowth",
    [(".O.OO\n", (0, 0), 14, 3), ("O..\n.O.\n..O\n", (2, 0), 12, 4)],
    ids=["row", "diagonal"],
)
def test_the_bound_is_at_least_the_exact_optimum_of_one_agent(
    text: str, spawn: tuple[int, int], steps: int, regrowth: int
) -> None:
    config = _tiny(text, [spawn], apple_regrowth_steps=regrowth)
    optimum = _exact_optimum(config, steps)
    bound = ceiling(config, "free", steps)
    assert bound.total >= optimum
    assert bound.simple_total >= bound.total


def test_capacity_binds_when_apples_regrow_every_step() -> None:
    # Regrowth 0 (period 1): per cell 5 + 5 + 4 apples in 5 steps, but one agent eats at most 5.
    config = _tiny("OOO\n", [(0, 0)], apple_regrowth_steps=0)
    bound = ceiling(config, "free", steps=5)
    assert bound.capacity == 5 and bound.total == 5
    assert _play(config, [], 5) == 5  # standing still on its apple


def test_tag_out_duration_matches_the_engines_respawn() -> None:
    for rules, expected in (("paper", 24), ("clean", 25)):
        config = _tiny("....\n....\n....\n", [(0, 0), (0, 2)], rules=rules)
        assert tag_out_duration(config) == expected
        env = CrossingVecEnv(1, config=config)
        env.reset()
        step = env.step(np.array([[NOOP, LASER]]))  # agent 1 faces up: its beam covers (0, 0)
        assert step.events.tagged[0, 0]
        back = next(t for t in range(1, 40) if (env.step(np.array([[NOOP, NOOP]])).events.position[0, 0] >= 0).all())
        # Back on its spawn after step `expected`: in play (on the map) during step expected + 1.
        assert back == expected + 1


# ---------------------------------------------------------------------- food_d37


def test_food_d37_bounds_are_the_hand_counts() -> None:
    free = ceiling(plan="free")
    # Pile 1: first eats by step 19 are worth floor((499 - f) / 16) + 1 = 31 each; pile 2: only agents 9 (steps
    # 50, 51) and 8 (step 51) can make first eats worth 29, the other ten are worth 28.
    assert free.near_total == 3 * 31
    assert free.far_total == 3 * 29 + 10 * 28
    assert (free.total, free.per_agent) == (460, 46.0)
    assert free.simple_total == 3 * 31 + 5 * 29 + 8 * 28
    straight = ceiling(plan="straight")
    assert (straight.near_total, straight.total) == (3, 370)
    assert ceiling(plan="straight_return").total == 448
    assert ceiling(plan="all_cross").total == 460


def test_plan_windows_follow_the_plans() -> None:
    config = CrossingConfig()
    cells = config.grid.apple_cells
    near = cells.index((14, 5))
    straight = plan_windows(config, "straight", 500)
    assert straight[9][near] == [(9, 9)]  # agent 9 passes (14, 5) in step 9 and never comes back
    free = plan_windows(config, "free", 500)
    assert free[0][near] == [(18, 499)]
    crossing = plan_windows(config, "all_cross", 500)
    assert crossing[0][near] == [(18, 499)]  # stay until it must leave, or come back: every step is possible
    with pytest.raises(ValueError, match="allowed: free"):
        plan_windows(config, "teleport", 500)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="steps"):
        ceiling(plan="free", steps=0)
    with pytest.raises(ValueError, match="no apple lies in the crossed region"):
        ceiling(_tiny(".O\n", [(0, 0)]), "straight", steps=10)


def test_bounds_grow_with_the_episode_and_shrink_with_the_plan() -> None:
    totals = {plan: ceiling(plan=plan).total for plan in PLANS}
    assert totals["straight"] <= totals["straight_return"] <= totals["all_cross"] <= totals["free"]
    assert ceiling(plan="free", steps=600).total > totals["free"]


@pytest.mark.parametrize(
    "actor",
    [RandomActor(seed=3), ZoneSeekingActor(seed=3, explore=0.2)],
    ids=["random", "zone_seeking"],
)
def test_no_scripted_team_exceeds_the_free_bound(actor: object) -> None:
    report = evaluate(actor, CrossingConfig(), EvalProtocolConfig.baseline(episodes=4, seed=1), factory=False)
    assert max(report.cases[0].apples_per_agent) <= ceiling(plan="free").per_agent


@pytest.mark.parametrize("plan, bound_plan", [("straight", "straight"), ("relay", "all_cross")])
def test_planners_approach_but_never_exceed_their_plans_bound(plan: str, bound_plan: str) -> None:
    planner = HarvestPlanner(plan=plan)  # type: ignore[arg-type]
    report = evaluate(planner.actor_factory, CrossingConfig(), EvalProtocolConfig.baseline(episodes=2),
                      env_factory=planner.env_factory, factory=True)
    case = report.cases[0]
    bound = ceiling(plan=bound_plan).per_agent  # type: ignore[arg-type]
    assert max(case.apples_per_agent) <= bound <= ceiling(plan="free").per_agent
    assert min(case.apples_per_agent) == bound  # on food_d37 both planners reach their bounds exactly
    assert case.crossed == [10, 10]  # the relay's keeper and returner both eat at pile 2 too


@pytest.mark.parametrize(
    "fields, steps",
    [({"rules": "clean"}, 500), ({}, 300), ({}, 600), ({"apple_regrowth_steps": 7}, 500), ({"num_agents": 4}, 500)],
    ids=["clean", "300_steps", "600_steps", "regrowth_7", "4_agents"],
)
def test_planners_stay_near_their_bounds_in_other_settings(fields: dict, steps: int) -> None:
    config = CrossingConfig(**fields)
    for plan, bound_plan in (("straight", "straight"), ("relay", "all_cross")):
        planner = HarvestPlanner(config, plan=plan)  # type: ignore[arg-type]
        case = evaluate(planner.actor_factory, config, EvalProtocolConfig.baseline(episodes=1, steps=steps),
                        env_factory=planner.env_factory, factory=True).cases[0]
        eaten = case.apples_per_agent_mean * config.num_agents
        bound = ceiling(config, bound_plan, steps).total  # type: ignore[arg-type]
        assert 0.99 * bound <= eaten <= bound, (plan, eaten, bound)
        assert case.crossed_mean == config.num_agents


def test_relay_planner_on_a_tiny_two_pile_map() -> None:
    text = "O.........O\n...........\n"
    config = _tiny(text, [(0, 1), (1, 1)], episode_length=60)
    region = ((6, 0), (5, 2))
    planner = HarvestPlanner(config, plan="relay", crossed_region=region)
    env = planner.env_factory(1, config)
    obs = env.reset(packed=True)
    crossed = np.zeros(2, dtype=bool)
    apples = 0
    for _ in range(60):
        step = env.step(planner(obs), packed=True)
        obs = step.observations
        crossed |= step.events.ate[0] & (step.events.position[0, :, 0] >= 6)
        apples += int(step.events.ate.sum())
    assert crossed.all()
    assert apples <= ceiling(config, "all_cross", crossed_region=region).total


def test_planner_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="allowed: straight, relay"):
        HarvestPlanner(plan="teleport")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="crossed region"):
        HarvestPlanner(_tiny(".O\n", [(0, 0)]))
    with pytest.raises(ValueError, match="different agents"):
        HarvestPlanner(keeper=3, returner=3)
    with pytest.raises(ValueError, match="num_agents"):
        HarvestPlanner().env_factory(1, CrossingConfig(num_agents=4))
    with pytest.raises(RuntimeError, match="env_factory"):
        HarvestPlanner()(np.zeros((1, 10, 10, 20), dtype=np.uint8))


# ---------------------------------------------------------------------- the published page


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("ceiling_script", ROOT / "scripts" / "ceiling.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _committed() -> dict:
    return json.loads((ROOT / "docs" / "results" / "ceiling.json").read_text())


def test_the_pages_table_is_what_the_committed_results_produce() -> None:
    text = (ROOT / "docs" / "ceiling.md").read_text()
    assert _script().render_page(text, _committed()) == text, "run python scripts/ceiling.py"


def test_a_hand_edited_figure_in_the_page_is_caught() -> None:
    text = (ROOT / "docs" / "ceiling.md").read_text()
    table = ceiling_table(_committed())
    assert table in text
    edited = text.replace(table, table.replace("| 46.0 |", "| 47.0 |", 1))
    assert edited != text
    assert _script().render_page(edited, _committed()) != edited


def test_the_committed_bounds_are_what_the_code_derives() -> None:
    assert _committed()["bounds"] == json.loads(json.dumps(build_bounds()))


def test_the_committed_planner_figures_are_what_the_planners_eat() -> None:
    # The game and the planners have no randomness: one episode gives the 30-episode means.
    from ctma.games.crossing.ceiling_report import evaluate_planner

    for plan, committed in _committed()["planners"].items():
        run = evaluate_planner(plan, episodes=1, seed=committed["seed"])
        assert run["apples_per_agent_mean"] == committed["apples_per_agent_mean"]
        assert run["crossed_mean"] == committed["crossed_mean"]
