"""The PettingZoo forms of the Crossing, used the way docs/crossing.md and docs/ecosystem.md show them.

PettingZoo's own conformance suite runs in tests/integrations/test_pettingzoo.py; this file tests ctma's
conventions: the module layout, the registry ids, the infos (one type and shape per field, the state after the
step as the original holds it, checked against the reference implementation) and the reset and render modes.
"""

from __future__ import annotations

import copy
import pickle
import warnings
from typing import Any

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import AECEnv

import ctma
import ctma.games.crossing as crossing
from ctma.config import ConfigError
from ctma.eval.metrics import EpisodeMetrics
from ctma.games.crossing import CrossingParallelEnv, ReferenceCrossing, env, parallel_env, raw_env
from ctma.games.crossing.config import LASER, NOOP, ROTATE_LEFT, ROTATE_RIGHT, UP, CrossingConfig
from ctma.games.crossing.crossing_v0 import INFO_KEYS, OFF_MAP
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.render import render_frame, render_text

ZONE = ((20, 1), (5, 5))
# FORWARD, RIGHT, BACKWARD, LEFT, ROTATE_RIGHT, ROTATE_LEFT, LASER, NOOP: lasers often, so agents are tagged.
ACTION_PROBS = [0.15, 0.1, 0.1, 0.1, 0.1, 0.1, 0.25, 0.1]
INFO_TYPES: dict[str, type] = {
    "position": tuple,
    "orientation": int,
    "in_play": bool,
    "ate": bool,
    "ate_position": tuple,
    "fired": bool,
    "tagged": bool,
    "in_target_zone": bool,
    "in_banned_zone": bool,
    "us_hits": int,
    "them_hits": int,
}


def _random_actions(rng: np.random.Generator, agents: list[str]) -> dict[str, int]:
    joint = rng.choice(8, size=len(agents), p=ACTION_PROBS)
    return {a: int(joint[i]) for i, a in enumerate(agents)}


def _check_info_types(info: dict[str, Any]) -> None:
    assert tuple(info) == INFO_KEYS
    for key, kind in INFO_TYPES.items():
        assert type(info[key]) is kind, (key, info[key])
    for key in ("position", "ate_position"):
        assert len(info[key]) == 2 and all(type(v) is int for v in info[key]), (key, info[key])


# ---------------------------------------------------------------------- module layout and ids


def test_env_is_the_aec_factory_after_any_import() -> None:
    import ctma.games.crossing.crossing_v0 as module  # the submodule import must not shadow the factory

    assert callable(crossing.env) and crossing.env is module.env is env
    assert crossing.parallel_env is module.parallel_env and crossing.raw_env is module.raw_env
    aec = crossing.env()
    assert isinstance(aec, AECEnv)
    aec.reset()
    assert aec.agent_selection == "agent_0"
    assert isinstance(raw_env(), AECEnv) and not isinstance(raw_env(), type(aec))  # no default wrappers


def test_metadata_spaces_and_agents() -> None:
    par = parallel_env()
    assert par.possible_agents == [f"agent_{i}" for i in range(10)]
    assert par.metadata["name"] == "crossing_v0" == env().metadata["name"]
    assert par.metadata["render_modes"] == ["rgb_array", "ansi", "human"]
    space = par.observation_space("agent_3")
    assert space is par.observation_space("agent_3")
    assert par.action_space("agent_3") is par.action_space("agent_3")
    assert space == spaces.Box(0, 1, (7, 10, 20), np.uint8)
    assert par.action_space("agent_0") == spaces.Discrete(8)
    observations, infos = par.reset(seed=3)
    assert set(observations) == set(infos) == set(par.agents)
    assert observations["agent_0"].dtype == np.uint8 and observations["agent_0"].shape == (7, 10, 20)
    assert infos["agent_4"]["position"] == (4, 0) and infos["agent_4"]["orientation"] == UP
    for info in infos.values():
        _check_info_types(info)


