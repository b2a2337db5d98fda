"""Cultures: built-in values on crafted events, the registry hook, make_culture's errors, conformance."""

from __future__ import annotations

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError
from ctma.cultures import (
    Culture,
    CultureConfig,
    CultureParams,
    Pacifist,
    culture_ids,
    make_culture,
    register_culture,
)
from ctma.games.crossing.types import CrossingEvents
from ctma.testing import ConformanceError, check_culture

BUILTIN_IDS = [
    "individualist",
    "pacifist",
    "pacifist_follower",
    "harvest_follower",
    "cooperative",
    "no_fragging",
    "pacifist_exile",
    "warlike",
]


def make_events(shape: tuple[int, ...], **fields: np.ndarray) -> CrossingEvents:
    """Events of the given (E, N) or (N,) shape: all-false/zero except the given fields."""
    base = {
        "ate": np.zeros(shape, dtype=bool),
        "fired": np.zeros(shape, dtype=bool),
        "tagged": np.zeros(shape, dtype=bool),
        "in_target_zone": np.zeros(shape, dtype=bool),
        "in_banned_zone": np.zeros(shape, dtype=bool),
        "us_hits": np.zeros(shape, dtype=np.int64),
        "them_hits": np.zeros(shape, dtype=np.int64),
        "position": np.zeros((*shape, 2), dtype=np.int64),
        "orientation": np.zeros(shape, dtype=np.int64),
    }
    base.update({k: np.asarray(v) for k, v in fields.items()})
    return CrossingEvents(**base)


def test_builtins_are_registered() -> None:
    assert set(BUILTIN_IDS) <= set(culture_ids())
    assert set(BUILTIN_IDS) <= set(registry.ids("culture"))


def test_pacifist_penalises_each_shot() -> None:
    events = make_events((2, 3), fired=[[True, False, True], [False, False, True]])
    rewards = np.array([[1, 0, 0], [0, 1, 0]], dtype=np.float32)
    out = make_culture("pacifist")(events, rewards)
    assert out.dtype == np.float32 and out.shape == (2, 3)
    np.testing.assert_array_equal(out, [[-1, 0, -1], [0, 0, -1]])
    out = make_culture("pacifist", laser_penalty=-0.5)(events, rewards)
    np.testing.assert_array_equal(out, [[-0.5, 0, -0.5], [0, 0, -0.5]])


def test_pacifist_follower_spec_values() -> None:
    # docs/crossing.md, "How the original trained": c = -1 * fired + 5 * in_zone.
    events = make_events((4,), fired=[True, False, True, False], in_target_zone=[False, True, True, False])
    out = make_culture(CultureConfig(id="pacifist_follower"))(events, np.zeros(4, dtype=np.float32))
    np.testing.assert_array_equal(out, [-1.0, 5.0, 4.0, 0.0])
    out = make_culture(CultureConfig(id="pacifist_follower", params={"target_reward": 2.0}))(
        events, np.zeros(4, dtype=np.float32)
    )
    np.testing.assert_array_equal(out, [-1.0, 2.0, 1.0, 0.0])


def test_harvest_follower_keeps_the_zone_reward_once_crossed() -> None:
    """Crossing = eating an apple in the crossed region (x >= 31 on food_d37); from then on the agent earns the
    zone reward every step wherever it is, and reset() forgets who crossed."""
    culture = make_culture("harvest_follower")
    zero = np.zeros((1, 3), dtype=np.float32)
    far, near = [40, 4], [12, 5]
    # Step 1: agent 0 eats far away (crosses), agent 1 eats near the spawn (does not), agent 2 stands in the zone.
    step1 = make_events(
        (1, 3), ate=[[True, True, False]], in_target_zone=[[False, False, True]],
        position=[[far, near, [20, 1]]],
    )
    np.testing.assert_array_equal(culture(step1, zero), [[5, 0, 5]])
    # Step 2: nobody in the zone, agent 0 shoots: it still earns the zone reward, minus the laser penalty.
    step2 = make_events((1, 3), fired=[[True, False, False]], position=[[near, near, near]])
    np.testing.assert_array_equal(culture(step2, zero), [[4, 0, 0]])
    culture.reset()
    np.testing.assert_array_equal(culture(step2, zero), [[-1, 0, 0]])
    # A region of the caller's choosing; eating outside it is no crossing.
    west = make_culture(CultureConfig(id="harvest_follower", params={"crossed_min_x": 10}))
    np.testing.assert_array_equal(west(step1, zero), [[5, 5, 5]])
    with pytest.raises(ConfigError, match="crossed_min_x"):
        make_culture(CultureConfig(id="harvest_follower", params={"crossed_min_x": -1}))


