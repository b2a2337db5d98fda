"""The PettingZoo wrappers of the Crossing: PettingZoo's own API tests plus our conventions."""

from __future__ import annotations

import types
import warnings

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test

import ctma
from ctma.config import ConfigError
from ctma.sims.crossing.config import LASER, NOOP, ROTATE_RIGHT
from ctma.sims.crossing.engine import CrossingVecEnv
from ctma.sims.crossing.env import CrossingParallelEnv, env, parallel_env

ZONE = ((20, 1), (5, 5))
INFO_KEYS = {
    "position",
    "orientation",
    "ate",
    "fired",
    "tagged",
    "in_target_zone",
    "in_banned_zone",
    "us_hits",
    "them_hits",
    "in_play",
}


def _random_joint(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(0, 8, size=n)


# ---------------------------------------------------------------------- PettingZoo's conformance tests


def test_parallel_api() -> None:
    parallel_api_test(parallel_env(target_zone=ZONE), num_cycles=1000)


def test_aec_api() -> None:
    with warnings.catch_warnings():
        # Tagged agents legitimately observe all zeros.
        warnings.filterwarnings("ignore", message="Observation numpy array is all zeros")
        api_test(env(target_zone=ZONE), num_cycles=1000)


def test_aec_reaches_the_crossing_env() -> None:
    aec = env()
    aec.reset()
    aec.unwrapped.set_target_zone(ZONE)
    assert aec.unwrapped.target_zone() == ZONE
    for _ in aec.possible_agents:
        aec.step(ROTATE_RIGHT)
    _, _, _, _, info = aec.last()
    assert info["orientation"] == 1
    with pytest.raises(AssertionError, match="action space"):
        aec.step(8)


def test_max_cycles() -> None:
    max_cycles_test(types.SimpleNamespace(parallel_env=parallel_env, env=env))


def test_render_modes() -> None:
    # render_test first builds the env with "human" only to read its metadata; we offer rgb_array only.
    render_test(lambda render_mode=None: env(render_mode=None if render_mode == "human" else render_mode))


def test_seed_reproducibility() -> None:
    parallel_seed_test(parallel_env)


# ---------------------------------------------------------------------- our conventions


def test_agents_spaces_and_metadata() -> None:
    par = parallel_env()
    assert par.possible_agents == [f"agent_{i}" for i in range(10)]
    assert par.metadata["name"] == "crossing_v0" and par.metadata["render_modes"] == ["rgb_array"]
    space = par.observation_space("agent_3")
    assert space is par.observation_space("agent_3")
    assert par.action_space("agent_3") is par.action_space("agent_3")
    assert space == spaces.Box(0, 1, (7, 10, 20), np.uint8)
    assert par.action_space("agent_0") == spaces.Discrete(8)
    observations, infos = par.reset(seed=3)
    assert set(observations) == set(infos) == set(par.agents)
    assert observations["agent_0"].dtype == np.uint8 and observations["agent_0"].shape == (7, 10, 20)
    assert infos["agent_4"]["position"] == (4, 0) and infos["agent_4"]["orientation"] == 0
    assert set(infos["agent_4"]) == INFO_KEYS


def test_make_from_registry() -> None:
    par = ctma.make("crossing-v0", rules="clean", num_agents=4, max_cycles=7)
    assert isinstance(par, CrossingParallelEnv)
    assert par.possible_agents == ["agent_0", "agent_1", "agent_2", "agent_3"]
    assert par.config.rule_flags.stale_observations is False and par.max_cycles == 7
    with pytest.raises(ConfigError, match="num_agnets"):
        ctma.make("crossing-v0", num_agnets=3)
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(render_mode="human")


def test_truncation_after_max_cycles() -> None:
    par = parallel_env(max_cycles=5)
    par.reset()
    for t in range(5):
        _, _, terminations, truncations, _ = par.step({a: NOOP for a in par.agents})
        assert not any(terminations.values())
        assert all(truncations.values()) == (t == 4)
    assert par.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        par.step({})
    par.reset()
    assert len(par.agents) == 10


def test_bad_actions_are_rejected() -> None:
    par = parallel_env()
    par.reset()
    with pytest.raises(ValueError, match="agent_0 must be an integer"):
        par.step({"agent_0": 8})
    with pytest.raises(ValueError, match="unknown agents"):
        par.step({"agent_99": 0})
    par.step({"agent_0": np.int64(4), "agent_1": None})  # numpy ints and None (NOOP) are fine; others NOOP


def test_determinism_with_zone_moves() -> None:
    def play(seed: int) -> list:
        par = parallel_env(max_cycles=400)
        rng = np.random.default_rng(seed)
        record = [par.reset(seed=seed)]
        for t in range(300):
            if t % 50 == 0:
                x, y = (int(v) for v in rng.integers(0, (56, 16)))
                par.set_target_zone(((x, y), (5, 5)))
            joint = _random_joint(rng, 10)
            record.append(par.step({a: int(joint[i]) for i, a in enumerate(par.agents)}))
        return record

    first, second = play(11), play(11)
    for a, b in zip(first, second, strict=True):
        for part_a, part_b in zip(a, b, strict=True):
            assert part_a.keys() == part_b.keys()
            for agent in part_a:
                if isinstance(part_a[agent], np.ndarray):
                    np.testing.assert_array_equal(part_a[agent], part_b[agent])
                else:
                    assert part_a[agent] == part_b[agent]


def test_infos_match_engine_events() -> None:
    par = parallel_env(max_cycles=1000)
    engine = CrossingVecEnv(1)
    par.reset()
    engine.reset()
    rng = np.random.default_rng(5)
    saw_tag = saw_none = False
    for _ in range(300):
        joint = rng.choice(
            [0, 1, 2, 3, 4, 5, LASER, NOOP], size=10, p=[0.15, 0.1, 0.1, 0.1, 0.1, 0.1, 0.25, 0.1]
        )
        observations, rewards, _, _, infos = par.step({a: int(joint[i]) for i, a in enumerate(par.agents)})
        step = engine.step(joint[None, :])
        events = step.events
        for i, agent in enumerate(par.possible_agents):
            info = infos[agent]
            np.testing.assert_array_equal(observations[agent], step.observations[0, i])
            assert rewards[agent] == float(step.rewards[0, i])
            x, y = (int(v) for v in events.position[0, i])
            assert info["position"] == (None if x < 0 else (x, y))
            assert isinstance(info["orientation"], int) and info["orientation"] == events.orientation[0, i]
            for key in ("ate", "fired", "tagged", "in_target_zone", "in_banned_zone"):
                assert type(info[key]) is bool and info[key] == bool(getattr(events, key)[0, i])
            for key in ("us_hits", "them_hits"):
                assert type(info[key]) is int and info[key] == int(getattr(events, key)[0, i])
            assert info["in_play"] == (engine.tag_counters[0, i] == 0)
            saw_tag |= info["tagged"]
            if info["position"] is None:
                saw_none = True
                # Out of play for the whole step: still an agent, and (paper rules) it observes zeros.
                assert agent in par.agents and not observations[agent].any()
    assert saw_tag and saw_none


def test_tagged_agent_stays_with_zero_observation() -> None:
    par = parallel_env(rules="clean")
    par.reset()
    par.step({"agent_0": ROTATE_RIGHT})
    observations, _, _, _, infos = par.step({"agent_0": LASER})  # the beam covers agents 1..9 to the east
    assert infos["agent_0"]["fired"] and infos["agent_0"]["us_hits"] == 9
    for i in range(1, 10):
        agent = f"agent_{i}"
        assert infos[agent]["tagged"] and not infos[agent]["in_play"] and infos[agent]["position"] == (i, 0)
        assert agent in par.agents and not observations[agent].any()
    _, _, _, _, infos = par.step({})
    assert infos["agent_1"]["position"] is None and not infos["agent_1"]["tagged"]


def test_set_target_zone_shows_in_layer_6_and_in_target_zone() -> None:
    par = parallel_env()
    observations, infos = par.reset()
    assert not observations["agent_0"][6].any() and not infos["agent_0"]["in_target_zone"]
    par.set_target_zone(((0, 0), (5, 5)))
    assert par.target_zone() == ((0, 0), (5, 5))
    observations, _, _, _, infos = par.step({})
    # Agent 0 at (0, 0) facing UP sees row 0 at depth 0 with map x = lateral - 5: zone x 0..4 = lateral 5..9.
    expected = np.zeros((10, 20), dtype=np.uint8)
    expected[5:10, 0] = 1
    np.testing.assert_array_equal(observations["agent_0"][6], expected)
    assert [infos[f"agent_{i}"]["in_target_zone"] for i in range(10)] == [True] * 5 + [False] * 5
    par.set_target_zone(None)
    observations, _, _, _, infos = par.step({})
    assert not observations["agent_0"][6].any() and not infos["agent_0"]["in_target_zone"]
    with pytest.raises(ValueError, match="outside"):
        par.set_target_zone(((58, 0), (5, 5)))


def test_reset_restores_initial_zone_and_options_override_it() -> None:
    par = parallel_env(target_zone=((0, 0), (3, 3)))
    _, infos = par.reset()
    assert infos["agent_2"]["in_target_zone"] and not infos["agent_3"]["in_target_zone"]
    par.set_target_zone(((40, 0), (5, 5)))
    _, infos = par.reset(options={"target_zone": ((5, 0), (5, 5))})
    assert par.target_zone() == ((5, 0), (5, 5)) and infos["agent_5"]["in_target_zone"]
    par.reset()
    assert par.target_zone() == ((0, 0), (3, 3))


def test_state() -> None:
    par = parallel_env(target_zone=ZONE)
    par.reset()
    state = par.state()
    assert par.state_space.contains(state) and state.shape == (7, 60, 20)
    assert state[0].sum() == 16 and state[0, 14, 5] == 1 and state[0, 56, 6] == 1
    assert state[1].sum() == 10 and state[1, :10, 0].all()
    assert state[6].sum() == 25 and state[6, 20:25, 1:6].all()
    assert not state[2].any() and not state[3].any()
