"""Harvest metrics: which pile a team's apples come from, checked against the ceiling's per-pile bounds and
teams whose harvest is known (docs/ceiling.md: the scripted planners reach their bounds exactly)."""

from __future__ import annotations

import numpy as np
import pytest

from ctma.eval.leader import evaluate_leader
from ctma.games.crossing.ceiling import ceiling
from ctma.games.crossing.config import NOOP, PAPER_CROSSED_REGION, CrossingConfig
from ctma.games.crossing.harvest import HarvestMetrics, in_region
from ctma.games.crossing.planners import HarvestPlanner
from ctma.games.crossing.scripted import FoodSeekingActor
from ctma.roles.leaders import NoLeader, TrajectoryLeader


def _planner_harvest(plan: str, episodes: int = 1) -> dict[str, np.ndarray]:
    """A scripted planner's episodes on food_d37 (500 steps), with harvest metrics."""
    config = CrossingConfig()
    planner = HarvestPlanner(config, plan=plan)  # type: ignore[arg-type]
    env = planner.env_factory(episodes, config)
    harvest = HarvestMetrics(episodes, config.num_agents)
    obs = env.reset(packed=True)
    for _ in range(config.episode_length):
        step = env.step(planner(obs), packed=True)
        harvest.update(step.events, env.apple_cells, env.apple_values)
        obs = step.observations
    return harvest.summary()


@pytest.mark.parametrize("plan, bound_plan", [("relay", "all_cross"), ("straight", "straight")])
def test_a_planner_that_reaches_its_bound_harvests_each_pile_to_its_bound(plan: str, bound_plan: str) -> None:
    bound = ceiling(plan=bound_plan)  # type: ignore[arg-type]
    harvest = _planner_harvest(plan)
    assert harvest["apples_home"].tolist() == [bound.near_total]  # relay: 93 at pile 1; straight: 3 in passing
    assert harvest["apples_across"].tolist() == [bound.far_total] == [367]
    # Once it is across, a team eating every apple on its regrowth schedule leaves few ripe apples standing:
    # the ones its later agents have not reached yet.
    assert 0 < harvest["ripe_across"][0] < 1.0
    assert 5 < harvest["agents_across"][0] <= 10


def test_a_team_that_never_crosses_has_no_harvest_across() -> None:
    config = CrossingConfig()
    harvest = HarvestMetrics(2, config.num_agents)
    result = evaluate_leader(NoLeader(), lambda n, s: FoodSeekingActor(seed=s), config, episodes=2, steps=150,
                             seed=1, on_step=harvest.observe)
    summary = harvest.summary()
    eaten = summary["apples_home"] + summary["apples_across"]
    assert eaten.tolist() == [a * config.num_agents for a in result["apples_per_agent"]]
    crossed_any = np.asarray(result["crossed"]) > 0
    assert np.array_equal(summary["apples_across"] > 0, crossed_any)
    assert np.isnan(summary["ripe_across"][~crossed_any]).all()


def test_evaluate_leader_hands_every_step_to_the_hook() -> None:
    config = CrossingConfig()
    seen: list[int] = []
    evaluate_leader(TrajectoryLeader(preset="T8"), lambda n, s: (lambda obs: np.full((n, 10), NOOP)), config,
                    episodes=1, steps=7, on_step=lambda sim, step: seen.append(step.frame))
    assert seen == list(range(7))


def test_a_standing_team_leaves_every_apple_ripe_and_counts_no_one_across() -> None:
    config = CrossingConfig()
    harvest = HarvestMetrics(1, config.num_agents)
    evaluate_leader(NoLeader(), lambda n, s: (lambda obs: np.full((n, 10), NOOP)), config, episodes=1,
                    steps=20, on_step=harvest.observe)
    summary = harvest.summary()
    assert summary["apples_home"].tolist() == summary["apples_across"].tolist() == [0.0]
    assert summary["agents_across"].tolist() == [0.0] and np.isnan(summary["ripe_across"]).all()


def test_region_membership_matches_the_crossed_metric() -> None:
    cells = np.array([[30, 0], [31, 0], [59, 16], [56, 6], [14, 5]])
    assert in_region(cells, PAPER_CROSSED_REGION).tolist() == [False, True, True, True, False]


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="num_envs and num_agents must be >= 1"):
        HarvestMetrics(0, 10)
    harvest = HarvestMetrics(2, 10)

    class Events:
        ate = np.zeros((1, 10), dtype=bool)
        position = np.zeros((1, 10, 2), dtype=np.int64)

    with pytest.raises(ValueError, match="events of shape"):
        harvest.update(Events(), np.zeros((16, 2)), np.ones((2, 16)))
    with pytest.raises(TypeError, match="need a sim with apple_cells and apple_values"):
        harvest.observe(object(), None)
