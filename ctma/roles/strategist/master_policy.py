"""The master policy (:class:`MasterPolicy`): a softmax-linear policy over the standardised perception
features that picks one candidate pair, fitted to a payoff table.

The default objective is a cross-entropy to *soft* targets — a softmax of each variant's range-normalised
scores at a low temperature — so that near-ties between pairs do not force arbitrary labels
(``objective="cross_entropy"``). The alternative, ``"expected_score"``, is the full-information
contextual-bandit policy gradient: maximise the policy's expected normalised score. Both are deterministic
full-batch gradient descent from zero weights.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from ctma.config import ConfigError, StrictModel, build
from ctma.roles.strategist.perception import FEATURE_NAMES

# ---------------------------------------------------------------------- the master policy


class MasterPolicyConfig(StrictModel):
    """How the softmax-linear master policy is fitted (full-batch gradient descent from zero weights)."""

    targets: Literal["rank", "score"] = Field(
        "rank",
        description="what a lexicographic objective's payoff table is fitted to: rank: each variant's rank scores "
        "in the objective's order; score: the cells' scores (its first criterion, capped), whose differences "
        "say how much a choice matters",
    )
    objective: Literal["cross_entropy", "expected_score"] = Field(
        "cross_entropy",
        description="cross_entropy: to soft targets softmax(normalised score / target_temperature); "
        "expected_score: maximise the expected normalised score (contextual-bandit policy gradient)",
    )
    target_temperature: float = Field(0.05, gt=0.0, description="softness of the cross-entropy targets")
    normalise: bool = Field(
        True,
        description="true: each variant's scores range-normalised to [0, 1], so every variant counts the same; "
        "false (expected_score only): the scores' own differences, so a variant weighs by how much its choice "
        "matters",
    )
    l2: float = Field(1e-2, ge=0.0, description="weight decay on the non-bias weights")
    lr: float = Field(0.5, gt=0.0)
    iterations: int = Field(3000, ge=1, le=1_000_000)

    @model_validator(mode="after")
    def _normalised_cross_entropy(self) -> MasterPolicyConfig:
        if not self.normalise and self.objective != "expected_score":
            raise ValueError("normalise=false needs objective=expected_score (cross-entropy targets are normalised)")
        return self


class MasterPolicy:
    """A softmax-linear policy over standardised perception features, one logit per candidate pair.

    Args:
        pairs: The candidate pair names, one per output.
        feature_names: The feature names, one per input (default :data:`FEATURE_NAMES`).
        config: How :meth:`fit` trains.
    """

    def __init__(
        self,
        pairs: Sequence[str],
        feature_names: Sequence[str] = FEATURE_NAMES,
        config: MasterPolicyConfig | None = None,
    ) -> None:
        if len(pairs) == 0:
            raise ConfigError("a master policy needs at least one candidate pair")
        self.pairs = list(pairs)
        self.feature_names = list(feature_names)
        self.config = config or MasterPolicyConfig()
        F, K = len(self.feature_names), len(self.pairs)
        self.weights = np.zeros((F + 1, K))  # last row: bias
        self.feature_mean = np.zeros(F)
        self.feature_scale = np.ones(F)

    def _design(self, features: np.ndarray) -> np.ndarray:
        features = np.atleast_2d(np.asarray(features, dtype=np.float64))
        if features.shape[1] != len(self.feature_names):
            raise ValueError(f"expected {len(self.feature_names)} features, got {features.shape[1]}")
        standard = (features - self.feature_mean) / self.feature_scale
        return np.column_stack([standard, np.ones(len(standard))])

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """Float (V, K) choice probabilities for features (V, F) (or one vector (F,))."""
        logits = self._design(features) @ self.weights
        logits -= logits.max(axis=1, keepdims=True)
        p = np.exp(logits)
        return p / p.sum(axis=1, keepdims=True)

    def choose(self, features: np.ndarray) -> np.ndarray:
        """Int (V,) indices of the most probable pair (ties: the first)."""
        return self.probabilities(features).argmax(axis=1)

    def fit(self, features: np.ndarray, scores: np.ndarray) -> dict[str, float]:
        """Fit to a payoff table.

        Args:
            features: Float (V, F), one row per variant.
            scores: Float (V, K), each pair's score on each variant (higher is better).

        Returns:
            ``loss`` (final objective), ``accuracy`` (share of variants where the chosen pair is a best one)
            and ``regret`` (mean normalised score lost to the best pair).
        """
        X = np.asarray(features, dtype=np.float64)
        S = np.asarray(scores, dtype=np.float64)
        if X.ndim != 2 or S.ndim != 2 or len(X) != len(S) or S.shape[1] != len(self.pairs):
            raise ValueError(f"features (V, F) and scores (V, {len(self.pairs)}) must agree, got {X.shape}, {S.shape}")
        if len(X) == 0:
            raise ValueError("fit needs at least one variant")
        self.feature_mean = X.mean(axis=0)
        scale = X.std(axis=0)
        self.feature_scale = np.where(scale > 1e-9, scale, 1.0)  # constant features stay as they are
        design = self._design(X)
        low, high = S.min(axis=1, keepdims=True), S.max(axis=1, keepdims=True)
        normalised = (S - low) / np.where(high - low > 1e-12, high - low, 1.0)  # 1 = the variant's best
        cfg = self.config
        # What the expected-score objective maximises: the normalised scores, or the scores less each variant's
        # lowest over the mean range (each variant weighted by its range; the mean scale of 1 keeps ``lr`` apt).
        payoff = normalised if cfg.normalise else (S - low) / max(float((high - low).mean()), 1e-12)
        if cfg.objective == "cross_entropy":
            z = (normalised - 1.0) / cfg.target_temperature
            targets = np.exp(z)
            targets /= targets.sum(axis=1, keepdims=True)
        penalty = np.ones_like(self.weights)
        penalty[-1] = 0.0  # no decay on the bias
        weights = np.zeros_like(self.weights)
        V = len(X)
        loss = math.nan
        for _ in range(cfg.iterations):
            logits = design @ weights
            logits -= logits.max(axis=1, keepdims=True)
            p = np.exp(logits)
            p /= p.sum(axis=1, keepdims=True)
            if cfg.objective == "cross_entropy":
                grad_logits = (p - targets) / V
                loss = float(-(targets * np.log(p + 1e-300)).sum() / V)
            else:
                expected = (p * payoff).sum(axis=1, keepdims=True)
                grad_logits = -p * (payoff - expected) / V  # d(-E[score]) / d logits
                loss = float(-expected.mean())
            grad = design.T @ grad_logits + cfg.l2 * penalty * weights
            loss += 0.5 * cfg.l2 * float((penalty * weights**2).sum())
            weights -= cfg.lr * grad
        self.weights = weights
        chosen = self.choose(X)
        rows = np.arange(V)
        return {
            "loss": loss,
            "accuracy": float(np.mean(S[rows, chosen] >= high[:, 0] - 1e-12)),
            "regret": float(np.mean(1.0 - normalised[rows, chosen])),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return {
            "pairs": self.pairs,
            "feature_names": self.feature_names,
            "config": self.config.model_dump(),
            "weights": self.weights.tolist(),
            "feature_mean": self.feature_mean.tolist(),
            "feature_scale": self.feature_scale.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MasterPolicy:
        """Rebuild from :meth:`to_dict`'s output.

        Raises:
            ConfigError: If a field is missing or the shapes disagree.
        """
        try:
            policy = cls(data["pairs"], data["feature_names"], build(MasterPolicyConfig, dict(data.get("config", {}))))
            weights = np.asarray(data["weights"], dtype=np.float64)
            mean = np.asarray(data["feature_mean"], dtype=np.float64)
            scale = np.asarray(data["feature_scale"], dtype=np.float64)
        except KeyError as error:
            raise ConfigError(f"master policy data is missing {error}") from None
        F, K = len(policy.feature_names), len(policy.pairs)
        if weights.shape != (F + 1, K) or mean.shape != (F,) or scale.shape != (F,):
            raise ConfigError(f"master policy arrays do not match {F} features and {K} pairs")
        policy.weights, policy.feature_mean, policy.feature_scale = weights, mean, scale
        return policy
