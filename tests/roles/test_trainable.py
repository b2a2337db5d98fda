"""The Trainable protocol: which roles the pipeline trains, and how their ``train:`` sections are checked."""

from __future__ import annotations

import pytest

from ctma import registry
from ctma.config import ConfigError
from ctma.games.crossing.strategist import HELD_OUT_SEED, HeldOutDraw, MasterPolicyStrategist, MasterPolicyTrainConfig
from ctma.roles.leaders import CEMConfig, DroneLeader, DroneTrainConfig, FeedbackLeader, NoLeader, TrajectoryLeader
from ctma.roles.leaders.cem_settings import FeedbackTrainConfig
from ctma.roles.leaders.drone import DroneLeaderTrainConfig
from ctma.roles.strategist import FixedStrategist
from ctma.roles.trainable import LeaderTrainConfig, Trainable, is_trainable, train_settings


def test_the_built_in_learners_are_trainable_and_the_others_are_not() -> None:
    # The fixed strategist learns nothing but is handed the pipeline's candidates in step 4.
    assert all(map(is_trainable, (FeedbackLeader, DroneLeader, MasterPolicyStrategist, FixedStrategist)))
    assert not any(map(is_trainable, (NoLeader, TrajectoryLeader)))
    assert isinstance(FeedbackLeader(), Trainable) and not isinstance(NoLeader(), Trainable)
    assert isinstance(DroneLeader(), Trainable)
    trainable = [id for id in registry.ids("leader") if is_trainable(registry.spec("leader", id).entry_point)]
    assert trainable == ["drone", "feedback", "segment-policy"]
    assert issubclass(FeedbackLeader.TrainConfig, LeaderTrainConfig)
    assert issubclass(DroneLeader.TrainConfig, LeaderTrainConfig)


def test_a_train_section_is_validated_into_the_roles_train_config_in_one_line() -> None:
    settings = train_settings(FeedbackLeader, {"generations": 2, "follower": "team"}, "leaders.3.train")
    assert isinstance(settings, FeedbackTrainConfig) and settings.generations == 2 and settings.follower == "team"
    with pytest.raises(ConfigError) as error:
        train_settings(FeedbackLeader, {"generatons": 2, "population": 1}, "leaders.3.train")
    message = str(error.value)
    assert "\n" not in message
    problems = message.split("; leaders.3.train.")
    assert "leaders.3.train.population: Input should be greater than or equal to 2" in problems
    assert any(p.startswith("generatons: unknown field; allowed fields: bounds, ") for p in problems)
    with pytest.raises(ConfigError, match=r"^leaders.1.train: TrajectoryLeader is not trainable"):
        train_settings(TrajectoryLeader, {}, "leaders.1.train")


def test_the_feedback_search_is_seeded_by_the_lesson_unless_the_section_sets_a_seed() -> None:
    assert FeedbackTrainConfig(generations=3).search(seed=7) == CEMConfig(generations=3, seed=7)
    assert FeedbackTrainConfig(seed=5).search(seed=7).seed == 5


def test_the_drone_training_trains_the_leaders_own_network_seeded_by_the_lesson_unless_set() -> None:
    leader = DroneLeader(hidden=8, decision_every=3, temperature=0.5).config
    settings = train_settings(DroneLeader, {"iterations": 2, "follower": "team"}, "leaders.2.train")
    assert isinstance(settings, DroneLeaderTrainConfig) and settings.follower == "team"
    expected = DroneTrainConfig(iterations=2, hidden=8, decision_every=3, temperature=0.5, seed=7)
    assert settings.reinforce(seed=7, leader=leader) == expected
    own = DroneLeaderTrainConfig(hidden=16, seed=5).reinforce(seed=7, leader=leader)
    assert (own.hidden, own.decision_every, own.seed) == (16, 3, 5)
    with pytest.raises(ConfigError, match=r"^leaders.2.train.hidden: Input should be greater than or equal to 1$"):
        train_settings(DroneLeader, {"hidden": 0}, "leaders.2.train")


def test_the_master_policy_train_config_draws_its_held_out_variants_by_default_and_checks_names() -> None:
    # The default is a fresh draw of five from a seed of its own, not a named list (which held the paper's map).
    assert MasterPolicyTrainConfig().held_out == HeldOutDraw(draw=5, seed=HELD_OUT_SEED)
    assert train_settings(MasterPolicyStrategist, {}, "strategist.train").held_out == HeldOutDraw(draw=5, seed=7411)
    with pytest.raises(ConfigError, match=r"^strategist.train.held_out: unknown variant 'nope'"):
        train_settings(MasterPolicyStrategist, {"held_out": ["food_d37", "nope"]}, "strategist.train")
    with pytest.raises(ConfigError, match=r"scripted_followers: unknown scripted followers \['walker'\]"):
        train_settings(MasterPolicyStrategist, {"scripted_followers": ["walker"]}, "strategist.train")
