"""Conformance of every registered sim: a new game is tested by registering it.

Parametrised over ``ctma.registry.ids("sim")``. A sim builds from its registered defaults, rejects an unknown
keyword naming it, and plays by one of the interfaces ctma knows: a PettingZoo ``ParallelEnv`` or ``AECEnv``
(PettingZoo's own API and seed tests), or a batched engine with the ``CrossingVecEnv`` interface
(``num_envs``, ``num_agents``, ``reset(seed, packed)``, ``step(actions, packed)``, deterministic).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from ctma import registry
from ctma.sims.crossing.types import CrossingEvents

CYCLES = 50


def _is_batched_engine(env: object) -> bool:
    return all(hasattr(env, name) for name in ("num_envs", "num_agents", "reset", "step"))


@pytest.mark.parametrize("sim_id", registry.ids("sim"))
def test_every_sim_plays_by_a_known_interface(sim_id: str) -> None:
    env = registry.make("sim", sim_id)
    assert registry.spec("sim", sim_id).description, "give the sim a description"
    if isinstance(env, ParallelEnv):
        parallel_api_test(env, num_cycles=CYCLES)
        parallel_seed_test(lambda: registry.make("sim", sim_id), num_cycles=CYCLES)
    elif isinstance(env, AECEnv):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Observation numpy array is all zeros")
            api_test(env, num_cycles=CYCLES)
    elif _is_batched_engine(env):
        _check_batched_engine(sim_id)
    else:
        pytest.fail(f"sim {sim_id!r} built a {type(env).__name__}: not a PettingZoo env nor a batched engine")


def _check_batched_engine(sim_id: str) -> None:
    """Shapes and dtypes of a batched engine, and the same trajectory for the same actions."""
    first, second = registry.make("sim", sim_id, num_envs=2), registry.make("sim", sim_id, num_envs=2)
    envs, agents = first.num_envs, first.num_agents
    assert envs == 2
    obs = first.reset(seed=0, packed=True)
    np.testing.assert_array_equal(obs, second.reset(seed=0, packed=True))
    assert obs.dtype == np.uint8 and obs.shape[:2] == (envs, agents)
    rng = np.random.default_rng(0)
    for _ in range(CYCLES):
        actions = rng.integers(0, 8, (envs, agents))
        step, again = first.step(actions, packed=True), second.step(actions, packed=True)
        assert step.rewards.shape == (envs, agents) and step.rewards.dtype == np.float32
        np.testing.assert_array_equal(step.observations, again.observations)
        np.testing.assert_array_equal(step.rewards, again.rewards)
        for name in CrossingEvents.FIELDS:
            assert getattr(step.events, name).shape[:2] == (envs, agents), name


@pytest.mark.parametrize("sim_id", registry.ids("sim"))
def test_every_sim_rejects_an_unknown_keyword(sim_id: str) -> None:
    with pytest.raises(ValueError, match="no_such_option_xyz"):
        registry.make("sim", sim_id, no_such_option_xyz=1)
