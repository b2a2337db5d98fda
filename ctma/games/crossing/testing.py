"""Test helpers for the Crossing's own cultures: random events of one step, every field drawn."""

from __future__ import annotations

import numpy as np

from ctma.games.crossing.types import CrossingEvents


def random_events(rng: np.random.Generator, shape: tuple[int, ...]) -> CrossingEvents:
    """Crossing events (:class:`~ctma.games.crossing.types.CrossingEvents`) of one step with every field drawn
    at random, for (E, N) or (N,) ``shape``; for tests of the Crossing's own cultures.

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


__all__ = ["random_events"]
