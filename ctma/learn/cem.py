"""The cross-entropy method: a derivative-free search over a box of real parameters.

Each generation samples a population from a diagonal Gaussian (clipped to the box), scores it with a
user-supplied function, keeps the best fraction (the elite) and moves the mean and standard deviation toward
the elite's. Used by :func:`ctma.roles.leaders.train_feedback_leader`; nothing here knows about games.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CEMGeneration:
    """One generation of :func:`cross_entropy_search`.

    Attributes:
        generation: Its index (0 first).
        samples: Float (population, D) the candidates scored (row 0 is the mean when ``include_mean``).
        scores: Float (population,) their scores (higher is better).
        order: Candidate indices, best first (stable for ties).
        num_elite: How many of the best made the elite.
        mean: Float (D,) the search mean the candidates were drawn around.
        std: Float (D,) the search standard deviation they were drawn with.
    """

    generation: int
    samples: np.ndarray
    scores: np.ndarray
    order: np.ndarray
    num_elite: int
    mean: np.ndarray
    std: np.ndarray

    @property
    def elite_scores(self) -> np.ndarray:
        """Float (num_elite,) the elite's scores, best first."""
        return self.scores[self.order[: self.num_elite]]


def cross_entropy_search(
    score: Callable[[int, np.ndarray], np.ndarray],
    low: np.ndarray,
    high: np.ndarray,
    mean: np.ndarray,
    rng: np.random.Generator,
    *,
    generations: int,
    population: int,
    elite_fraction: float,
    smoothing: float,
    init_std: float,
    min_std: float,
    include_mean: bool = True,
    on_generation: Callable[[CEMGeneration], None] | None = None,
) -> np.ndarray:
    """Maximise ``score`` over the box ``[low, high]`` by the cross-entropy method.

    Args:
        score: ``score(generation, samples (population, D)) -> scores (population,)``.
        low: Float (D,) lower bounds.
        high: Float (D,) upper bounds.
        mean: Float (D,) the initial mean.
        rng: Draws the candidates (one ``standard_normal`` batch per generation).
        generations: Generations to run.
        population: Candidates per generation.
        elite_fraction: Share of the population kept as the elite (at least one candidate).
        smoothing: Weight of the elite's mean and std in the new mean and std.
        init_std: Initial std as a fraction of each range.
        min_std: Std floor as a fraction of each range.
        include_mean: Candidate 0 of every generation is the current mean.
        on_generation: Called with each :class:`CEMGeneration` before the mean and std move.

    Returns:
        Float (D,) the final mean.
    """
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    mean = np.asarray(mean, dtype=np.float64)
    span = np.maximum(high - low, 1e-12)
    std = init_std * span
    num_elite = max(1, int(math.ceil(elite_fraction * population)))
    for generation in range(generations):
        samples = np.clip(mean + std * rng.standard_normal((population, len(mean))), low, high)
        if include_mean:
            samples[0] = mean
        scores = np.asarray(score(generation, samples))
        order = np.argsort(-scores, kind="stable")
        if on_generation is not None:
            on_generation(CEMGeneration(generation, samples, scores, order, num_elite, mean, std))
        elite = samples[order[:num_elite]]
        mean = smoothing * elite.mean(axis=0) + (1 - smoothing) * mean
        std = np.maximum(smoothing * elite.std(axis=0) + (1 - smoothing) * std, min_std * span)
    return mean


__all__ = ["CEMGeneration", "cross_entropy_search"]