def test_registry_ids_for_both_forms() -> None:
    par = ctma.make("crossing-v0", rules="clean", num_agents=4, max_cycles=7)
    assert isinstance(par, CrossingParallelEnv)
    assert par.possible_agents == ["agent_0", "agent_1", "agent_2", "agent_3"]
    assert par.config.rule_flags.stale_observations is False and par.max_cycles == 7
    aec = ctma.make("crossing-aec-v0", num_agents=3, max_cycles=2, target_zone=ZONE)
    assert isinstance(aec, AECEnv) and isinstance(aec.unwrapped, CrossingParallelEnv)
    assert aec.possible_agents == ["agent_0", "agent_1", "agent_2"]
    aec.reset()
    assert aec.unwrapped.target_zone() == ZONE
    steps = 0
    for _ in aec.agent_iter():
        _, _, terminated, truncated, _ = aec.last()
        aec.step(None if terminated or truncated else NOOP)
        steps += 1
    assert steps == 3 * 2 + 3  # two cycles, then each truncated agent steps once with None
    with pytest.raises(ConfigError, match="num_agnets"):
        ctma.make("crossing-aec-v0", num_agnets=3)


def test_aec_reaches_the_crossing_env_and_checks_actions() -> None:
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


# ---------------------------------------------------------------------- infos


@pytest.mark.parametrize("rules", ["paper", "clean"])
def test_infos_keep_one_type_and_shape_through_tags_and_respawns(rules: str) -> None:
    par = parallel_env(rules=rules, target_zone=ZONE, max_cycles=200)
    rng = np.random.default_rng(1)
    _, infos = par.reset()
    for info in infos.values():
        _check_info_types(info)
    tagged = respawned = 0
    while par.agents:
        before = {a: infos[a]["in_play"] for a in par.agents}
        _, _, _, _, infos = par.step(_random_actions(rng, par.agents))
        for agent, info in infos.items():
            _check_info_types(info)
            assert (info["position"] == OFF_MAP) == (not info["in_play"])
            assert (info["ate_position"] == OFF_MAP) == (not info["ate"])
            tagged += info["tagged"]
            respawned += info["in_play"] and not before[agent]
    assert tagged > 20 and respawned > 10, "random play with 25% lasers tags agents often"


SMALL_ORCHARD = """\
............
.O..O...O..O
..O...O...O.
.O..O...O..O
..O...O...O.
............
"""
"""Apples within reach of random play, so that agents eat on both sides of x = 6."""

REFERENCE_GAMES: dict[str, dict[str, Any]] = {
    "food_d37 paper": dict(rules="paper"),
    "food_d37 clean": dict(rules="clean"),
    "orchard paper": dict(
        rules="paper",
        map=SMALL_ORCHARD,
        num_agents=6,
        view_width=5,
        view_depth=6,
        tag_out_steps=10,
        spawn_orientation=2,
    ),
}


@pytest.mark.parametrize("game", sorted(REFERENCE_GAMES))
def test_infos_hold_the_state_after_the_step_as_the_reference_does(game: str) -> None:
    """Position, orientation and in_play equal the reference implementation's state after every step, the
    events equal its events, and the crossed count from the infos equals the metric on the reference."""
    config = CrossingConfig(episode_length=300, **REFERENCE_GAMES[game])
    par = parallel_env(config=config)
    reference = ReferenceCrossing(config)
    _, infos = par.reset()
    reference.reset()
    region = ((6, 0), (6, 6)) if config.grid.width == 12 else ((31, 0), (29, 20))  # the paper's on food_d37
    metrics = EpisodeMetrics(1, config.num_agents, crossed_region=region)
    crossed_from_infos: set[str] = set()
    (rx, ry), (rw, rh) = region
    rng = np.random.default_rng(7)
    seen = {"tag step": 0, "respawn step": 0}
    while par.agents:
        before = {a: infos[a]["in_play"] for a in par.agents}
        actions = _random_actions(rng, par.agents)
        _, rewards, _, _, infos = par.step(actions)
        step = reference.step(np.array([actions[a] for a in par.possible_agents]))
        metrics.update(step.rewards, step.events)
        for i, agent in enumerate(par.possible_agents):
            info = infos[agent]
            assert info["position"] == tuple(int(v) for v in reference.positions[i])
            assert info["orientation"] == int(reference.orientations[i])
            assert info["in_play"] == (int(reference.tag_counters[i]) == 0)
            assert rewards[agent] == float(step.rewards[i])
            for key in ("ate", "fired", "tagged", "in_target_zone", "in_banned_zone", "us_hits", "them_hits"):
                assert info[key] == getattr(step.events, key)[i], key
            if info["ate"]:
                assert info["ate_position"] == tuple(int(v) for v in step.events.position[i])
                x, y = info["ate_position"]
                if rx <= x < rx + rw and ry <= y < ry + rh:
                    crossed_from_infos.add(agent)
            if info["tagged"]:
                assert info["position"] == OFF_MAP and not info["in_play"]
                seen["tag step"] += 1
            if info["in_play"] and not before[agent]:
                assert info["position"] == config.spawns[i]
                assert info["orientation"] == config.spawn_orientation
                seen["respawn step"] += 1
    assert all(seen.values()), seen
    assert len(crossed_from_infos) == int(metrics.crossed()[0])
    if config.grid.width == 12:
        assert 0 < len(crossed_from_infos) < int((metrics.apples_eaten()[0] > 0).sum()), "eaten on both sides"


