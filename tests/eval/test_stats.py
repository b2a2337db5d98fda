"""ctma.eval.stats: the mean and IQM over seeds with stratified-bootstrap intervals, paired differences, the
probability of improvement and the words a claim may use."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ctma.eval.stats import (
    compared_word,
    iqm,
    paired_comparison,
    probability_of_improvement,
    seed_statistics,
)


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    values = [100.0, 0.0, 6.0, 1.0, 5.0, 2.0, -50.0, 3.0]
    middle = sorted(values)[2:6]
    assert iqm(values) == pytest.approx(sum(middle) / 4)
    assert iqm([1.0, 2.0, 9.0]) == pytest.approx(4.0)  # fewer than four samples: nothing is cut


def test_the_intervals_are_seeded_and_hold_the_statistic() -> None:
    values = np.random.default_rng(3).normal(10, 2, size=12)
    first, again = seed_statistics(values, seed=7), seed_statistics(values, seed=7)
    other = seed_statistics(values, seed=8)
    assert first == again
    assert (other.mean.low, other.mean.high) != (first.mean.low, first.mean.high)
    for estimate in (first.mean, first.iqm):
        assert estimate.low < estimate.value < estimate.high
    assert first.mean.value == pytest.approx(values.mean())
    assert first.samples == 12


def test_three_seeds_give_an_interval_from_the_lowest_to_the_highest() -> None:
    """With 3 samples a resample repeats one sample three times with probability 1/27 > 2.5%, so the 95%
    percentile interval of the mean runs from the smallest sample to the largest."""
    stats = seed_statistics([9.63, 9.93, 9.83])
    assert (stats.mean.low, stats.mean.high) == pytest.approx((9.63, 9.93))


def test_strata_are_resampled_within_themselves() -> None:
    """Two evaluation seeds at different levels: resampling across them mixes the levels (a wide interval);
    within them each keeps its three samples (a narrow one around the same mean)."""
    values = [0.0, 0.1, 0.2, 10.0, 10.1, 10.2]
    strata = ["a", "a", "a", "b", "b", "b"]
    plain, stratified = seed_statistics(values), seed_statistics(values, strata)
    assert plain.mean.value == stratified.mean.value == pytest.approx(5.1)
    assert stratified.mean.high - stratified.mean.low < 0.25
    assert plain.mean.high - plain.mean.low > 4


def test_pairing_resolves_a_difference_that_the_seeds_spread_hides() -> None:
    baseline = [10.0, 20.0, 30.0, 40.0]
    team = [b + 1.0 for b in baseline]
    comparison = paired_comparison(team, baseline)
    assert comparison.difference.value == pytest.approx(1.0)
    assert (comparison.difference.low, comparison.difference.high) == pytest.approx((1.0, 1.0))
    assert comparison.direction == "higher" and compared_word(comparison) == "more"
    # Unpaired, the two sides' intervals overlap almost wholly.
    team_stats, base_stats = seed_statistics(team), seed_statistics(baseline)
    assert team_stats.mean.low < base_stats.mean.high
    assert comparison.probability_of_improvement.value == pytest.approx(probability_of_improvement(team, baseline))


def test_a_difference_of_both_signs_is_not_resolved() -> None:
    """The moonshot's apples per agent against the same-seed baseline's, seeds 0-2 (docs/results/moonshot.json):
    -1.84, +3.78, +1.25."""
    team, baseline = [37.0967, 37.38, 36.8267], [38.9333, 33.5967, 35.58]
    comparison = paired_comparison(team, baseline)
    assert comparison.difference.low < 0 < comparison.difference.high
    assert comparison.direction == "unresolved"
    assert compared_word(comparison, "more", "fewer", "not resolved") == "not resolved"
    assert compared_word(paired_comparison(baseline[1:], [b + 5 for b in baseline[1:]])) == "fewer"


def test_probability_of_improvement_counts_every_pair_ties_half() -> None:
    team, baseline = [3.0, 1.0, 2.0, 2.0], [2.0, 0.0, 4.0, 2.0]
    by_hand = sum(1.0 if x > y else 0.5 if x == y else 0.0 for x, y in itertools.product(team, baseline)) / 16
    assert probability_of_improvement(team, baseline) == pytest.approx(by_hand)
    assert probability_of_improvement([5.0, 6.0], [1.0, 2.0]) == 1.0
    assert probability_of_improvement([1.0, 1.0], [1.0, 1.0]) == 0.5
    # Per stratum, then averaged: stratum a wins every pair, stratum b none.
    assert probability_of_improvement([5.0, 6.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0], ["a", "a", "b", "b"]) == 0.5
    comparison = paired_comparison([5.0, 6.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0], ["a", "a", "b", "b"])
    assert comparison.probability_of_improvement.value == 0.5
    # Each stratum's resampled pairs win all (a) or none (b) of theirs: the interval is the point.
    assert (comparison.probability_of_improvement.low, comparison.probability_of_improvement.high) == (0.5, 0.5)


def test_without_a_spread_to_resample_there_is_no_interval_and_no_claim() -> None:
    one = seed_statistics([5.0])
    assert one.samples == 1 and math.isnan(one.mean.low) and not one.mean.has_interval
    assert one.mean.text() == "5.00"
    # One sample per stratum: nothing to resample within any.
    per_stratum = paired_comparison([2.0, 3.0, 4.0], [0.0, 0.0, 0.0], ["s0", "s1", "s2"])
    assert not per_stratum.difference.has_interval and per_stratum.direction == "unresolved"
    assert compared_word(paired_comparison([6.0], [5.0])) == "not resolved"
    assert seed_statistics([1.0, 2.0]).mean.text(1) == "1.5 [1.0, 2.0]"


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: paired_comparison([1.0, 2.0], [1.0]), "one baseline sample per team sample: 2 against 1"),
        (lambda: seed_statistics([]), "non-empty"),
        (lambda: seed_statistics([1.0, math.nan]), "finite"),
        (lambda: seed_statistics([1.0, 2.0], strata=["a"]), "1 strata labels for 2 samples"),
        (lambda: probability_of_improvement([1.0], [1.0, 2.0]), "the team has 1 samples and the baseline 2"),
    ],
)
def test_bad_input_is_named(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()
