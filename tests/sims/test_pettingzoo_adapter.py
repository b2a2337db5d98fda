"""ctma.sims.pettingzoo against the raw PettingZoo envs it batches: SISL's pursuit and a tiny env defined here."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.test import parallel_api_test

from ctma.config import ConfigError, build
from ctma.registry import _REGISTRY, namespaces
from ctma.seeding import derive_seed
from ctma.sims.pettingzoo import (
    LayersParallelEnv,
    PettingZooEnvError,
    PettingZooGameConfig,
    PettingZooHooks,
    PettingZooVecSim,
    box_layers,
    register_pettingzoo_game,
)
from ctma.sims.protocol import VecSim, make_vec_sim
from ctma.testing import check_sim

pursuit_v6 = pytest.importorskip("pettingzoo.sisl.pursuit_v6")

SMALL_PURSUIT = {"x_size": 8, "y_size": 8, "n_evaders": 3, "n_pursuers": 3, "max_cycles": 12, "n_catch": 2}
"""A small pursuit whose own episode (12 cycles) ends before the adapter's, so padding shows."""


def pursuer_cells(env: Any, agents: Sequence[str]) -> np.ndarray:
    layer = env.unwrapped.env.pursuer_layer
    return np.array([layer.get_position(int(a.rsplit("_", 1)[1])) for a in agents])


def pursuit_map(env: Any) -> tuple[np.ndarray, np.ndarray]:
    walls = env.unwrapped.env.map_matrix == -1
    return walls, np.zeros_like(walls)


class SmallPursuit(PettingZooGameConfig):
    vec_sim_id: ClassVar[str] = "test-pursuit-vec-v0"
    hooks: ClassVar[PettingZooHooks] = PettingZooHooks(positions=pursuer_cells, grid=pursuit_map)
    env: str = "pettingzoo.sisl.pursuit_v6:parallel_env"
    env_kwargs: dict[str, Any] = dict(SMALL_PURSUIT)
    episode_length: int = 16


# ------------------------------------------------------------------------------------------ a tiny env


class Tiny(ParallelEnv):
    """Three agents (teams ``a`` and ``b``) on a 5x4 map, ``(4, 3, 2)`` Box views, ``Discrete(3, start=1)``:
    agent ``a_1`` terminates after 2 steps, the rest are truncated after ``length`` steps; ``fail_at`` raises."""

    metadata: ClassVar[dict[str, Any]] = {"name": "tiny_v0", "render_modes": []}

    def __init__(self, length: int = 4, fail_at: int = -1, actions: str = "discrete", obs: str = "box") -> None:
        self.possible_agents = ["a_0", "a_1", "b_0"]
        self.length, self.fail_at = length, fail_at
        self.render_mode = None
        action = spaces.Discrete(3, start=1) if actions == "discrete" else spaces.Box(-1.0, 1.0, (2,))
        view = spaces.Box(0, 100, (4, 3, 2), dtype=np.float32)
        observation = view if obs == "box" else spaces.Dict({"view": view})
        self._spaces = {a: (observation, action) for a in self.possible_agents}
        self.rng = np.random.default_rng()

    def observation_space(self, agent: str) -> Any:
        return self._spaces[agent][0]

    def action_space(self, agent: str) -> Any:
        return self._spaces[agent][1]

    def _obs(self, agent: str) -> np.ndarray:
        i = self.possible_agents.index(agent)
        return (self.noise + 10 * i + self.t).astype(np.float32)

    def reset(self, seed: int | None = None, options: Any = None) -> tuple[dict, dict]:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.t, self.agents = 0, list(self.possible_agents)
        self.noise = self.rng.integers(0, 5, (4, 3, 2))
        self.cells = {a: (i, 0) for i, a in enumerate(self.possible_agents)}
        return {a: self._obs(a) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions: dict) -> tuple[dict, ...]:
        self.sent = dict(actions)  # what the adapter gave the env, for the tests to read
        if self.t == self.fail_at:
            raise RuntimeError("the tiny env broke\nsecond line")
        self.t += 1
        rewards = {a: float(actions[a]) + self.rng.random() for a in self.agents}
        self.cells = {a: (min(self.cells[a][0] + 1, 4), self.t % 4) for a in self.agents}
        terminated = {a: a == "a_1" and self.t >= 2 for a in self.agents}
        truncated = {a: self.t >= self.length for a in self.agents}
        obs = {a: self._obs(a) for a in self.agents}
        self.agents = [a for a in self.agents if not (terminated[a] or truncated[a])]
        return obs, rewards, terminated, truncated, {a: {} for a in obs}