def test_harvest_follower_crossing_is_the_metric_s_crossing() -> None:
    """In the real game the culture's crossing is the evaluation's (EpisodeMetrics.crossed_agents): an agent
    earns target_reward + laser_penalty * fired on every step from the one it crossed, whatever the zone."""
    from ctma.eval.metrics import EpisodeMetrics
    from ctma.games.crossing.config import CrossingConfig
    from ctma.games.crossing.engine import CrossingVecEnv

    spawn = [(50 + i % 5, 2 + i // 5) for i in range(10)]  # beside pile 2, so that agents cross quickly
    env = CrossingVecEnv(3, config=CrossingConfig(spawn_points=spawn))
    env.reset(seed=3)
    env.set_target_zone(((0, 0), (1, 1)))  # a corner nobody reaches
    culture = make_culture("harvest_follower", laser_penalty=-0.5)
    metrics = EpisodeMetrics(3, env.num_agents)
    rng = np.random.default_rng(0)
    for _ in range(60):
        crossed_before = metrics.crossed_agents()
        step = env.step(rng.integers(0, 8, size=(3, env.num_agents)))
        metrics.update(step.rewards, step.events)
        reward = culture(step.events, step.rewards)
        expected = 5.0 * metrics.crossed_agents() - 0.5 * step.events.fired
        np.testing.assert_allclose(reward, expected)
        assert (metrics.crossed_agents() >= crossed_before).all()
    assert 0 < metrics.crossed_agents().sum() < metrics.crossed_agents().size  # both cases were seen


def test_individualist_is_zero() -> None:
    events = make_events(
        (3, 2), fired=np.ones((3, 2), dtype=bool), in_target_zone=np.ones((3, 2), dtype=bool)
    )
    out = make_culture("individualist")(events, np.ones((3, 2), dtype=np.float32))
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, np.zeros((3, 2)))


def test_cooperative_one_team_gives_the_mean() -> None:
    rewards = np.array([[1.0, 0.0, 0.0, 3.0], [0.0, 0.0, 0.0, 0.0]], dtype=np.float32)
    out = make_culture("cooperative")(make_events((2, 4)), rewards)
    # The total r + c is the team mean (1.0 in env 0, 0.0 in env 1).
    np.testing.assert_allclose(rewards + out, [[1.0] * 4, [0.0] * 4])
    np.testing.assert_allclose(out, [[0.0, 1.0, 1.0, -2.0], [0.0] * 4])


def test_cooperative_with_teams_and_share() -> None:
    rewards = np.array([2.0, 0.0, 1.0, 5.0], dtype=np.float32)
    teams = [0, 0, 1, 1]
    out = make_culture("cooperative", teams=teams)(make_events((4,)), rewards)
    np.testing.assert_allclose(rewards + out, [1.0, 1.0, 3.0, 3.0])
    half = make_culture("cooperative", teams=teams, share=0.5)(make_events((4,)), rewards)
    np.testing.assert_allclose(half, [-0.5, 0.5, 1.0, -1.0])
    # Batched the same way.
    batched = make_culture("cooperative", teams=teams)(make_events((2, 4)), np.stack([rewards, rewards]))
    np.testing.assert_allclose(batched, np.stack([out, out]))


def test_cooperative_teams_length_must_match() -> None:
    culture = make_culture("cooperative", teams=[0, 1, 1])
    with pytest.raises(ValueError, match="3 teams entries"):
        culture(make_events((4,)), np.zeros(4, dtype=np.float32))


def test_no_fragging_pacifist_exile_warlike() -> None:
    events = make_events(
        (3,),
        fired=[True, False, False],
        in_banned_zone=[False, True, True],
        us_hits=[2, 0, 1],
        them_hits=[1, 3, 0],
    )
    zeros = np.zeros(3, dtype=np.float32)
    np.testing.assert_array_equal(make_culture("no_fragging")(events, zeros), [-2, 0, -1])
    np.testing.assert_array_equal(make_culture("no_fragging", us_hit_penalty=-3)(events, zeros), [-6, 0, -3])
    np.testing.assert_array_equal(make_culture("pacifist_exile")(events, zeros), [-1, -1, -1])
    np.testing.assert_array_equal(
        make_culture("pacifist_exile", banned_penalty=-10)(events, zeros), [-1, -10, -10]
    )
    np.testing.assert_array_equal(make_culture("warlike")(events, zeros), [-1, 3, -1])
    np.testing.assert_array_equal(
        make_culture("warlike", them_hit_reward=2.0, us_hit_penalty=0.0)(events, zeros), [2, 6, 0]
    )


def test_unknown_id_lists_known_ones() -> None:
    with pytest.raises(ConfigError, match="unknown culture id 'pacifst'.*pacifist_follower"):
        make_culture("pacifst")


def test_unknown_param_lists_parameters() -> None:
    with pytest.raises(ConfigError, match="no parameter 'target_rewrd'.*laser_penalty, target_reward"):
        make_culture("pacifist_follower", target_rewrd=5.0)
    with pytest.raises(
        ConfigError, match="'individualist' has no parameter 'laser_penalty'; its parameters: none"
    ):
        make_culture(CultureConfig(id="individualist", params={"laser_penalty": -1.0}))


@pytest.mark.parametrize("value", ["five", float("nan"), float("inf"), True, None])
def test_invalid_param_values(value: object) -> None:
    with pytest.raises(ConfigError, match="target_reward"):
        make_culture("pacifist_follower", target_reward=value)


def test_config_rejects_bad_fields() -> None:
    with pytest.raises(ConfigError, match="unknown field"):
        make_culture({"id": "pacifist", "parms": {}})
    with pytest.raises(ConfigError, match="params"):
        make_culture({"id": "pacifist", "params": {"laser_penalty": "a lot"}})
    with pytest.raises(ConfigError, match="must be a CultureConfig"):
        make_culture(42)  # type: ignore[arg-type]


def test_config_params_and_overrides_merge() -> None:
    culture = make_culture(
        CultureConfig(id="pacifist_follower", params={"laser_penalty": -2.0}), target_reward=1.0
    )
    assert culture.params() == {"laser_penalty": -2.0, "target_reward": 1.0}


def test_teams_is_passed_only_where_accepted() -> None:
    # A trainer can always pass teams; cultures without teams ignore it.
    culture = make_culture("pacifist", teams=[0, 0])
    assert culture.params() == {"laser_penalty": -1.0}
    assert make_culture("cooperative", teams=[0, 1]).config.teams == [0, 1]


def test_parameters_are_a_pydantic_config() -> None:
    # Cultures declare their parameters like roles do; the class validates them when built directly too.
    assert list(Pacifist.Config.model_fields) == ["laser_penalty"]
    assert Pacifist(laser_penalty=-2).config.laser_penalty == -2.0
    assert Pacifist({"laser_penalty": -0.5}).params() == {"laser_penalty": -0.5}
    for bad in (float("nan"), float("inf"), True, "five"):
        with pytest.raises(ConfigError, match="laser_penalty"):
            Pacifist(laser_penalty=bad)
    with pytest.raises(ConfigError, match="unknown field; allowed fields: laser_penalty"):
        Pacifist(laser_penalty_=1.0)
    with pytest.raises(ConfigError, match="teams must hold team indices >= 0"):
        make_culture("cooperative", teams=[0, -1])


def test_culture_from_yaml_mapping() -> None:
    import yaml

    data = yaml.safe_load("id: pacifist_follower\nparams: {target_reward: 3}\n")
    culture = make_culture(data)
    out = culture(make_events((1,), in_target_zone=[True]), np.zeros(1, dtype=np.float32))
    np.testing.assert_array_equal(out, [3.0])


class _Hungry(Culture):
    """A bonus for every apple eaten (the docs/extending.md example)."""

    name = "test_hungry"

    class Config(CultureParams):
        apple_bonus: float = 0.5

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        return self.config.apple_bonus * events.ate


@pytest.fixture
def hungry_registered():
    register_culture("test_hungry", _Hungry, override=True)
    yield "test_hungry"
    registry._REGISTRY["culture"].pop("test_hungry", None)


def test_user_culture_registers_in_a_few_lines(hungry_registered: str) -> None:
    assert hungry_registered in culture_ids()
    spec = registry.spec("culture", hungry_registered)
    assert spec.description.startswith("A bonus for every apple eaten")
    culture = make_culture(CultureConfig(id=hungry_registered, params={"apple_bonus": 2.0}))
    out = culture(make_events((2,), ate=[True, False]), np.array([1.0, 0.0], dtype=np.float32))
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, [2.0, 0.0])
    with pytest.raises(ConfigError, match="its parameters: apple_bonus"):
        make_culture(hungry_registered, bonus=1.0)
    with pytest.raises(ValueError, match="already registered"):
        register_culture(hungry_registered, _Hungry)


