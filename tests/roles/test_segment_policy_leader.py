"""The ``segment-policy`` leader: a closed-loop policy that chooses its schedule's segments, learned by CEM in a
leader sim with the followers frozen (issue 28, point 1 and its bad input).

The setting: a 30x12 field, 4 zone-seeking followers, the rich pile (the goal, where eating counts as crossing)
in the east and a small pile in the west. Leading the team to the small pile crosses nobody; the learned policy
must cross more agents than the untrained policy and than policies drawn at random from the search box.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError
from ctma.eval.leader import evaluate_leader
from ctma.games.crossing.scripted import ZoneSeekingActor
from ctma.games.crossing.variants import VariantSpec, make_variant
from ctma.roles.base import Leader
from ctma.roles.leaders.segment_policy import (
    POLICY_BOUNDS,
    SegmentPolicyLeader,
    SegmentPolicyParams,
    SegmentPolicyTrainConfig,
    lexicographic_ranks,
    train_segment_policy,
)
from ctma.roles.world import Problem

BUDGET = {"episodes": 56, "population": 8, "episodes_per_candidate": 2, "final_episodes": 8}
"""Three generations of 8 candidates x 2 episodes, then 8 episodes of the learned policy: 56 sim episodes."""


def zone_seekers(num_envs: int, seed: int) -> ZoneSeekingActor:
    return ZoneSeekingActor(seed=seed)


def setting() -> tuple[object, tuple[int, int], tuple]:
    """The tiny Crossing: its game config, the goal corner and the crossed region (the rich pile)."""
    variant = make_variant(
        VariantSpec(
            kind="rich_pile",
            parameters={
                "place": "east",
                "radius": 1,
                "offset": (0, 0),
                "small_pile": (10, 5),
                "small_size": (3, 1),
                "width": 30,
                "height": 12,
            },
        )
    )
    x0, y0 = variant.rich_region[0]
    return variant.config(num_agents=4, episode_length=200), (x0 - 1, y0 - 1), variant.rich_region


def crossed(params: SegmentPolicyParams | dict, seed: int = 100, episodes: int = 16) -> float:
    """Mean agents crossed of a policy on episodes the training never played (seed 100 and up)."""
    game, goal, region = setting()
    leader = SegmentPolicyLeader(goal=goal, policy=dict(params) if isinstance(params, dict) else params.model_dump())
    return float(evaluate_leader(leader, zone_seekers, game, episodes, 200, region, seed=seed)["crossed_mean"])


@pytest.fixture(scope="module")
def trained() -> object:
    game, goal, _ = setting()
    return train_segment_policy(game, zone_seekers, BUDGET, {"goal": goal}, seed=0)


# ---------------------------------------------------------------------------------------------- what it sees


def test_its_candidates_are_the_goal_and_the_food_piles_of_the_map() -> None:
    game, goal, _ = setting()
    leader = SegmentPolicyLeader(goal=goal)
    leader.reset(Problem(goal=goal), num_envs=1, env_config=game)
    names = [t.name for t in leader.targets]
    assert names[0] == "goal" and len(names) == 2  # the rich pile is the goal's: only the small one is added
    small = leader.targets[1]
    assert small.apples == 3 and small.corner[0] <= 10 < small.corner[0] + 5  # the 3x1 pile at (10, 5)


def test_choosing_the_small_pile_crosses_nobody_and_the_goal_does() -> None:
    # The fact the learner must find: leading to the small pile is the worse choice.
    to_pile = crossed({"goal": -2.0})
    to_goal = crossed({"goal": 2.0})
    assert to_pile == 0.0 < to_goal


def test_a_segment_waits_for_its_followers_before_the_zone_moves_on() -> None:
    game, goal, _ = setting()
    leader = SegmentPolicyLeader(goal=goal, policy={"wait_fraction": 1.0, "near": 0, "patience": 1.0, "hop": 3})
    leader.reset(Problem(goal=goal), num_envs=1, env_config=game)
    first = leader.zone_array(0)
    away = np.full((1, 4, 2), 0)  # nobody in the zone: it holds
    for frame in range(1, 20):
        assert (leader.zone_array(frame, away) == first).all()
    (x, y, _, _) = first[0]
    inside = np.array([[[x + 1, y + 1], [x + 2, y + 2], [x, y], [x + 1, y]]])  # all four: the next hop
    moved = leader.zone_array(20, inside)
    assert moved[0, 0] > x and moved[0, 0] - x <= 3
    schedule = leader.schedule_taken(0)
    assert [s.at for s in schedule.segments] == [(x, y), tuple(moved[0, :2])]
    assert schedule.segments[0].steps == 20


# ---------------------------------------------------------------------------------------------- learning


def test_lexicographic_ranks_order_success_before_food() -> None:
    ranks = lexicographic_ranks(np.array([1.0, 2.0, 2.0, 0.0]), np.array([9.0, 0.5, 1.0, 20.0]))
    assert list(np.argsort(ranks)) == [3, 0, 1, 2]
    tied = lexicographic_ranks(np.array([1.0, 1.0]), np.array([3.0, 3.0]))
    assert tied[0] == tied[1]


def test_the_learned_policy_crosses_more_than_untrained_and_random_ones(trained: object) -> None:
    learned = crossed(trained.params)  # type: ignore[attr-defined]
    untrained = crossed(SegmentPolicyParams())
    rng = np.random.default_rng(7)
    random = [
        crossed(
            {
                name: (round(v) if name in ("near", "hop") else v)
                for name, v in ((n, rng.uniform(lo, hi)) for n, (lo, hi) in POLICY_BOUNDS.items())
            },
            episodes=8,
        )
        for _ in range(4)
    ]
    # Margin: at least one more agent crossed on average (of 4) than the untrained policy (1.5 on these 16
    # held-out episodes) and than the random policies' mean (1.4: each leads to the goal or to the small pile).
    # Seeds 0..4 of the search gave 2.7-3.8 crossed, 1.2-2.3 more than the untrained policy.
    assert learned >= untrained + 1.0
    assert learned >= float(np.mean(random)) + 1.0
    assert trained.episodes == 56  # type: ignore[attr-defined]  # the budget, all included


def test_training_is_deterministic_per_seed(trained: object) -> None:
    game, goal, _ = setting()
    again = train_segment_policy(game, zone_seekers, BUDGET, {"goal": goal}, seed=0)
    assert again.params == trained.params  # type: ignore[attr-defined]
    assert again.history == trained.history  # type: ignore[attr-defined]
    other = train_segment_policy(game, zone_seekers, BUDGET, {"goal": goal}, seed=1)
    assert other.params != trained.params  # type: ignore[attr-defined]


def test_state_dict_round_trip_plays_the_same_zones(trained: object) -> None:
    game, goal, _ = setting()
    leader = registry.make("leader", "segment-policy", goal=goal, policy=trained.params.model_dump())  # type: ignore[attr-defined]
    restored = Leader.from_state_dict(leader.state_dict())
    assert isinstance(restored, SegmentPolicyLeader) and restored.config == leader.config
    a = evaluate_leader(leader, zone_seekers, game, 4, 200, setting()[2], seed=3)
    b = evaluate_leader(restored, zone_seekers, game, 4, 200, setting()[2], seed=3)
    assert a == b
    population = SegmentPolicyLeader.population([SegmentPolicyParams(), trained.params], goal=goal)  # type: ignore[attr-defined]
    back = Leader.from_state_dict(population.state_dict())
    assert isinstance(back, SegmentPolicyLeader) and back.members == population.members


# ---------------------------------------------------------------------------------------------- bad input


def test_a_target_off_the_map_is_refused_in_one_line_before_training() -> None:
    game, goal, _ = setting()
    with pytest.raises(ConfigError) as error:
        train_segment_policy(game, zone_seekers, BUDGET, {"goal": goal, "targets": {"far": [40, 2]}})
    message = str(error.value)
    assert "\n" not in message and "'far'" in message and "off the 30x12 map" in message
    assert "x in 0..25" in message
    with pytest.raises(ConfigError, match=r"size \(40, 5\) does not fit the 30x12 map"):
        SegmentPolicyLeader(size=(40, 5)).check_game(game)


def cut_off(game: object) -> object:
    """``game`` with a wall across the map at x = 15: the rich pile and the goal in the east are cut off from
    the spawn and the small pile in the west."""
    width, height = game.grid.width, game.grid.height  # type: ignore[attr-defined]
    walls = np.asarray(game.grid.walls).copy()  # type: ignore[attr-defined]
    walls[15, :] = True
    apples = game.grid.apples  # type: ignore[attr-defined]
    rows = [
        "".join("#" if walls[x, y] else ("O" if apples[x, y] else ".") for x in range(width)) for y in range(height)
    ]
    return type(game)(**{**game.model_dump(), "map": "\n".join(rows)})  # type: ignore[attr-defined]


def test_a_target_walls_cut_off_from_the_spawn_is_refused() -> None:
    game, goal, _ = setting()
    cut = cut_off(game)
    with pytest.raises(ConfigError) as error:
        SegmentPolicyLeader(goal=goal).check_game(cut)
    assert "\n" not in str(error.value) and "no path for the zone from the spawn to target 'goal'" in str(error.value)
    with pytest.raises(ConfigError, match="no path .* target 'east'"):
        train_segment_policy(cut, zone_seekers, BUDGET, {"goal": (2, 2), "targets": {"east": [20, 2]}})


def test_a_pile_walls_cut_off_is_no_candidate() -> None:
    # The piles are the leader's own reading of the map: one it cannot lead to is left out, not refused.
    game, _, _ = setting()
    leader = SegmentPolicyLeader(goal=(2, 2))
    leader.reset(Problem(goal=(2, 2)), num_envs=1, env_config=cut_off(game))
    assert [t.name for t in leader.targets] == ["goal", "pile_2"]  # the rich pile (pile_1) lies beyond the wall
    assert all(t.corner[0] + 5 <= 15 for t in leader.targets)


def test_a_budget_that_pays_for_no_generation_is_refused() -> None:
    with pytest.raises(ValueError, match="episodes 20 pays for no generation.*allowed: episodes >= 24"):
        SegmentPolicyTrainConfig(episodes=20, population=8, episodes_per_candidate=2, final_episodes=8)


# ---------------------------------------------------------------------------------------------- the pipeline


def test_the_pipeline_trains_it_in_step_3(tmp_path: Path) -> None:
    from ctma.commands.demo import demo_config_path
    from ctma.config import load_config
    from ctma.pipeline import Pipeline, PipelineConfig
    from tests.test_pipeline import TINY

    train = "{episodes: 6, population: 2, episodes_per_candidate: 1, final_episodes: 2, steps: 50}"
    config = load_config(
        PipelineConfig, demo_config_path(), [*TINY, f"leaders.3={{id: segment-policy, name: learned, train: {train}}}"]
    )
    results = Pipeline(config, tmp_path / "run").run(stop_after="leaders")
    learned = results["leaders"].leaders["learned"]
    assert learned.training is not None and learned.training.generations == 2
    assert learned.training.method.startswith("CEM")
    pipeline = Pipeline(config, tmp_path / "run")
    stored = pipeline.result("leaders")
    assert stored.leaders["learned"].training == learned.training
    entry = json.loads((pipeline.step_dir("leaders") / "leaders.json").read_text())[3]
    assert entry["id"] == "segment-policy" and set(entry["params"]["policy"]) == set(POLICY_BOUNDS)
    rebuilt = registry.make("leader", "segment-policy", **entry["params"])
    assert rebuilt.config.policy == SegmentPolicyParams(**entry["params"]["policy"])
    off_map = f"leaders.3={{id: segment-policy, name: learned, params: {{targets: {{t: [70, 0]}}}}, train: {train}}}"
    bad = load_config(PipelineConfig, demo_config_path(), [*TINY, off_map])
    with pytest.raises(
        ConfigError, match=r"^leaders\.3: leader 'learned': segment-policy: target 't' .* off the 60x20"
    ):
        Pipeline(bad, tmp_path / "bad")  # refused before step 1
    assert not (tmp_path / "bad").exists()


def test_the_cost_table_is_the_committed_results() -> None:
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "examples" / "learned_leader" / "cost.py"
    spec = importlib.util.spec_from_file_location("learned_leader_cost", path)
    assert spec is not None and spec.loader is not None
    cost = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cost)
    data = json.loads(cost.RESULTS.read_text())
    assert (
        data["episodes"]
        == SegmentPolicyTrainConfig(**data["budget"]).episodes
        == sum(
            [
                data["generations"] * data["budget"]["population"] * data["budget"]["episodes_per_candidate"],
                data["budget"]["final_episodes"],
            ]
        )
    )
    readme = cost.README.read_text()
    assert f"<!-- cost: begin -->\n{cost.readme_table(data)}\n<!-- cost: end -->" in readme, (
        "examples/learned_leader/README.md differs from cost.json: run examples/learned_leader/cost.py --readme"
    )
