"""SuperSuit's vector-env conversion on the Crossing: one slot per agent, several games concatenated, episodes
restarting by themselves; each slot must be the same game as the plain env played with the same actions."""

from __future__ import annotations

import numpy as np
import pytest

ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed (pip install -e '.[test]')")

from ctma.games.crossing import parallel_env  # noqa: E402  (after the skip)

MAX_CYCLES = 40


def test_vector_env_slots_are_the_agents_of_concatenated_games() -> None:
    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(parallel_env(max_cycles=MAX_CYCLES)),
        2,
        num_cpus=0,
        base_class="gymnasium",
    )
    references = [parallel_env(max_cycles=MAX_CYCLES) for _ in range(2)]
    agents = references[0].possible_agents
    assert vec.num_envs == 2 * len(agents)
    observations, infos = vec.reset(seed=0)
    assert observations.shape == (20, 7, 10, 20) and observations.dtype == np.uint8
    for game in references:
        game.reset(seed=0)
    rng = np.random.default_rng(3)
    tags = respawns = 0
    for step in range(MAX_CYCLES + 10):  # past the end of the first episode: the games restart
        actions = rng.choice(8, size=vec.num_envs, p=[0.15, 0.1, 0.1, 0.1, 0.1, 0.1, 0.25, 0.1])
        before = [info["in_play"] for info in infos] if step else [True] * vec.num_envs
        observations, rewards, terminations, truncations, infos = vec.step(actions)
        for g, game in enumerate(references):
            slots = slice(g * len(agents), (g + 1) * len(agents))
            expected = game.step({a: int(actions[slots][i]) for i, a in enumerate(agents)})
            episode_over = step + 1 == MAX_CYCLES
            assert list(truncations[slots]) == [episode_over] * len(agents)
            assert not terminations[slots].any()
            np.testing.assert_array_equal(rewards[slots], [expected[1][a] for a in agents])
            if not episode_over:
                for i, agent in enumerate(agents):
                    assert infos[slots][i] == expected[4][agent]
                    np.testing.assert_array_equal(observations[slots][i], expected[0][agent])
            else:
                # SuperSuit restarts the game at once: the next episode's first observation, and the reset
                # infos (written over the last step's) with the last observation under "terminal_observation".
                reset_observations, reset_infos = game.reset(seed=0)
                for i, agent in enumerate(agents):
                    np.testing.assert_array_equal(observations[slots][i], reset_observations[agent])
                    terminal = infos[slots][i].pop("terminal_observation")
                    np.testing.assert_array_equal(terminal, expected[0][agent])
                    assert infos[slots][i] == reset_infos[agent]
        tags += sum(info["tagged"] for info in infos)
        respawns += sum(info["in_play"] and not was for info, was in zip(infos, before, strict=True))
    assert tags > 0 and respawns > 0
    vec.close()


def test_stable_baselines3_base_class() -> None:
    pytest.importorskip(
        "stable_baselines3", reason="Stable-Baselines3 is not installed (pip install -e '.[test]')"
    )
    from stable_baselines3.common.vec_env import VecEnv

    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(parallel_env(max_cycles=5)),
        1,
        num_cpus=0,
        base_class="stable_baselines3",
    )
    assert isinstance(vec, VecEnv) and vec.num_envs == 10
    observations = vec.reset()
    assert observations.shape == (10, 7, 10, 20)
    for _ in range(5):
        observations, rewards, dones, infos = vec.step(np.full(10, 6))
    assert dones.all() and all("terminal_observation" in info for info in infos)
    assert all(type(info["position"]) is tuple for info in infos)
    vec.close()