def tiny_cells(env: Tiny, agents: Sequence[str]) -> np.ndarray:
    return np.array([env.cells.get(a, (-1, -1)) for a in agents])


def tiny_map(env: Tiny) -> tuple[np.ndarray, np.ndarray]:
    walls = np.zeros((5, 4), dtype=bool)
    walls[4, 3] = True
    return walls, np.zeros_like(walls)


def tiny_events(env: Tiny, agents: Sequence[str], before: int) -> dict[str, np.ndarray]:
    return {"ate": np.array([a == "b_0" for a in agents]), "clock": np.full(len(agents), before)}


class TinyGame(PettingZooGameConfig):
    vec_sim_id: ClassVar[str] = "test-tiny-vec-v0"
    hooks: ClassVar[PettingZooHooks] = PettingZooHooks(
        positions=tiny_cells,
        grid=tiny_map,
        snapshot=lambda env: env.t,
        events=tiny_events,
        event_fields={"clock": np.int64},
    )
    env: str = f"{__name__}:Tiny"
    episode_length: int = 6


def _copy_tables(monkeypatch: pytest.MonkeyPatch) -> None:
    """Copies of the registry's sim and game tables, the built-ins loaded first (so that they are in the copies and
    stay registered after the test)."""
    namespaces()
    for namespace in ("sim", "game"):
        monkeypatch.setitem(_REGISTRY, namespace, dict(_REGISTRY.get(namespace, {})))


@pytest.fixture
def registered(monkeypatch: pytest.MonkeyPatch) -> None:
    """The test games registered in copies of the registry's tables (gone after the test)."""
    _copy_tables(monkeypatch)
    register_pettingzoo_game(SmallPursuit)
    register_pettingzoo_game(TinyGame)
    register_pettingzoo_game(UsAgainstThem)


# ------------------------------------------------------------------------------------------ the tests


def test_the_adapter_steps_like_the_raw_env_copy_by_copy(registered: None) -> None:
    config = SmallPursuit()
    sim = make_vec_sim(config, 3)
    assert isinstance(sim, PettingZooVecSim) and isinstance(sim, VecSim)
    raws = [pursuit_v6.parallel_env(**SMALL_PURSUIT) for _ in range(3)]
    obs = sim.reset(seed=11)
    raw_obs = [raw.reset(seed=derive_seed(11, "pettingzoo", e))[0] for e, raw in enumerate(raws)]
    agents = list(raws[0].possible_agents)
    assert sim.agents == tuple(agents) and obs.shape == (3, 3, 4, 7, 7)  # 3 layers and the zone's
    rng = np.random.default_rng(0)
    padded = 0
    for t in range(config.episode_length):
        for e in range(3):
            # the step that ends an episode still shows its last observations; padded steps show zeros
            expected = box_layers(np.stack([raw_obs[e][a] for a in agents])) if raw_obs[e] else np.zeros((3, 3, 7, 7))
            np.testing.assert_array_equal(obs[e, :, :3], expected, err_msg=f"copy {e} at step {t}")
        actions = rng.integers(0, 5, (3, 3))
        step = sim.step(actions)
        for e, raw in enumerate(raws):
            if not raw.agents:  # the raw episode is over: the adapter pads
                padded, raw_obs[e] = padded + 1, {}
                assert not step.rewards[e].any() and not step.events.active[e].any()
                assert (step.events.position[e] == -1).all() and not step.observations[e].any()
                continue
            raw_obs[e], rewards, terminated, truncated, _ = raw.step(
                {a: int(actions[e, i]) for i, a in enumerate(agents)}
            )
            np.testing.assert_allclose(step.rewards[e], [rewards[a] for a in agents], rtol=0, atol=1e-6)
            np.testing.assert_array_equal(step.events.position[e], pursuer_cells(raw, agents))
            ended = [terminated[a] or truncated[a] for a in agents]
            assert sim._alive[e].tolist() == [not x for x in ended]
        obs = step.observations
        assert step.truncated == (t + 1 >= config.episode_length)
    assert padded == 3 * (config.episode_length - SMALL_PURSUIT["max_cycles"])  # pursuit truncates at 12 cycles


