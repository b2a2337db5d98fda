"""The strategist: favourability perception, features, the master policy, candidate sets and the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError, build
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import FOOD, WALL
from ctma.games.crossing.scripted import FoodSeekingActor
from ctma.games.crossing.strategist import (
    EvaluationSettings,
    MasterPolicyStrategist,
    PayoffTable,
    StrategistReport,
    payoff_table,
    report_on,
    train_strategist,
)
from ctma.games.crossing.variants import VariantSpec, make_variant
from ctma.roles.base import PolicyChoice
from ctma.roles.leaders import FeedbackLeader, TrajectoryLeader, evaluate_leader
from ctma.roles.strategist import (
    FEATURE_NAMES,
    CandidateSetConfig,
    FixedStrategist,
    MasterPolicy,
    MasterPolicyConfig,
    PerceivedProblem,
    default_candidates,
    lexicographic,
    pair_name,
    perceive,
)
from ctma.roles.world import Problem, WorldModel, favourability, goal
from ctma.testing import crafted_payoffs

PAPER = CrossingConfig()


def full_world_model(config: CrossingConfig) -> WorldModel:
    """A world model that has seen every cell of the map and its border ring."""
    grid = config.grid
    model = WorldModel(config.spawns, source="test")
    cells = [(x, y) for x in range(-1, grid.width + 1) for y in range(-1, grid.height + 1)]
    bits = []
    for x, y in cells:
        on_map = grid.inside(x, y)
        bits.append((FOOD if on_map and grid.apples[x, y] else 0) | (WALL if not on_map or grid.walls[x, y] else 0))
    model.record(np.array(cells), np.array(bits), frame=0)
    return model


# ---------------------------------------------------------------------------------------------- perception


def test_favourability_goal_on_food_d37_is_54_4() -> None:
    fav = favourability(PAPER.grid.apples)
    assert goal(fav) == (54, 4) and fav[54, 4] == 13
    assert fav[59, 19] == 0 and fav[58, 6] == 1  # windows truncated at the edge
    for source in (PAPER, "food_d37", make_variant("food_d37"), full_world_model(PAPER)):
        problem = perceive(source)
        assert problem.goal == (54, 4) and problem.goal_zone == ((54, 4), (5, 5)) and problem.food_in_goal == 13


def test_features_tell_problems_apart() -> None:
    paper = perceive(PAPER).features
    assert paper["goal_food"] == pytest.approx(13 / 25) and paper["spawn_food"] == pytest.approx(3 / 25)
    assert paper["walls_between"] == 0.0 and paper["detour"] == 0.0
    near = perceive(make_variant("near_spawn")).features
    assert near["food_gain"] == pytest.approx(0.0) and near["path_length"] < 0.2
    barrier = perceive(make_variant("barrier_east")).features
    assert barrier["walls_between"] == 1.0
    walled = perceive(make_variant("walled_south_east")).features
    assert walled["goal_enclosure"] > 0.2 and walled["detour"] > 0.0
    vector = perceive(PAPER).feature_vector()
    assert vector.shape == (len(FEATURE_NAMES),)


def test_perceiving_a_map_without_food_gives_no_goal() -> None:
    empty = "\n".join(["." * 30] * 12) + "\n"
    problem = perceive(empty)
    assert problem.goal is None and problem.goal_zone is None and problem.features["total_food"] == 0.0


# ---------------------------------------------------------------------------------------------- master policy


def rule(x: np.ndarray) -> int:
    """The known-best pair of a crafted problem: 0 when x0 > 0, else 1 when x1 > 0, else 2."""
    return 0 if x[0] > 0 else (1 if x[1] > 0 else 2)


@pytest.mark.parametrize("objective", ["cross_entropy", "expected_score"])
def test_master_policy_learns_a_crafted_payoff_table_and_generalises(objective: str) -> None:
    rng = np.random.default_rng(0)
    train_x = rng.uniform(-1, 1, size=(60, 2))
    test_x = rng.uniform(-1, 1, size=(200, 2))
    train_x, test_x = train_x[np.abs(train_x).min(axis=1) > 0.05], test_x[np.abs(test_x).min(axis=1) > 0.1]
    scores = crafted_payoffs(train_x, rule, 3, seed=1)
    policy = MasterPolicy(["a", "b", "c"], ["x0", "x1"], MasterPolicyConfig(objective=objective))
    stats = policy.fit(train_x, scores)
    assert stats["accuracy"] >= 0.95
    held_out = np.mean(policy.choose(test_x) == np.array([rule(x) for x in test_x]))
    assert held_out >= 0.9
    clone = MasterPolicy.from_dict(json.loads(json.dumps(policy.to_dict())))
    assert np.array_equal(clone.choose(test_x), policy.choose(test_x))


def test_an_unnormalised_master_policy_weighs_variants_by_how_much_their_choice_matters() -> None:
    # Ten variants the features cannot tell apart: on nine, pair a is better by 0.1; on one, b is better by 5.
    features = np.zeros((10, 1))
    scores = np.array([[1.0, 0.9]] * 9 + [[0.0, 5.0]])
    normalised = MasterPolicy(["a", "b"], ["x"], MasterPolicyConfig(objective="expected_score"))
    normalised.fit(features, scores)
    assert normalised.choose(features[:1]).tolist() == [0]  # each variant counts the same: a wins 9 of 10
    weighted = MasterPolicy(["a", "b"], ["x"], MasterPolicyConfig(objective="expected_score", normalise=False))
    weighted.fit(features, scores)
    assert weighted.choose(features[:1]).tolist() == [1]  # b's total is higher: 13.1 against 9.0
    with pytest.raises(ConfigError, match="normalise=false needs objective=expected_score"):
        build(MasterPolicyConfig, {"normalise": False})


def test_master_policy_with_ties_prefers_a_best_pair() -> None:
    features = np.array([[0.0], [1.0]])
    scores = np.array([[1.0, 1.0, 0.0], [0.0, 0.5, 0.5]])  # pair 1 is (one of) the best everywhere
    policy = MasterPolicy(["a", "b", "c"], ["x"])
    policy.fit(features, scores)
    assert policy.choose(features).tolist() == [1, 1] or policy.fit(features, scores)["accuracy"] == 1.0


def crafted_table(features: np.ndarray, pairs: list[str], seed: int) -> PayoffTable:
    scores = crafted_payoffs(
        features, lambda x: 0 if x[FEATURE_NAMES.index("food_gain")] > 0.2 else 1, len(pairs), seed=seed
    )
    zeros = np.zeros_like(scores).tolist()
    return PayoffTable(
        variants=[f"v{i}" for i in range(len(features))],
        pairs=pairs,
        scores=scores.tolist(),
        crossed=zeros,
        apples_per_agent=zeros,
        features=features.tolist(),
    )


def test_strategist_fits_crafted_tables_and_reports_against_fixed_choices() -> None:
    candidates = CandidateSetConfig(
        leaders=[{"name": "feedback", "id": "feedback"}, {"name": "none", "id": "none"}],
        followers=[{"name": "zone", "id": "zone-seeking"}, {"name": "food", "id": "food-seeking"}],
        pairs=[("feedback", "zone"), ("none", "food"), ("none", "zone")],
    )
    strategist = MasterPolicyStrategist(candidates=candidates)
    pairs = ["feedback+zone", "none+food", "none+zone"]
    rng = np.random.default_rng(2)
    train = crafted_table(rng.uniform(0, 0.5, size=(60, len(FEATURE_NAMES))), pairs, seed=3)
    test = crafted_table(rng.uniform(0, 0.5, size=(20, len(FEATURE_NAMES))), pairs, seed=4)
    fit = strategist.fit(train)
    assert fit["accuracy"] >= 0.9
    report = report_on(strategist, train, test, fit)
    assert report.ratio >= 0.93 and report.ratio > report.best_fixed_ratio  # 9 of 10 features are noise
    S = test.score_array()
    assert report.oracle_score == pytest.approx(S.max(axis=1).mean())
    assert report.fixed_scores["none+food"] == pytest.approx(S[:, 1].mean())
    # The perceived food_d37 (a large gain from the trip) gets the feedback team.
    assert strategist.choose(perceive(PAPER)) == PolicyChoice("feedback", "zone")
    assert "strategist" in report.to_markdown()
    assert StrategistReport.model_validate(json.loads(report.to_json())).ratio == report.ratio
    # The trained strategist round-trips through its config.
    clone = MasterPolicyStrategist(json.loads(json.dumps(strategist.state_dict()))["config"])
    assert clone.choose(perceive(PAPER)) == strategist.choose(perceive(PAPER))


def test_a_strategist_fits_the_scores_or_the_ranks_of_a_lexicographic_objective_as_its_config_says() -> None:
    candidates = CandidateSetConfig(
        leaders=[{"name": "none", "id": "none"}],
        followers=[{"name": "zone", "id": "zone-seeking"}, {"name": "food", "id": "food-seeking"}],
        pairs=[("none", "zone"), ("none", "food")],
    )
    # Variants the features cannot tell apart: on nine `none+zone` crosses 0.1 more, on one `none+food` 5 more.
    crossed = [[1.0, 0.9]] * 9 + [[0.0, 5.0]]
    table = PayoffTable(
        variants=[f"v{i}" for i in range(10)],
        pairs=["none+zone", "none+food"],
        scores=crossed,
        crossed=crossed,
        apples_per_agent=[[0.0, 0.0]] * 10,
        features=[[0.0] * len(FEATURE_NAMES)] * 10,
    )
    order = lexicographic("crossed", "apples_per_agent")
    chosen = {}
    for targets in ("rank", "score"):
        strategist = MasterPolicyStrategist(candidates=candidates)
        config = MasterPolicyConfig(targets=targets, objective="expected_score", normalise=False)
        strategist.fit(table, config, order)
        chosen[targets] = pair_name(strategist.choose(perceive(PAPER)))
    assert chosen == {"rank": "none+zone", "score": "none+food"}  # ranks: 9 of 10; scores: 13.1 against 9.0


def test_train_strategist_end_to_end_on_tiny_variants() -> None:
    def tiny(place: str, seed: int):
        return make_variant(
            VariantSpec(
                kind="rich_pile",
                parameters={
                    "place": place,
                    "radius": 1,
                    "small_pile": (10, 6),
                    "small_size": (3, 1),
                    "width": 30,
                    "height": 12,
                },
                seed=seed,
            )
        )

    candidates = CandidateSetConfig(
        leaders=[{"name": "feedback", "id": "feedback"}, {"name": "none", "id": "none"}],
        followers=[{"name": "zone", "id": "zone-seeking"}, {"name": "food", "id": "food-seeking"}],
        pairs=[("feedback", "zone"), ("none", "food")],
    )
    train = [tiny("east", 1), tiny("near_spawn", 2), tiny("north_east", 3)]
    test = [tiny("south_east", 4), tiny("near_spawn", 5)]
    settings = {"evaluation": {"episodes": 2, "steps": 120, "game": {"num_agents": 4}}, "seed": 7}
    strategist, report = train_strategist(train, test, candidates, settings)
    assert report.train.score_array().shape == (3, 2) and len(report.outcomes) == 2
    assert 0.0 <= report.ratio <= 1.0 + 1e-9
    again = train_strategist(train, test, candidates, settings)[1]
    assert again.model_dump() == report.model_dump()  # same seeds, same report
    problem = perceive(test[0])
    leader, actor = strategist.team(strategist.choose(problem), problem, test[0].config(num_agents=4), num_envs=2)
    assert leader.num_envs == 2 and callable(actor)


def test_payoff_table_scores_match_evaluate_leader() -> None:
    variant = make_variant("food_d37")
    candidates = CandidateSetConfig(
        leaders=[{"name": "t8", "id": "paper-T8"}], followers=[{"name": "zone", "id": "zone-seeking"}]
    )
    settings = EvaluationSettings(episodes=2, steps=100)
    table = payoff_table([variant], candidates, settings, seed=0)
    assert table.pairs == ["t8+zone"] and table.variants == ["food_d37"]
    assert table.features[0] == perceive(variant).feature_vector().tolist()
    assert len(table.scores) == 1 and np.isfinite(table.scores[0][0])


# ---------------------------------------------------------------------------------------------- candidates
# and errors


def test_default_candidates_and_fixed_strategist() -> None:
    candidates = default_candidates({"goal": (1, 1), "advance_fraction": 0.4})
    names = [f"{c.leader_id}+{c.follower_id}" for c in candidates.pair_list()]
    assert "feedback+zone-seeking" in names and "none+food-seeking" in names
    assert candidates.leader("feedback").params == {"advance_fraction": 0.4}  # the goal is the problem's
    fixed = registry.make("strategist", "fixed", fixed_pair=("feedback", "zone-seeking"))
    assert isinstance(fixed, FixedStrategist)
    problem = fixed.perceive(PAPER)
    choice = fixed.choose(problem)
    assert choice == PolicyChoice("feedback", "zone-seeking")
    leader, actor = fixed.team(choice, problem, PAPER, num_envs=3)
    assert isinstance(leader, FeedbackLeader) and leader.goal == (54, 4)
    assert isinstance(registry.make("strategist", "master-policy"), MasterPolicyStrategist)


def test_food_seeking_actor_ignores_zones_and_is_deterministic() -> None:
    leader = TrajectoryLeader(preset="T8")
    first = evaluate_leader(leader, lambda n, s: FoodSeekingActor(seed=s), PAPER, episodes=3, steps=150, seed=1)
    again = evaluate_leader(leader, lambda n, s: FoodSeekingActor(seed=s), PAPER, episodes=3, steps=150, seed=1)
    assert first == again and first["apples_per_agent_mean"] > 0
    assert first["crossed_mean"] <= 2  # it stays by the first pile: the local optimum


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(ConfigError, match="unknown leader id 'wizard'"):
        build(
            CandidateSetConfig,
            {"leaders": [{"name": "w", "id": "wizard"}], "followers": [{"name": "z", "id": "zone-seeking"}]},
        )
    with pytest.raises(ConfigError, match="unknown follower id 'ghost'"):
        build(
            CandidateSetConfig,
            {"leaders": [{"name": "n", "id": "none"}], "followers": [{"name": "g", "id": "ghost"}]},
        )
    with pytest.raises(ConfigError, match="candidate set is empty"):
        build(CandidateSetConfig, {"leaders": [], "followers": [{"name": "z", "id": "zone-seeking"}]})
    with pytest.raises(ConfigError, match="candidate set is empty"):
        build(
            CandidateSetConfig,
            {
                "leaders": [{"name": "n", "id": "none"}],
                "followers": [{"name": "z", "id": "zone-seeking"}],
                "pairs": [],
            },
        )
    with pytest.raises(ConfigError, match="unknown leader 'x'"):
        build(
            CandidateSetConfig,
            {
                "leaders": [{"name": "n", "id": "none"}],
                "followers": [{"name": "z", "id": "zone-seeking"}],
                "pairs": [("x", "z")],
            },
        )
    with pytest.raises(ConfigError, match="at least one candidate pair"):
        MasterPolicy([])
    strategist = MasterPolicyStrategist()
    off_map = Problem(goal=(80, 4), goal_zone=((80, 4), (5, 5)))
    with pytest.raises(ConfigError, match=r"goal \(80, 4\) is off the 60x20 map"):
        strategist.team(PolicyChoice("feedback", "zone-seeking"), off_map, PAPER)
    with pytest.raises(KeyError, match="unknown leader candidate 'wizard'"):
        strategist.team(PolicyChoice("wizard", "zone-seeking"), perceive(PAPER), PAPER)
    with pytest.raises(ConfigError, match="at least one training and one held-out"):
        train_strategist([], [make_variant("food_d37")])
    with pytest.raises(ConfigError, match="cannot perceive"):
        perceive(42)  # type: ignore[arg-type]
    assert isinstance(perceive(PAPER), PerceivedProblem)


@pytest.mark.slow
def test_strategist_on_variant_families_is_near_the_best_choice_per_variant() -> None:
    """Slow: a CEM leader on food_d37, then 6 pairs x 41 variants x 8 episodes of 600 steps."""
    from ctma.games.crossing.config import PAPER_CROSSED_REGION
    from ctma.games.crossing.scripted import ZoneSeekingActor
    from ctma.games.crossing.variants import NAMED_VARIANTS, variant_family
    from ctma.roles.leaders import CEMConfig, train_feedback_leader

    cem = train_feedback_leader(
        CrossingConfig(episode_length=600),
        lambda n, s: ZoneSeekingActor(seed=s),
        CEMConfig(generations=8, population=16, episodes_per_candidate=2, final_episodes=16, seed=0),
        goal=(54, 4),
        crossed_region=PAPER_CROSSED_REGION,
    )
    train = variant_family(list(NAMED_VARIANTS)) + variant_family(16, seed=1)
    seen = {v.name for v in train}
    test = [v for v in variant_family(12, seed=2) if v.name not in seen]
    settings = {"evaluation": {"episodes": 8, "steps": 600}, "seed": 0}
    _, report = train_strategist(train, test, default_candidates(cem.config.model_dump()), settings)
    assert report.ratio >= 0.95  # these seeds give 10.31 / 10.82 = 0.953
    assert report.strategist_score > max(report.fixed_scores.values())  # best fixed: 8.73 (ratio 0.81)


def test_scripted_followers_are_follower_roles_named_by_registry_id() -> None:
    from ctma import registry
    from ctma.games.crossing import CrossingConfig
    from ctma.games.crossing.engine import CrossingVecEnv
    from ctma.games.crossing.scripted import ZoneSeekingActor
    from ctma.roles import make_role
    from ctma.roles.scripted import ScriptedFollower, scripted_follower_ids
    from ctma.roles.strategist import FollowerCandidate, make_candidate_follower

    assert {"zone-seeking", "food-seeking"} <= set(scripted_follower_ids()) <= set(registry.ids("follower"))
    assert "reinforce" not in scripted_follower_ids()
    config = CrossingConfig()
    obs = CrossingVecEnv(3, config=config).reset(seed=5, packed=True)
    role = make_role("follower", "food-seeking", {"turn": 0.5})
    assert isinstance(role, ScriptedFollower) and role.train([], seed=0)["trained"] is False
    expected = FoodSeekingActor(config, seed=2, turn=0.5)(obs)
    np.testing.assert_array_equal(role.actor(config=config, seed=2)(obs), expected)
    candidate = FollowerCandidate(id="zone-seeking", params={"explore": 0.0})
    np.testing.assert_array_equal(
        make_candidate_follower(candidate, config, seed=4)(obs), ZoneSeekingActor(config, seed=4, explore=0.0)(obs)
    )
    with pytest.raises(ValueError, match="unknown follower id 'hand-written'; registered follower ids: .*food-seeking"):
        FollowerCandidate(id="hand-written")
    with pytest.raises(ConfigError, match="turn"):
        make_role("follower", "food-seeking", {"turn": 2.0})


# ---------------------------------------------------------------------------------------------- where they live


def test_the_crossings_strategists_keep_their_old_import_paths() -> None:
    """The Crossing's strategist modules moved to ctma.games.crossing.strategist: the old paths are the same
    modules, the old package names the same objects, and the registered ids are the game's classes."""
    import importlib

    import ctma.games.crossing.strategist as crossing
    import ctma.roles.strategist as core
    from ctma.roles.strategist.strategists import MasterPolicyStrategist as from_old_module

    for name in ("features", "payoffs", "training", "rehearsal"):
        old = importlib.import_module(f"ctma.roles.strategist.{name}")
        assert old is importlib.import_module(f"ctma.games.crossing.strategist.{name}")
    for name in ("MasterPolicyStrategist", "RehearsalStrategist", "EvaluationSettings", "train_strategist"):
        assert getattr(core, name) is getattr(crossing, name)
    assert from_old_module is MasterPolicyStrategist and core.FoodSeekingActor is FoodSeekingActor
    assert registry.spec("strategist", "master-policy").entry_point is MasterPolicyStrategist
    assert registry.spec("strategist", "rehearsal").entry_point is crossing.RehearsalStrategist
    assert registry.spec("strategist", "fixed").entry_point is FixedStrategist
    with pytest.raises(AttributeError, match="has no attribute 'MasterPolicyStrategy'"):
        core.MasterPolicyStrategy  # noqa: B018


