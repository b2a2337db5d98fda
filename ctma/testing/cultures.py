"""Conformance of a culture: float32 rewards of the env rewards' shape, one env at a time, inputs untouched."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ctma.cultures import CultureFn, make_culture
from ctma.sims.crossing.types import CrossingEvents
from ctma.testing.base import require, require_equal


def random_events(rng: np.random.Generator, shape: tuple[int, ...]) -> CrossingEvents:
    """Events of one step with every field drawn at random, for (E, N) or (N,) ``shape``.

    Positions include ``(-1, -1)`` (tagged out) and cells off a small map, as real steps can.
    """
    return CrossingEvents(
        ate=rng.random(shape) < 0.3,
        fired=rng.random(shape) < 0.3,
        tagged=rng.random(shape) < 0.1,
        in_target_zone=rng.random(shape) < 0.5,
        in_banned_zone=rng.random(shape) < 0.2,
        us_hits=rng.integers(0, 3, shape),
        them_hits=rng.integers(0, 3, shape),
        position=rng.integers(-1, 20, (*shape, 2)),
        orientation=rng.integers(0, 4, shape),
    )


def check_culture(
    culture_id: str,
    *,
    teams: Sequence[int] = (0, 1, 0, 1),
    num_envs: int = 5,
    seed: int = 0,
) -> None:
    """Check the culture registered under ``culture_id``, built with its defaults.

    For batched ((E, N)) and single-env ((N,)) steps of random events: the result is a float32 array of the
    env rewards' shape; the same step gives the same result (after ``reset()``, for a culture that has one);
    neither the events nor the env rewards are changed; and each env's row is what that env alone gives.

    Args:
        culture_id: A registered culture id.
        teams: Team index per agent, passed as the ``teams`` context (its length is the number of agents).
        num_envs: Envs of the batched step.
        seed: Seed of the random events.

    Raises:
        ConformanceError: Naming the culture and what it got wrong.
    """
    rng = np.random.default_rng(seed)
    culture = make_culture(culture_id, teams=list(teams))
    for shape in ((num_envs, len(teams)), (len(teams),)):
        events = random_events(rng, shape)
        rewards = rng.integers(0, 2, shape).astype(np.float32)
        events_before = {name: getattr(events, name).copy() for name in CrossingEvents.FIELDS}
        rewards_before = rewards.copy()
        first = _shaped(culture, events, rewards)
        second = _shaped(culture, events, rewards)
        what = f"culture {culture_id!r} on a step of shape {shape}"
        require(isinstance(first, np.ndarray), f"{what} returned a {type(first).__name__}, not an array")
        require(first.dtype == np.float32, f"{what} returned dtype {first.dtype}, expected float32")
        require(first.shape == shape, f"{what} returned shape {first.shape}, expected {shape}")
        require_equal(first, second, f"{what} gave two results for the same step (a stateful culture needs reset())")
        require_equal(rewards, rewards_before, f"{what} changed the env rewards it was given")
        for name, value in events_before.items():
            require_equal(getattr(events, name), value, f"{what} changed events.{name}")
        if len(shape) == 2:
            row = CrossingEvents(**{name: getattr(events, name)[1] for name in CrossingEvents.FIELDS})
            require_equal(_shaped(culture, row, rewards[1]), first[1], f"{what}: env 1 alone gives another result")


def _shaped(culture: CultureFn, events: CrossingEvents, rewards: np.ndarray) -> np.ndarray:
    """The culture's result for one step, its memory reset first when it keeps one."""
    reset = getattr(culture, "reset", None)
    if callable(reset):
        reset()
    return culture(events, rewards)