def test_early_ends_are_padded_per_agent_and_per_copy(registered: None) -> None:
    game = TinyGame()
    assert (game.num_agents, game.num_teams, game.team_of) == (3, 2, [0, 0, 1])
    assert (game.observation_layers, game.view_width, game.view_depth, game.num_actions) == (3, 3, 4, 3)
    sim = make_vec_sim(game, 2)
    sim.reset(seed=1)
    steps = [sim.step(np.full((2, 3), 2)) for _ in range(6)]
    active = np.array([s.events.active[0].tolist() for s in steps])
    # a_1 terminates at step 2; every agent is truncated at step 4 (the env's length); the episode runs to 6.
    assert active.tolist() == [[1, 1, 1], [1, 1, 1], [1, 0, 1], [1, 0, 1], [0, 0, 0], [0, 0, 0]]
    for s, row in zip(steps, active, strict=True):
        assert (s.rewards[0][row == 0] == 0).all() and (s.rewards[0][row == 1] >= 3).all()  # start 1 + 2
        assert (s.events.position[0][row == 0] == -1).all() and not s.events.ate[0][row == 0].any()
        assert s.events.ate[0].tolist() == [False, False, bool(row[2])] and not s.events.fired.any()
    assert [s.events.clock[0, 2] for s in steps] == [0, 1, 2, 3, 0, 0]  # the snapshot before each step
    assert not steps[4].observations.any() and [s.truncated for s in steps] == [False] * 5 + [True]
    assert set(steps[0].events.FIELDS) == {"ate", "position", "in_target_zone", "active", "fired", "clock"}


def test_the_zone_layer_marks_the_cells_of_the_view_in_the_teams_zone(registered: None) -> None:
    sim = make_vec_sim(TinyGame(), 2)
    sim.reset(seed=0)
    sim.set_target_zone(((1, 1), (2, 2)), team=0, envs=[1])
    step = sim.step(np.zeros((2, 3), dtype=np.int64))  # agents at x = 1, 2, 3 and y = 1
    zone = step.observations[..., -1, :, :]  # (E, N, W=3, D=4): view cell [i, j] is (x - 1 + i, y - 2 + j)
    assert not zone[0].any() and not zone[1, 2].any()  # no zone in env 0; b_0 is on another team
    expected = np.zeros((3, 4), dtype=bool)
    expected[1:3, 2:4] = True  # a_0 at (1, 1): view x 0..2, y -1..2; the zone x 1..2, y 1..2
    np.testing.assert_array_equal(zone[1, 0], expected)
    assert step.events.in_target_zone[1].tolist() == [True, True, False]
    assert sim.target_zone(1, 0) == ((1, 1), (2, 2)) and sim.target_zone(0, 0) is None
    with pytest.raises(ValueError, match="does not lie on the 5x4 map"):
        sim.set_target_zone(((4, 3), (2, 2)))


def test_the_same_seed_gives_the_same_episodes_and_copies_differ(registered: None) -> None:
    def play(seed: int | None, sim: Any = None) -> list[np.ndarray]:
        sim = sim or make_vec_sim(SmallPursuit(), 2)
        out = [sim.reset(seed=seed)]
        rng = np.random.default_rng(5)
        out += [sim.step(rng.integers(0, 5, (2, 3))).observations for _ in range(5)]
        return out

    first, again = play(3), play(3)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not np.array_equal(first[0][0], first[0][1])  # each copy its own seed
    assert not all(np.array_equal(a, b) for a, b in zip(first, play(4), strict=True))
    sim = make_vec_sim(SmallPursuit(seed=3), 2)  # a new sim starts as reset(seed=config.seed)
    np.testing.assert_array_equal(sim._obs, first[0])
    continued = play(None, sim)  # no seed: each copy's generator goes on, a new episode
    assert not np.array_equal(continued[0], first[0])


def test_the_protocol_checks_pass_and_pettingzoos_api_test_passes_on_the_learners_view(registered: None) -> None:
    check_sim("test-tiny-vec-v0", game=TinyGame(), cycles=8)
    check_sim("test-pursuit-vec-v0", game=SmallPursuit(), cycles=20)
    parallel_api_test(LayersParallelEnv(SmallPursuit()), num_cycles=30)
    parallel_api_test(LayersParallelEnv(TinyGame()), num_cycles=10)
    parallel_api_test(Tiny(), num_cycles=10)  # the env the comparisons above are made against is valid too


class BoxActions(PettingZooGameConfig):
    vec_sim_id: ClassVar[str] = "test-box-actions"
    env: str = f"{__name__}:Tiny"
    env_kwargs: dict[str, Any] = {"actions": "box"}


class DictObservations(PettingZooGameConfig):
    vec_sim_id: ClassVar[str] = "test-dict-obs"
    env: str = f"{__name__}:Tiny"
    env_kwargs: dict[str, Any] = {"obs": "dict"}


