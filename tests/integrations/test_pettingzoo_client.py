"""PettingZoo's own test suite on the Crossing, called as PettingZoo's documentation calls it on its envs."""

from __future__ import annotations

import warnings

import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

import ctma.games.crossing
from ctma.games.crossing import crossing_v0, env, parallel_env


@pytest.fixture(autouse=True)
def _tagged_agents_observe_zeros():
    # api_test warns about all-zero observations: tagged agents legitimately see nothing until they respawn.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Observation numpy array is all zeros")
        yield


def test_api_test() -> None:
    api_test(env(), num_cycles=1000, verbose_progress=False)
    api_test(crossing_v0.env(rules="clean", target_zone=((20, 1), (5, 5))), num_cycles=100)


def test_parallel_api_test() -> None:
    parallel_api_test(parallel_env(), num_cycles=1000)


def test_seed_test() -> None:
    seed_test(env, num_cycles=10)
    seed_test(crossing_v0.env, num_cycles=10)


def test_parallel_seed_test() -> None:
    parallel_seed_test(parallel_env)


def test_max_cycles_test_on_the_package_and_the_module() -> None:
    max_cycles_test(ctma.games.crossing)
    max_cycles_test(crossing_v0)


def test_state_test() -> None:
    state_test(env(), parallel_env())


def test_render_test() -> None:
    # render_test builds the env with render_mode="human" first, then tries every mode in metadata.
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message="render_mode='human' needs an interactive matplotlib backend"
        )
        render_test(env)
        render_test(crossing_v0.env)
