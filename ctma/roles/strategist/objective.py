"""The score a strategist optimises, stated once (:class:`Objective`): a weighted sum of metrics, or a
lexicographic order of them.

Two config forms, one meaning for every strategist that scores candidate pairs (``simulate``, the Crossing's
``rehearsal`` and the master policy's training targets) and for the pipeline's report, which judges the chosen
team on the same score:

* weighted — ``score: {crossed: 1.0, apples_per_agent: 0.25, speed: 0.0}``: one number per pair, the weighted sum
  of the metrics' means;
* lexicographic — ``score: {lexicographic: [{metric: crossed, at_least: 9.5}, {metric: apples_per_agent}]}``:
  pairs compared by the first criterion's mean, capped at ``at_least`` when given (every value at or above it
  counts the same), then by the next criterion among the pairs that tie, and so on. No weight stands between the
  criteria.

Metric names are the game's: its success metric's name (the Crossing's ``crossed``; ``success`` names it in any
game), ``apples_per_agent`` (or ``food``: food eaten per agent) and ``speed`` (1 - the step at which more than
half the team had succeeded / the episode's steps, 0 if it never did). A name the game lacks is refused in one
line naming the allowed ones (:meth:`Objective.check`).

Where one number per pair is needed — a share of the best per-variant choice, the master policy's fit — a
lexicographic objective gives:

* :meth:`Objective.scalar`: its first criterion (capped), the criterion the objective is stated for; the
  later criteria only break its ties;
* :meth:`Objective.rank_scores`: per set of pairs (one variant), the share of the other pairs each pair is at
  least as good as, in the lexicographic order (1 for a best pair, 0 for the worst), which the master policy
  fits as its normalised scores, so its targets follow the lexicographic order exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field, ValidationError, field_validator

from ctma.config import ConfigError, StrictModel, format_validation_error

FOOD = "apples_per_agent"
"""The canonical name of food eaten per agent (``food`` is its alias)."""
SPEED = "speed"
"""The early-majority bonus: 1 - (step at which more than half the team had succeeded) / steps, else 0."""
SUCCESS = "success"
"""The alias of the game's success metric in any game."""
ALIASES: dict[str, str] = {"food": FOOD}
"""Other names of the canonical metric names (``success`` is resolved to the game's success metric)."""


class Criterion(StrictModel):
    """One criterion of a lexicographic objective: a metric, optionally capped."""

    metric: str = Field(..., min_length=1, description="the metric's name: the game's success metric, food, speed")
    at_least: float | None = Field(
        None, description="enough of it: every value at or above counts the same (the next criterion decides)"
    )


class LexicographicScore(StrictModel):
    """``score: {lexicographic: [{metric, at_least}, ...]}``: the criteria, most important first."""

    lexicographic: list[Criterion] = Field(..., min_length=1, description="the criteria, most important first")

    @field_validator("lexicographic")
    @classmethod
    def _once_each(cls, criteria: list[Criterion]) -> list[Criterion]:
        names = [ALIASES.get(c.metric, c.metric) for c in criteria]
        if len(set(names)) != len(names):
            raise ValueError(f"lexicographic names a metric twice: {[c.metric for c in criteria]}")
        return criteria


ScoreForm = LexicographicScore | Mapping[str, float] | Any
"""What a ``score:`` section may hold: a :class:`LexicographicScore`, a mapping of weights, or a model whose
fields are the weights (the Crossing's :class:`~ctma.eval.leader.LeaderScore`)."""