def refusal(model: type, **fields: Any) -> str:
    """The refusal building ``model`` from ``fields`` gives, as a config file's loader builds it: ctma's
    "invalid <model>:" header and the problem in one line (the command line joins the two)."""
    with pytest.raises(ConfigError) as error:
        build(model, fields)
    header, *problems = str(error.value).splitlines()
    assert header == f"invalid {model.__name__}:" and len(problems) == 1, str(error.value)
    return problems[0]


def test_any_env_the_default_hooks_fit_is_named_from_a_config_mapping(monkeypatch: pytest.MonkeyPatch) -> None:
    from ctma.sims.protocol import as_game_config

    _copy_tables(monkeypatch)
    register_pettingzoo_game(PettingZooGameConfig)
    game = as_game_config({"sim": "pettingzoo-vec-v0", "env": f"{__name__}:Tiny", "episode_length": 3})
    assert type(game) is PettingZooGameConfig and (game.observation_layers, game.num_teams) == (2, 2)  # no zone layer
    assert not hasattr(game, "grid")  # no grid hook: no map, so roles that need one are refused
    sim = make_vec_sim(game, 2)
    step = sim.step(np.ones((2, 3), dtype=np.int64))
    assert (step.events.position == -1).all() and not step.events.ate.any() and step.rewards.min() >= 2


def test_what_it_cannot_encode_is_refused_in_one_line_naming_the_hook() -> None:
    box = refusal(BoxActions)
    assert "agent 'a_0' has a Box(-1.0, 1.0, (2,), float32) action space" in box
    assert "write PettingZooHooks.actions" in box
    dictionary = refusal(DictObservations)
    assert "observes Dict(" in dictionary and "write PettingZooHooks.layers" in dictionary
    missing = refusal(PettingZooGameConfig, env="pettingzoo.sisl.no_such_game_v0:parallel_env")
    assert "does not import" in missing and "install the package that provides 'pettingzoo.sisl.no_such_game_v0'" in (
        missing
    )
    assert "env must be 'module:callable'" in refusal(PettingZooGameConfig, env="pettingzoo.sisl.pursuit_v6")
    assert "refused env_kwargs {'no_such_kwarg': 1}" in refusal(
        PettingZooGameConfig, env="pettingzoo.sisl.pursuit_v6:parallel_env", env_kwargs={"no_such_kwarg": 1}
    )


