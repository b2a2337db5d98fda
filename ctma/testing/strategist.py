"""Test data for strategists: payoff tables whose best pair follows a known rule."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ctma.seeding import numpy_rng


def crafted_payoffs(
    features: np.ndarray,
    rule: Callable[[np.ndarray], int],
    num_pairs: int,
    seed: int = 0,
    noise: float = 0.05,
) -> np.ndarray:
    """A synthetic payoff table: on each variant the pair ``rule(x)`` scores 1, the others less (noisy).

    A master policy fitted to it should recover ``rule``, which makes it a test of the fitting alone, without
    playing a single episode.

    Args:
        features: (V, F) features of V variants.
        rule: The best pair's index for one variant's features.
        num_pairs: P, the number of candidate pairs.
        seed: Seed of the other pairs' scores.
        noise: Standard deviation of the noise added to them.

    Returns:
        (V, P) float scores.
    """
    rng = numpy_rng(seed, "crafted-payoffs")
    scores = rng.uniform(0.2, 0.8, size=(len(features), num_pairs)) + rng.normal(
        0, noise, (len(features), num_pairs)
    )
    for v, x in enumerate(features):
        scores[v, rule(x)] = 1.0
    return scores