@dataclass(frozen=True)
class Objective:
    """The score a strategist optimises (see the module doc). Build it with :func:`objective_of`.

    Attributes:
        weights: A weighted objective's weights by metric name (empty for a lexicographic one).
        criteria: A lexicographic objective's criteria, most important first (empty for a weighted one).
        success: The game's success metric's name, which ``success`` resolves to.
    """

    weights: tuple[tuple[str, float], ...] = ()
    criteria: tuple[Criterion, ...] = ()
    success: str = "crossed"

    @property
    def lexicographic(self) -> bool:
        """Whether pairs are compared criterion by criterion."""
        return bool(self.criteria)

    def _name(self, metric: str) -> str:
        metric = ALIASES.get(metric, metric)
        return self.success if metric == SUCCESS else metric

    def metrics(self) -> list[str]:
        """The canonical names of the metrics it reads, in its order."""
        if self.lexicographic:
            return [self._name(c.metric) for c in self.criteria]
        return [self._name(name) for name, _ in self.weights]

    def allowed(self) -> list[str]:
        """The metric names a game with this success metric offers."""
        return [self.success, FOOD, SPEED]

    def check(self, what: str = "score") -> Objective:
        """Itself, once every metric it names is the game's.

        Raises:
            ConfigError: Naming the first unknown metric and the allowed ones, in one line.
        """
        allowed = self.allowed()
        names = self.metrics()
        if len(set(names)) != len(names):
            raise ConfigError(
                f"{what}: names a metric twice: {names} (aliases: food = {FOOD}, {SUCCESS} = {self.success})"
            )
        for metric in names:
            if metric not in allowed:
                raise ConfigError(
                    f"{what}: unknown metric {metric!r}; allowed: {', '.join(allowed)} "
                    f"(aliases: food = {FOOD}, {SUCCESS} = {self.success})"
                )
        return self

    def keys(self, values: Mapping[str, Any]) -> np.ndarray:
        """Float (K, C): each pair's comparison key, higher better, criterion by criterion (a weighted
        objective's one column: its sum).

        Args:
            values: The means per pair (float (K,)) by metric name; ``food``/``success`` aliases allowed.

        Raises:
            ConfigError: If a metric the objective reads is missing from ``values``.
        """
        if not self.lexicographic:
            return self.scalar(values)[:, None]
        columns = []
        for criterion in self.criteria:
            column = self._column(values, criterion.metric)
            if criterion.at_least is not None:
                column = np.minimum(column, criterion.at_least)
            columns.append(column)
        return np.stack(columns, axis=1)

    def scalar(self, values: Mapping[str, Any]) -> np.ndarray:
        """Float (K,): one number per pair: the weighted sum, or a lexicographic objective's first criterion
        (capped at its ``at_least``)."""
        if self.lexicographic:
            return self.keys(values)[:, 0]
        total: np.ndarray | float = 0.0
        for name, weight in self.weights:
            if weight != 0.0:
                total = total + weight * self._column(values, name)
        size = len(next(iter(self._resolved(values).values())))
        return np.broadcast_to(np.asarray(total, dtype=np.float64), (size,)).copy()

    def ranking(self, values: Mapping[str, Any]) -> list[int]:
        """Pair indices, best first; pairs that tie on every criterion stay in candidate order."""
        keys = self.keys(values)
        return sorted(range(len(keys)), key=lambda k: tuple(-keys[k]))  # stable: ties keep candidate order

    def best(self, values: Mapping[str, Any]) -> int:
        """The index of the pair it ranks first."""
        return self.ranking(values)[0]

    def compare(self, a: Mapping[str, float], b: Mapping[str, float]) -> int:
        """+1 if ``a`` is better than ``b``, -1 if worse, 0 if they tie (one pair's means each)."""
        keys = self.keys({name: [a[name], b[name]] for name in a if name in b})
        for left, right in zip(keys[0], keys[1], strict=True):
            if left != right:
                return 1 if left > right else -1
        return 0

    def deciding(self, a: Mapping[str, float], b: Mapping[str, float]) -> str | None:
        """The metric that decides between two pairs' means (the first criterion where they differ; a
        weighted objective's: none, its sum decides)."""
        if not self.lexicographic:
            return None
        keys = self.keys({name: [a[name], b[name]] for name in a if name in b})
        for criterion, left, right in zip(self.criteria, keys[0], keys[1], strict=True):
            if left != right:
                return self._name(criterion.metric)
        return None

    def rank_scores(self, values: Mapping[str, Any]) -> np.ndarray:
        """Float (K,) in [0, 1]: the share of the other pairs each pair is at least as good as (1: a best
        pair; all 1 when every pair ties). A weighted objective's: its sums, unchanged."""
        if not self.lexicographic:
            return self.scalar(values)
        keys = [tuple(row) for row in self.keys(values)]
        size = len(keys)
        if size == 1:
            return np.ones(1)
        return np.asarray([sum(mine >= other for other in keys) - 1 for mine in keys], dtype=np.float64) / (size - 1)

    def describe(self, labels: Mapping[str, str] | None = None) -> str:
        """In words: ``agents crossed (enough at 9.5), then apples per agent`` or ``1 × crossed + 0.25 ×
        apples_per_agent``."""
        labels = dict(labels or {})
        if self.lexicographic:
            words = []
            for criterion in self.criteria:
                name = self._name(criterion.metric)
                label = labels.get(name, name.replace("_", " "))
                words.append(label if criterion.at_least is None else f"{label} (enough at {criterion.at_least:g})")
            return ", then ".join(words) + " (lexicographic)"
        terms = [f"{weight:g} × {self._name(name)}" for name, weight in self.weights if weight != 0.0]
        return " + ".join(terms) if terms else "0"

    def _resolved(self, values: Mapping[str, Any]) -> dict[str, np.ndarray]:
        return {self._name(name): np.asarray(column, dtype=np.float64).reshape(-1) for name, column in values.items()}

    def _column(self, values: Mapping[str, Any], metric: str) -> np.ndarray:
        resolved = self._resolved(values)
        name = self._name(metric)
        if name not in resolved:
            raise ConfigError(f"the objective reads {name!r}, which was not measured; measured: {', '.join(resolved)}")
        return resolved[name]


