"""Conformance of a sim: it plays by an interface ctma knows and rejects what it does not understand."""

from __future__ import annotations

import warnings

import numpy as np

from ctma import registry
from ctma.sims.crossing.types import CrossingEvents
from ctma.testing.base import ConformanceError, require, require_equal

UNKNOWN_KEYWORD = "no_such_option_xyz"


def check_sim(sim_id: str, *, cycles: int = 50) -> None:
    """Check the sim registered under ``sim_id``.

    It builds from its registered defaults, has a description, and plays by one of the interfaces ctma knows:
    a PettingZoo ``ParallelEnv`` (PettingZoo's parallel API and seed tests) or ``AECEnv`` (its API test), or a
    batched engine with the ``CrossingVecEnv`` interface (``num_envs``, ``num_agents``, ``reset(seed,
    packed)``, ``step(actions, packed)``: uint8 observations, float32 rewards and events of shape (E, N, ...),
    the same trajectory for the same seed and actions). An unknown keyword is a ``ValueError`` naming it.

    Args:
        sim_id: A registered sim id.
        cycles: Steps each interface test plays.

    Raises:
        ConformanceError: Naming the sim and what it got wrong (PettingZoo's own tests raise their
            ``AssertionError``).
    """
    from pettingzoo import AECEnv, ParallelEnv
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

    env = registry.make("sim", sim_id)
    require(registry.spec("sim", sim_id).description, f"sim {sim_id!r} has no description: register one")
    if isinstance(env, ParallelEnv):
        parallel_api_test(env, num_cycles=cycles)
        parallel_seed_test(lambda: registry.make("sim", sim_id), num_cycles=cycles)
    elif isinstance(env, AECEnv):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Observation numpy array is all zeros")
            api_test(env, num_cycles=cycles)
    elif _is_batched_engine(env):
        _check_batched_engine(sim_id, cycles)
    else:
        raise ConformanceError(
            f"sim {sim_id!r} built a {type(env).__name__}: not a PettingZoo env nor a batched engine"
        )
    _check_rejects_unknown_keyword(sim_id)


def _is_batched_engine(env: object) -> bool:
    return all(hasattr(env, name) for name in ("num_envs", "num_agents", "reset", "step"))


def _check_batched_engine(sim_id: str, cycles: int) -> None:
    """Shapes and dtypes of a batched engine, and the same trajectory for the same actions."""
    first, second = registry.make("sim", sim_id, num_envs=2), registry.make("sim", sim_id, num_envs=2)
    envs, agents = first.num_envs, first.num_agents
    what = f"sim {sim_id!r}"
    require(envs == 2, f"{what} built with num_envs=2 has {envs} envs")
    obs = first.reset(seed=0, packed=True)
    require_equal(obs, second.reset(seed=0, packed=True), f"{what}: reset(seed=0) twice gave other observations")
    require(obs.dtype == np.uint8, f"{what}: packed observations are {obs.dtype}, expected uint8")
    require(obs.shape[:2] == (envs, agents), f"{what}: observations of shape {obs.shape}, expected (E, N, ...)")
    rng = np.random.default_rng(0)
    for _ in range(cycles):
        actions = rng.integers(0, 8, (envs, agents))
        step, again = first.step(actions, packed=True), second.step(actions, packed=True)
        require(step.rewards.shape == (envs, agents), f"{what}: rewards of shape {step.rewards.shape}")
        require(step.rewards.dtype == np.float32, f"{what}: rewards are {step.rewards.dtype}, expected float32")
        require_equal(step.observations, again.observations, f"{what}: the same actions gave other observations")
        require_equal(step.rewards, again.rewards, f"{what}: the same actions gave other rewards")
        for name in CrossingEvents.FIELDS:
            shape = getattr(step.events, name).shape
            require(shape[:2] == (envs, agents), f"{what}: events.{name} of shape {shape}, expected (E, N, ...)")


def _check_rejects_unknown_keyword(sim_id: str) -> None:
    try:
        registry.make("sim", sim_id, **{UNKNOWN_KEYWORD: 1})
    except ValueError as error:
        require(UNKNOWN_KEYWORD in str(error), f"sim {sim_id!r}: the error {error!r} does not name the keyword")
        return
    except TypeError as error:
        raise ConformanceError(
            f"sim {sim_id!r}: an unknown keyword raised TypeError ({error}); raise a ValueError naming it"
        ) from None
    raise ConformanceError(f"sim {sim_id!r} accepted the unknown keyword {UNKNOWN_KEYWORD!r}")