def test_plain_registry_register_works_too() -> None:
    def factory(scale: float = 1.0):
        return lambda events, env_rewards: scale * env_rewards

    registry.register("culture", "test_scaled", factory)
    try:
        culture = make_culture("test_scaled", scale=3.0)
        np.testing.assert_array_equal(culture(make_events((2,)), np.array([1.0, 2.0])), [3.0, 6.0])
    finally:
        registry._REGISTRY["culture"].pop("test_scaled", None)


def test_wrong_shape_result_is_an_error() -> None:
    class Broken(Culture):
        name = "broken"

        def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
            return np.zeros(env_rewards.shape[-1] + 1)

    with pytest.raises(ValueError, match="returned shape"):
        Broken()(make_events((3,)), np.zeros(3, dtype=np.float32))


@pytest.mark.parametrize("culture_id", culture_ids())
def test_culture_conformance(culture_id: str) -> None:
    """Every registered culture: float32, the env rewards' shape, pure, one env at a time (ctma.testing)."""
    check_culture(culture_id)


class _Impure(Culture):
    """Counts its calls into the reward: the same step twice gives two results."""

    name = "test_impure"

    def __init__(self, config: CultureParams | None = None, **params: float) -> None:
        super().__init__(config, **params)
        self.calls = 0

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.full(env_rewards.shape, float(self.calls))