@pytest.mark.parametrize(("rules", "out_steps"), [("paper", 24), ("clean", 25)])
def test_tag_and_respawn_steps_report_the_original_state(rules: str, out_steps: int) -> None:
    par = parallel_env(rules=rules)
    par.reset()
    # agent_0 turns to face its neighbours; agent_1 turns away, so its respawn visibly resets it to UP.
    par.step({"agent_0": ROTATE_RIGHT, "agent_1": ROTATE_LEFT})
    observations, _, _, _, infos = par.step({"agent_0": LASER})  # the beam covers agents 1..9 to the east
    assert infos["agent_0"]["fired"] and infos["agent_0"]["us_hits"] == 9
    for i in range(1, 10):
        info = infos[f"agent_{i}"]
        assert info["tagged"] and not info["in_play"] and info["position"] == OFF_MAP
        assert f"agent_{i}" in par.agents
        assert observations[f"agent_{i}"].any() == (rules == "paper")  # paper: the tag step's view is stale
    assert infos["agent_1"]["orientation"] == 3  # it keeps its orientation while out, as in the original
    for _ in range(out_steps - 1):
        observations, _, _, _, infos = par.step({})
        assert infos["agent_1"]["position"] == OFF_MAP and not infos["agent_1"]["tagged"]
        assert not infos["agent_1"]["in_play"] and not observations["agent_1"].any()
    _, _, _, _, infos = par.step({})  # the respawn step
    for i in range(1, 10):
        info = infos[f"agent_{i}"]
        assert info["in_play"] and info["position"] == (i, 0) and info["orientation"] == UP


def test_infos_match_engine_events() -> None:
    par = parallel_env(max_cycles=1000)
    engine = CrossingVecEnv(1)
    par.reset()
    engine.reset()
    rng = np.random.default_rng(5)
    for _ in range(200):
        actions = _random_actions(rng, par.agents)
        joint = np.array([[actions[a] for a in par.possible_agents]])
        observations, rewards, _, _, infos = par.step(actions)
        step = engine.step(joint)
        for i, agent in enumerate(par.possible_agents):
            np.testing.assert_array_equal(observations[agent], step.observations[0, i])
            assert rewards[agent] == float(step.rewards[0, i])
            assert infos[agent]["position"] == tuple(int(v) for v in engine.positions[0, i])
            assert infos[agent]["orientation"] == int(engine.orientations[0, i])


# ---------------------------------------------------------------------- reset, steps, zones


def test_reset_without_options_restores_the_constructors_zone() -> None:
    par = parallel_env(target_zone=((0, 0), (3, 3)))
    _, infos = par.reset()
    assert infos["agent_2"]["in_target_zone"] and not infos["agent_3"]["in_target_zone"]
    par.set_target_zone(((40, 0), (5, 5)))
    par.step({})
    observations, infos = par.reset()
    assert par.target_zone() == ((0, 0), (3, 3)) and infos["agent_2"]["in_target_zone"]
    assert observations["agent_0"][6].any()  # the reset observation shows the restored zone
    _, infos = par.reset(options={"target_zone": ((5, 0), (5, 5))})
    assert par.target_zone() == ((5, 0), (5, 5)) and infos["agent_5"]["in_target_zone"]
    par.reset()
    assert par.target_zone() == ((0, 0), (3, 3))
    # The original's behaviour (the zone carries over) is one option away.
    par.set_target_zone(((40, 0), (5, 5)))
    par.reset(options={"target_zone": par.target_zone()})
    assert par.target_zone() == ((40, 0), (5, 5))