def test_an_env_that_raises_mid_episode_is_one_line_naming_env_copy_and_step(registered: None) -> None:
    sim = make_vec_sim(TinyGame(env_kwargs={"fail_at": 2, "length": 9}), 2)
    sim.step(np.zeros((2, 3), dtype=np.int64))
    sim.step(np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(PettingZooEnvError) as error:
        sim.step(np.zeros((2, 3), dtype=np.int64))
    message = str(error.value)
    assert "\n" not in message and isinstance(error.value, ValueError)
    assert "'tiny_v0' raised in step at step 2 of copy 0: RuntimeError: the tiny env broke" in message
    with pytest.raises(ValueError, match=r"actions must be ints 0\.\.2 of shape \(2, 3\)"):
        sim.step(np.full((2, 3), 3))


# ------------------------------------------------------------------------------------------ the plugin hooks


def random_them(env: Tiny, others: Sequence[str], rng: np.random.Generator) -> dict[str, int]:
    """An opponent playing the env's actions 1..3 at random (one draw per agent of theirs in play)."""
    return {agent: int(rng.integers(1, 4)) for agent in others}


def step_events(env: Tiny, agents: Sequence[str], before: int, step: Any) -> dict[str, np.ndarray]:
    """An events hook that takes the step record: the records themselves go to the test through ``RECORDS``."""
    RECORDS.append(step)
    return {"ate": step.actions == 2, "paid": step.rewards}


RECORDS: list[Any] = []


class UsAgainstThem(PettingZooGameConfig):
    """Tiny with team ``a`` the learner's (the ``ours`` hook) and ``b_0`` played by a random opponent; the env
    comes from the class's factory, not a ``"module:callable"``."""

    vec_sim_id: ClassVar[str] = "test-tiny-them-vec-v0"
    hooks: ClassVar[PettingZooHooks] = PettingZooHooks(
        positions=tiny_cells,
        grid=tiny_map,
        events=step_events,
        event_fields={"paid": np.float32},
        opponent=random_them,
        ours=lambda agents: [a for a in agents if a.startswith("a_")],
    )
    factory: ClassVar[Any] = Tiny
    env_kwargs: dict[str, Any] = {"length": 5}
    episode_length: int = 6


def test_an_opponent_hook_plays_the_other_agents_seeded_per_copy(registered: None) -> None:
    game = UsAgainstThem()
    assert game.agent_names == ("a_0", "a_1") and game.num_agents == 2 and game.num_teams == 1
    sim = make_vec_sim(game, 2)
    sim.reset(seed=5)
    draws = [np.random.default_rng(derive_seed(5, "pettingzoo-opponent", e)) for e in range(2)]
    for _ in range(3):
        sim.step(np.zeros((2, 2), dtype=np.int64))
        for e, env in enumerate(sim.envs):
            assert env.sent["b_0"] == int(draws[e].integers(1, 4))  # copy e's own generator, from its seed
            assert env.sent["a_0"] == env.sent.get("a_1", 1) == 1  # the learner's 0: Discrete(3, start=1)'s 1
    sim.reset()  # no seed: each copy's generator goes on
    sim.step(np.zeros((2, 2), dtype=np.int64))
    assert [env.sent["b_0"] for env in sim.envs] == [int(d.integers(1, 4)) for d in draws]
    again = make_vec_sim(game, 2)
    again.reset(seed=5)
    again.step(np.zeros((2, 2), dtype=np.int64))
    first = [int(np.random.default_rng(derive_seed(5, "pettingzoo-opponent", e)).integers(1, 4)) for e in range(2)]
    assert [env.sent["b_0"] for env in again.envs] == first  # the same seed: the same opponent


def test_without_an_opponent_hook_the_others_get_no_action() -> None:
    class Unplayed(TinyGame):
        env_kwargs: dict[str, Any] = {"length": 5}
        agents: list[str] | None = ["a_0", "a_1"]

    with pytest.raises(PettingZooEnvError, match=r"raised in step at step 0 of copy 0: KeyError: 'b_0'"):
        PettingZooVecSim(1, Unplayed()).step(np.zeros((1, 2), dtype=np.int64))


def test_an_opponent_that_plays_one_of_ours_is_refused_in_one_line(registered: None) -> None:
    class Meddling(UsAgainstThem):
        hooks: ClassVar[PettingZooHooks] = PettingZooHooks(
            opponent=lambda env, others, rng: {"a_0": 1, **dict.fromkeys(others, 1)},
            ours=lambda agents: [a for a in agents if a.startswith("a_")],
        )

    with pytest.raises(ValueError, match=r"gave actions for \['a_0'\], which are not the env's other agents"):
        PettingZooVecSim(1, Meddling()).step(np.zeros((1, 2), dtype=np.int64))


def test_an_events_hook_with_a_fourth_argument_gets_the_steps_actions_and_rewards(registered: None) -> None:
    RECORDS.clear()
    sim = make_vec_sim(UsAgainstThem(), 1)
    sim.reset(seed=0)
    steps = [sim.step(np.array([[2, 1]])) for _ in range(3)]
    assert len(RECORDS) == 3
    for step, record in zip(steps, RECORDS, strict=True):
        active = step.events.active[0]
        assert record.actions.tolist() == [2 if active[0] else -1, 1 if active[1] else -1]
        np.testing.assert_array_equal(record.rewards, step.rewards[0])  # what the learner is paid
        np.testing.assert_array_equal(step.events.paid[0], step.rewards[0])
        assert step.events.ate[0].tolist() == [bool(active[0]), False]
        assert set(record.sent) == {a for a, on in zip(("a_0", "a_1"), active, strict=True) if on} | {"b_0"}
        assert record.sent.get("a_0") == 3 and record.env_rewards["b_0"] >= record.sent["b_0"]
    # a_1 terminates at the env's step 2 (Tiny's rule): the record of that step says so, and a_1 acts no more
    assert [r.terminated.tolist() for r in RECORDS] == [[False, False], [False, True], [False, False]]
    assert RECORDS[2].actions.tolist() == [2, -1] and "a_1" not in RECORDS[2].sent


def test_a_config_class_factory_builds_the_env_unless_env_names_one(registered: None) -> None:
    from ctma.sims.protocol import as_game_config

    game = as_game_config({"sim": "test-tiny-them-vec-v0", "episode_length": 3})
    assert game.env is None and isinstance(PettingZooVecSim(1, game).envs[0], Tiny)
    named = UsAgainstThem(env=f"{__name__}:renamed_tiny")
    assert PettingZooVecSim(1, named).name == "renamed_tiny" and named.agent_names == ("a_0", "a_1")
    assert "needs env, the ParallelEnv factory 'module:callable'" in refusal(PettingZooGameConfig, episode_length=3)


def renamed_tiny(**kwargs: Any) -> Tiny:
    """Tiny under another name (so a test can tell which factory built it)."""
    env = Tiny(**kwargs)
    env.metadata = {"name": "renamed_tiny", "render_modes": []}
    return env
