"""Conformance of a culture, fed the steps of the game it is for: float32 rewards of the env rewards' shape,
one env at a time, the same for the same step, inputs untouched."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ctma.cultures import CultureFn, make_culture
from ctma.testing.base import copy_events, env_row, event_fields, plugin_call, require, require_equal
from ctma.testing.games import default_game, random_steps


def check_culture(
    culture_id: str,
    *,
    teams: Sequence[int] | None = None,
    num_envs: int = 5,
    seed: int = 0,
    game: Any = None,
    params: Mapping[str, float] | None = None,
    steps: int = 30,
) -> None:
    """Check the culture registered under ``culture_id`` on the steps of ``game``.

    The culture is built with ``make_culture(culture_id, **params, teams=...)`` and fed the events and env
    rewards of ``steps`` steps of ``num_envs`` envs of ``game`` played with random actions: the events of the
    game under test, whatever fields they declare. At every step, for the batched step ((E, N)) and for one
    env's ((N,)): the result is a float32 array of the env rewards' shape; the same step gives the same result
    (after ``reset()``, for a culture that has one); neither the events nor the env rewards are changed; and
    an env's row is what that env alone gives.

    Args:
        culture_id: A registered culture id.
        teams: Team index per agent, passed as the ``teams`` context (default: the game's ``team_of``).
        num_envs: Envs of the batched step (at least 2).
        seed: Seed of the game's reset and of the random actions.
        game: The game config whose steps feed the culture (default: :func:`~ctma.testing.games.default_game`,
            the Crossing on food_d37); pass your game's config for a culture written for it.
        params: Culture parameters beyond its defaults.
        steps: Steps played (fewer when the episode ends first).

    Raises:
        ConformanceError: Naming the culture and what it got wrong, the game's own failures included.
        ValueError: For ``num_envs < 2`` or ``teams`` of another length than the game's agents.
    """
    game = default_game() if game is None else game
    if num_envs < 2:
        raise ValueError(f"check_culture needs num_envs >= 2 (an env's row is compared with the batch), got {num_envs}")
    agents = int(game.num_agents)
    team_list = list(game.team_of) if teams is None else list(teams)
    if len(team_list) != agents:
        raise ValueError(f"teams has {len(team_list)} entries; the game {type(game).__name__} has {agents} agents")
    named = f"culture {culture_id!r}"
    with plugin_call(f"{named}: make_culture({culture_id!r})"):
        culture = make_culture(culture_id, **dict(params or {}), teams=team_list)
    on = f"on {type(game).__name__}'s steps"
    played = list(random_steps(game, num_envs, steps, seed, what=f"{named} {on}"))
    batched = [
        _check_one(culture, step.events, np.asarray(step.rewards), f"{named} {on}, step {frame} ({num_envs} envs)")
        for frame, step in enumerate(played)
    ]
    # Env by env over every step: the first env whose reward leaks from another is the one named.
    for env in range(num_envs):
        for frame, step in enumerate(played):
            what = f"{named} {on}, step {frame} of env {env} alone"
            alone = _check_one(culture, env_row(step.events, env), np.asarray(step.rewards)[env], what)
            require_equal(
                alone,
                batched[frame][env],
                f"{named} {on}, step {frame}: env {env} alone gives another "
                "result than its row of the batch (each env's reward must be its own)",
            )


def _check_one(culture: CultureFn, events: Any, rewards: np.ndarray, what: str) -> np.ndarray:
    """The culture's result for one step, checked: an array of ``rewards``' shape, float32, the same twice, and
    the inputs untouched."""
    events_before, rewards_before = copy_events(events), rewards.copy()
    first = _shaped(culture, events, rewards, what)
    require(isinstance(first, np.ndarray), f"{what}: it returned a {type(first).__name__}, not a numpy array")
    require(first.dtype == np.float32, f"{what}: it returned dtype {first.dtype}, expected float32")
    require(first.shape == rewards.shape, f"{what}: it returned shape {first.shape}, expected {rewards.shape}")
    second = _shaped(culture, events, rewards, what)
    require_equal(
        first,
        second,
        f"{what}: it gave two results for the same step (a culture is a function of one "
        "step's events; one that remembers within an episode forgets it in reset())",
    )
    require_equal(rewards, rewards_before, f"{what}: it changed the env rewards it was given")
    for name in event_fields(events):
        require_equal(getattr(events, name), events_before[name], f"{what}: it changed events.{name}")
    return first


def _shaped(culture: CultureFn, events: Any, rewards: np.ndarray, what: str) -> Any:
    """The culture's result for one step, its memory reset first when it keeps one."""
    with plugin_call(what):
        reset = getattr(culture, "reset", None)
        if callable(reset):
            reset()
        return culture(events, rewards)
    raise AssertionError("unreachable")  # pragma: no cover


def __getattr__(name: str) -> Any:
    """``random_events``, the deprecated path of the Crossing's test helper
    (:func:`ctma.games.crossing.testing.random_events`)."""
    if name == "random_events":
        from ctma.games.crossing.testing import random_events

        return random_events
    raise AttributeError(f"module 'ctma.testing.cultures' has no attribute {name!r}")
