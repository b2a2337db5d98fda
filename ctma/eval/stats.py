"""Statistics over seeds for the comparisons ctma publishes: the mean and the interquartile mean (IQM) with
stratified-bootstrap confidence intervals, paired differences against a baseline with their intervals, and the
probability of improvement.

A *sample* is one number per training seed (or per episode, where one team's networks are played on many
episodes): a seed's evaluation mean of agents crossed or apples per agent. *Strata* group the samples that were
measured alike (an evaluation seed, a game variant); the stratified bootstrap resamples within each stratum and
pools the resample, so every stratum keeps its size (``scipy.stats.bootstrap`` with one sample per stratum,
percentile intervals). Without strata every sample is one stratum.

A *paired* comparison matches the team's and the baseline's samples one to one (the same training seed, or the
same evaluation episode) and bootstraps the mean of their differences; the comparison is *resolved* only where
that interval excludes zero, and :func:`compared_word` turns it into the word a claim may use ("more" only
then). The *probability of improvement* P(team > baseline) counts, within each stratum, every team sample against
every baseline sample (ties count half: the Mann-Whitney U statistic over ``n * m``), averaged over strata.

Every interval is seeded: the same samples and seed give the same figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import stats as scipy_stats

CONFIDENCE = 0.95
"""The level of every published interval."""
RESAMPLES = 10_000
"""Bootstrap resamples per interval."""
BATCH = 250
"""Resamples handed to a statistic at once (a pairwise statistic over many episodes holds batch x n x n values)."""
IQM_CUT = 0.25
"""The IQM drops this share of the samples at each end (the middle half remains)."""

Direction = Literal["higher", "lower", "unresolved"]


@dataclass(frozen=True)
class Estimate:
    """A statistic and its bootstrap confidence interval (``low``/``high`` are ``nan`` where it has none: a
    single sample, or a single sample in every stratum).

    Attributes:
        value: The statistic of the samples.
        low: The interval's lower end.
        high: The interval's upper end.
    """

    value: float
    low: float
    high: float

    @property
    def has_interval(self) -> bool:
        """Whether the estimate has an interval."""
        return not (math.isnan(self.low) or math.isnan(self.high))

    def excludes(self, point: float = 0.0) -> bool:
        """Whether the interval lies wholly above or wholly below ``point`` (never without an interval)."""
        return self.has_interval and (self.low > point or self.high < point)

    def text(self, digits: int = 2) -> str:
        """``"value [low, high]"`` (just the value without an interval)."""
        if not self.has_interval:
            return f"{self.value:.{digits}f}"
        return f"{self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


@dataclass(frozen=True)
class SeedStatistics:
    """The samples' mean and IQM with their intervals.

    Attributes:
        samples: How many samples.
        mean: The mean and its interval.
        iqm: The interquartile mean and its interval.
    """

    samples: int
    mean: Estimate
    iqm: Estimate


@dataclass(frozen=True)
class PairedComparison:
    """A team against a baseline, sample by sample.

    Attributes:
        pairs: How many matched pairs.
        difference: The mean of team − baseline over the pairs, and its interval.
        probability_of_improvement: P(team > baseline) (ties count half), and its interval.
    """

    pairs: int
    difference: Estimate
    probability_of_improvement: Estimate

    @property
    def direction(self) -> Direction:
        """``higher``/``lower`` where the difference's interval lies above/below zero, else ``unresolved``."""
        if not self.difference.excludes(0.0):
            return "unresolved"
        return "higher" if self.difference.low > 0 else "lower"


def iqm(values: Sequence[float] | np.ndarray, axis: int | None = None) -> float | np.ndarray:
    """The interquartile mean: the mean of the middle half of the samples (``scipy.stats.trim_mean`` cutting
    :data:`IQM_CUT` at each end; with fewer than four samples nothing is cut and it is the mean)."""
    result = scipy_stats.trim_mean(np.asarray(values, dtype=np.float64), IQM_CUT, axis=axis)
    return float(result) if axis is None else result


Statistic = Callable[[np.ndarray], np.ndarray]
"""A statistic of a resample, given as the sample positions it drew: ``(..., n)`` integer positions -> ``(...)``."""