def test_the_core_perceives_a_variant_without_importing_the_game_first() -> None:
    """The core's strategist package loads no game; perceiving a Crossing variant loads the Crossing's plugin,
    which registers its variants as a perception source."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from ctma.roles.strategist import perceive\n"
        "from ctma.games.crossing.variants import make_variant\n"
        "assert 'ctma.games.crossing.strategist' not in sys.modules, 'the core imported the game'\n"
        "problem = perceive(make_variant('food_d37'))\n"
        "assert problem.goal == (54, 4) and problem.source == 'food_d37', problem\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_perception_reads_any_games_map() -> None:
    """A game config of another game (its grid and spawns, as the protocol has them) is perceived like the
    Crossing's; a type nobody registered is refused in one line naming what is accepted."""
    from dataclasses import dataclass

    from ctma.sims.grid import parse_map

    @dataclass
    class TinyConfig:
        grid: object
        spawns: tuple[tuple[int, int], ...]

    rows = ["#########", ".........", ".........", ".........", "O........", "........."]
    grid = parse_map("\n".join(rows) + "\n")  # 9 x 6, walls on row 0, one apple at (0, 4)
    problem = perceive(TinyConfig(grid, ((8, 5),)))
    assert problem.spawn == [(8, 5)] and problem.map_size == (9, 6) and problem.food_in_goal == 1
    (x, y), (w, h) = problem.goal_zone
    assert x <= 0 < x + w and y <= 4 < y + h  # the goal's window holds the apple
    assert problem == perceive(grid, spawn=[(8, 5)])  # a bare map with the same spawn reads the same
    assert problem.features["walls_between"] == 0.0 and problem.features["total_food"] == pytest.approx(0.01)
    refusal = r"cannot perceive a object; pass a WorldModel, a game config .* registered source type \(.*Variant"
    with pytest.raises(ConfigError, match=refusal):
        perceive(object())