def test_reset_without_a_constructor_zone_clears_a_zone_set_during_the_episode() -> None:
    par = parallel_env()
    par.reset()
    par.set_target_zone(ZONE)
    par.reset()
    assert par.target_zone() is None
    par.reset(options={"seed_offset": 3})  # other keys are ignored, as PettingZoo's api_test expects
    assert par.target_zone() is None
    with pytest.raises(ValueError, match="outside"):
        par.reset(options={"target_zone": ((58, 0), (5, 5))})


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
            record.append(par.step(_random_actions(rng, par.agents)))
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


def test_state() -> None:
    par = parallel_env(target_zone=ZONE)
    par.reset()
    state = par.state()
    assert par.state_space.contains(state) and state.shape == (7, 60, 20)
    assert state[0].sum() == 16 and state[0, 14, 5] == 1 and state[0, 56, 6] == 1
    assert state[1].sum() == 10 and state[1, :10, 0].all()
    assert state[6].sum() == 25 and state[6, 20:25, 1:6].all()
    assert not state[2].any() and not state[3].any()


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
def test_a_copied_env_plays_the_same_game_across_resets(clone: str) -> None:
    """Vector-env libraries pickle envs (SuperSuit's concat_vec_envs_v1, subprocess workers)."""
    original = parallel_env(max_cycles=40)
    original.reset()
    copied = pickle.loads(pickle.dumps(original)) if clone == "pickle" else copy.deepcopy(original)
    rng = np.random.default_rng(3)
    for _episode in range(3):
        for game in (original, copied):
            game.reset()
        while original.agents:
            actions = _random_actions(rng, original.agents)
            first, second = original.step(actions), copied.step(actions)
            for part_a, part_b in zip(first, second, strict=True):
                for agent in part_a:
                    np.testing.assert_array_equal(part_a[agent], part_b[agent])
    fresh_observations, _ = parallel_env(max_cycles=40).reset()
    observations, _ = copied.reset()
    for agent, observation in observations.items():
        np.testing.assert_array_equal(observation, fresh_observations[agent])


# ---------------------------------------------------------------------- render modes


def test_ansi_mode_draws_the_map_as_text() -> None:
    par = parallel_env(render_mode="ansi", target_zone=ZONE)
    par.reset()
    text = par.render()
    assert text == render_text(par.vec_env)
    rows = text.splitlines()
    assert len(rows) == 20 + 2 + 1 and all(len(row) == 60 + 2 for row in rows[:-1])
    assert rows[0] == rows[21] == "#" * 62
    assert rows[1] == "#" + "^" * 10 + "." * 50 + "#"  # agents 0..9 on row 0 facing UP
    assert rows[1 + 5][1 + 14 : 1 + 17] == "OOO"  # pile 1 at (14..16, 5)
    assert rows[1 + 1][1 + 20 : 1 + 25] == "+++++"  # the zone's first row, y = 1
    assert rows[-1] == "tagged out: none"
    par.step({"agent_0": ROTATE_RIGHT})
    par.step({"agent_0": LASER})
    rows = par.render().splitlines()
    assert rows[1][:3] == "#>." and rows[-1] == "tagged out: " + ", ".join(f"agent_{i}" for i in range(1, 10))


def test_other_teams_are_drawn_with_letters() -> None:
    par = parallel_env(render_mode="ansi", num_agents=4, teams=[0, 1, 0, 1])
    par.reset()
    par.step({"agent_1": ROTATE_RIGHT})
    assert par.render().splitlines()[1][:6] == "#^E^N."


def test_human_mode_without_a_display_draws_nothing_and_warns_once() -> None:
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        pytest.skip(f"this test needs a headless matplotlib backend, got {matplotlib.get_backend()!r}")
    par = parallel_env(render_mode="human")
    with pytest.warns(UserWarning, match="render_mode='human' needs an interactive matplotlib backend"):
        par.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert par.step({})[0] and par.render() is None
    par.close()


def test_rgb_array_and_bad_render_modes() -> None:
    par = parallel_env(render_mode="rgb_array")
    par.reset()
    np.testing.assert_array_equal(par.render(), render_frame(par.vec_env, cell_size=8))
    modes = r"\['rgb_array', 'ansi', 'human'\]"
    with pytest.raises(ValueError, match=rf"render_mode must be None or one of {modes}"):
        parallel_env(render_mode="svg")
    with pytest.raises(ValueError, match="render_mode"):
        env(render_mode="svg")