def _samples(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{what} needs a non-empty list of numbers, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{what}: every sample must be a finite number, got {array.tolist()}")
    return array


def _strata_positions(size: int, strata: Sequence[Hashable] | None, what: str) -> list[np.ndarray]:
    """The sample positions of each stratum, strata in order of first appearance.

    Raises:
        ValueError: If ``strata`` is not one label per sample.
    """
    if strata is None:
        return [np.arange(size)]
    labels = list(strata)
    if len(labels) != size:
        raise ValueError(f"{what}: {len(labels)} strata labels for {size} samples; give one per sample")
    return [np.array([i for i, label in enumerate(labels) if label == stratum]) for stratum in dict.fromkeys(labels)]


def _interval(statistic: Statistic, groups: list[np.ndarray], confidence: float, resamples: int,
              seed: int) -> Estimate:
    """``statistic`` of every sample with its stratified-bootstrap percentile interval: ``scipy.stats.bootstrap``
    resamples each stratum's positions on its own (a stratum of one sample stays as it is) and the statistic sees
    them pooled."""
    everything = np.concatenate(groups)
    value = float(statistic(everything))
    if everything.size < 2:
        return Estimate(value, math.nan, math.nan)
    varying = tuple(group for group in groups if group.size > 1)
    fixed = np.concatenate([group for group in groups if group.size == 1] or [np.empty(0, dtype=int)])
    if not varying:  # one sample per stratum: resampling within strata shows nothing of the spread
        return Estimate(value, math.nan, math.nan)

    def pooled(*resampled: np.ndarray, axis: int = -1) -> np.ndarray:
        batch = resampled[0].shape[:-1]
        parts = [np.asarray(r) for r in resampled] + [np.broadcast_to(fixed, (*batch, fixed.size))]
        return statistic(np.concatenate(parts, axis=-1).astype(np.intp))

    result = scipy_stats.bootstrap(
        varying, pooled, n_resamples=resamples, confidence_level=confidence, method="percentile",
        vectorized=True, axis=-1, rng=np.random.default_rng(seed), batch=BATCH,
    )
    low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    if math.isnan(low) or math.isnan(high):  # scipy gives nan when every resample is equal: the point
        low = high = value
    return Estimate(value, low, high)


def seed_statistics(
    values: Sequence[float] | np.ndarray,
    strata: Sequence[Hashable] | None = None,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> SeedStatistics:
    """The samples' mean and IQM, each with its stratified-bootstrap percentile interval.

    Args:
        values: One number per seed.
        strata: One stratum label per sample (default: one stratum); samples are resampled within theirs.
        confidence: The intervals' level.
        resamples: Bootstrap resamples.
        seed: Seeds the resampling.

    Raises:
        ValueError: For no samples, a non-finite sample, or strata labels that do not match the samples.
    """
    array = _samples(values, "seed statistics")
    groups = _strata_positions(array.size, strata, "seed statistics")
    return SeedStatistics(
        samples=int(array.size),
        mean=_interval(lambda at: array[at].mean(axis=-1), groups, confidence, resamples, seed),
        iqm=_interval(lambda at: np.asarray(iqm(array[at], axis=-1)), groups, confidence, resamples, seed),
    )


def _improvement_shares(team: np.ndarray, baseline: np.ndarray, labels: np.ndarray) -> Statistic:
    """P(team > baseline) of a resample of pairs: per stratum, the share of (team, baseline) sample pairs where
    the team's is higher, ties half, averaged over the strata."""

    def share(at: np.ndarray) -> np.ndarray:
        x, y, stratum = team[at], baseline[at], labels[at]
        wins = (x[..., :, None] > y[..., None, :]) + 0.5 * (x[..., :, None] == y[..., None, :])
        shares = []
        for label in np.unique(labels):
            inside = stratum == label
            both = inside[..., :, None] & inside[..., None, :]
            shares.append((wins * both).sum(axis=(-2, -1)) / both.sum(axis=(-2, -1)))
        return np.mean(np.stack(shares), axis=0)

    return share


def probability_of_improvement(
    team: Sequence[float] | np.ndarray,
    baseline: Sequence[float] | np.ndarray,
    strata: Sequence[Hashable] | None = None,
) -> float:
    """P(team > baseline): within each stratum, the share of (team sample, baseline sample) pairs where the
    team's is higher, ties counting half (``scipy.stats.mannwhitneyu``'s U over ``n * m``), averaged over the
    strata (``strata`` labels both sides' samples alike, as in a paired design).

    Raises:
        ValueError: For no samples, sides of different sizes, or strata that do not match the samples.
    """
    x, y = _samples(team, "the team's samples"), _samples(baseline, "the baseline's samples")
    if x.size != y.size:
        raise ValueError(f"the team has {x.size} samples and the baseline {y.size}; give one of each per pair")
    groups = _strata_positions(x.size, strata, "probability of improvement")
    return float(np.mean([scipy_stats.mannwhitneyu(x[g], y[g]).statistic / (g.size * g.size) for g in groups]))


def paired_comparison(
    team: Sequence[float] | np.ndarray,
    baseline: Sequence[float] | np.ndarray,
    strata: Sequence[Hashable] | None = None,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> PairedComparison:
    """The team against the baseline pair by pair (``team[i]`` with ``baseline[i]``: the same training seed, or
    the same episode): the mean difference and the probability of improvement, each with its stratified-bootstrap
    percentile interval (the pairs resampled within each stratum, both sides together).

    Raises:
        ValueError: If the sides have different numbers of samples, a sample is not finite, or the strata labels
            do not match the samples.
    """
    x, y = _samples(team, "the team's samples"), _samples(baseline, "the baseline's samples")
    if x.size != y.size:
        raise ValueError(f"a paired comparison needs one baseline sample per team sample: {x.size} against {y.size}")
    groups = _strata_positions(x.size, strata, "a paired comparison")
    labels = np.empty(x.size, dtype=np.intp)
    for index, group in enumerate(groups):
        labels[group] = index
    difference = x - y
    return PairedComparison(
        pairs=int(x.size),
        difference=_interval(lambda at: difference[at].mean(axis=-1), groups, confidence, resamples, seed),
        probability_of_improvement=_interval(_improvement_shares(x, y, labels), groups, confidence, resamples, seed),
    )


def compared_word(comparison: PairedComparison, higher: str = "more", lower: str = "fewer",
                  unresolved: str = "not resolved") -> str:
    """The word a claim may use for ``comparison``: ``higher`` or ``lower`` only where the paired difference's
    interval excludes zero, else ``unresolved``."""
    return {"higher": higher, "lower": lower, "unresolved": unresolved}[comparison.direction]


__all__ = [
    "CONFIDENCE",
    "IQM_CUT",
    "RESAMPLES",
    "Direction",
    "Estimate",
    "PairedComparison",
    "SeedStatistics",
    "compared_word",
    "iqm",
    "paired_comparison",
    "probability_of_improvement",
    "seed_statistics",
]