def objective_of(score: ScoreForm, success: str = "crossed", what: str = "score") -> Objective:
    """The :class:`Objective` of a ``score:`` section, its metric names checked against the game's.

    Args:
        score: A :class:`LexicographicScore` (or its mapping), a mapping of weights, or a model whose fields are
            the weights (the Crossing's ``LeaderScore``).
        success: The game's success metric's name (the Crossing's ``crossed``).
        what: How the error names the section.

    Raises:
        ConfigError: For an unknown metric (naming the allowed ones) or a malformed section, in one line.
    """
    if isinstance(score, Mapping) and "lexicographic" in score:
        try:
            score = LexicographicScore.model_validate(dict(score))
        except ValidationError as error:
            problems = format_validation_error(error, LexicographicScore).splitlines()[1:]
            raise ConfigError(f"{what}: {'; '.join(p.strip() for p in problems)}") from None
    if isinstance(score, LexicographicScore):
        return Objective(criteria=tuple(score.lexicographic), success=success).check(what)
    weights = dict(score) if isinstance(score, Mapping) else score.model_dump()
    bad = [name for name, weight in weights.items() if not isinstance(weight, (int, float)) or math.isnan(weight)]
    if bad:
        raise ConfigError(f"{what}: the weight of {bad[0]!r} is not a number; a weighted score maps metrics to numbers")
    return Objective(weights=tuple((k, float(v)) for k, v in weights.items()), success=success).check(what)


def lexicographic(*criteria: str | tuple[str, float], success: str = "crossed") -> Objective:
    """A lexicographic objective from metric names (or ``(name, at_least)``), most important first."""
    built = [Criterion(metric=c) if isinstance(c, str) else Criterion(metric=c[0], at_least=c[1]) for c in criteria]
    return objective_of(LexicographicScore(lexicographic=built), success)


__all__ = [
    "ALIASES",
    "FOOD",
    "SPEED",
    "SUCCESS",
    "Criterion",
    "LexicographicScore",
    "Objective",
    "lexicographic",
    "objective_of",
]