class _Resettable(_Impure):
    """The same count, forgotten by reset(): the training rollout's contract for a stateful culture."""

    name = "test_resettable"

    def reset(self) -> None:
        self.calls = 0


class _Crosstalk(Culture):
    """Env e's reward depends on env 0: wrong, each env's row must be its own."""

    name = "test_crosstalk"

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        fired = np.asarray(events.fired, dtype=np.float32)
        return fired + fired.reshape(-1, fired.shape[-1])[0]


@pytest.fixture
def registered_cultures():
    ids = {"test_impure": _Impure, "test_resettable": _Resettable, "test_crosstalk": _Crosstalk}
    for culture_id, cls in ids.items():
        register_culture(culture_id, cls, override=True)
    yield
    for culture_id in ids:
        registry._REGISTRY["culture"].pop(culture_id, None)


def test_the_culture_check_catches_impure_and_crosstalking_cultures(registered_cultures: None) -> None:
    with pytest.raises(ConformanceError, match="'test_impure' .* gave two results for the same step"):
        check_culture("test_impure")
    check_culture("test_resettable")  # state forgotten by reset() is allowed
    with pytest.raises(ConformanceError, match="'test_crosstalk' .*env 1 alone gives another result"):
        check_culture("test_crosstalk")


def test_extending_docs_example_runs() -> None:
    """The first code block of docs/extending.md "A new culture" registers a working culture."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "extending.md").read_text()
    section = text.split("## A new culture", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    try:
        exec(compile(code, "docs/extending.md", "exec"), {})
        culture = make_culture(CultureConfig(id="hungry", params={"apple_bonus": 2.0}))
        events = make_events((2,), ate=[True, False], fired=[False, True])
        np.testing.assert_array_equal(culture(events, np.zeros(2, dtype=np.float32)), [2.0, -1.0])
    finally:
        registry._REGISTRY["culture"].pop("hungry", None)
