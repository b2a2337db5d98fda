"""The Crossing's payoff tables: every candidate pair played on every variant of the game (:func:`payoff_table`),
each cell scored by the strategist's objective (:mod:`ctma.roles.strategist.objective`): a weighted sum of agents
crossed, apples per agent and speed (a :class:`~ctma.eval.leader.LeaderScore`), or a lexicographic order of them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.eval.budget import budget_field
from ctma.eval.leader import LeaderScore, evaluate_leader
from ctma.games.crossing.config import CROSSED, CrossingConfig, check_config_fields
from ctma.games.crossing.strategist.features import perceive
from ctma.games.crossing.variants import Variant
from ctma.roles.base import Actor
from ctma.roles.strategist.candidates import (
    CandidateSetConfig,
    FollowerCandidate,
    make_candidate_follower,
    make_candidate_leader,
    pair_name,
)
from ctma.roles.strategist.objective import LexicographicScore, Objective, objective_of
from ctma.roles.world import DEFAULT_WINDOW
from ctma.seeding import derive_seed

# ---------------------------------------------------------------------- payoffs

SPEED_ONLY = LeaderScore(crossed=0.0, apples_per_agent=0.0, speed=1.0)
"""An episode score that is the speed alone (a lexicographic objective's cells record it)."""


class PayoffTable(StrictModel):
    """Scores of every candidate pair on every variant.

    Attributes:
        variants: Variant names (rows).
        pairs: Pair names ``"leader+follower"`` (columns).
        scores: Mean episode score, ``scores[v][k]``.
        crossed: Mean agents crossed.
        apples_per_agent: Mean apples per agent.
        features: Each variant's perception features (:data:`FEATURE_NAMES` order).
        speed: Mean early-majority bonus (measured where the objective is lexicographic; else ``None``).
    """

    variants: list[str]
    pairs: list[str]
    scores: list[list[float]]
    crossed: list[list[float]]
    apples_per_agent: list[list[float]]
    features: list[list[float]]
    speed: list[list[float]] | None = None

    def values(self, variant: int) -> dict[str, np.ndarray]:
        """The pairs' means on one variant by metric name (``crossed``, ``apples_per_agent``, and ``speed`` where
        measured): what an :class:`~ctma.roles.strategist.objective.Objective` compares."""
        row = {
            "crossed": np.asarray(self.crossed[variant], dtype=np.float64),
            "apples_per_agent": np.asarray(self.apples_per_agent[variant], dtype=np.float64),
        }
        if self.speed is not None:
            row["speed"] = np.asarray(self.speed[variant], dtype=np.float64)
        return row

    def best_pairs(self, objective: Objective) -> np.ndarray:
        """Int (V,): per variant, the pair ``objective`` ranks first (ties: the first in candidate order); a
        weighted objective's is the highest score (the cells' mean episode scores)."""
        if not objective.lexicographic:
            return self.score_array().argmax(axis=1)
        return np.asarray([objective.best(self.values(v)) for v in range(len(self.variants))], dtype=np.int64)

    def fit_scores(self, objective: Objective) -> np.ndarray:
        """Float (V, K): what a master policy is fitted to: a weighted objective's scores, a lexicographic one's
        per-variant rank scores (:meth:`~ctma.roles.strategist.objective.Objective.rank_scores`)."""
        if not objective.lexicographic:
            return self.score_array()
        return np.stack([objective.rank_scores(self.values(v)) for v in range(len(self.variants))])

    def score_array(self) -> np.ndarray:
        """Float (V, K)."""
        return np.asarray(self.scores, dtype=np.float64).reshape(len(self.variants), len(self.pairs))

    def feature_array(self) -> np.ndarray:
        """Float (V, F)."""
        return np.asarray(self.features, dtype=np.float64).reshape(len(self.variants), -1)


class EvaluationSettings(StrictModel):
    """How each pair is played on each variant."""

    episodes: int = budget_field("episodes", 8, "episodes per (variant, pair), one batch", at_most=10_000)
    steps: int = budget_field("steps", 600)
    score: LexicographicScore | LeaderScore = Field(
        default_factory=LeaderScore,
        union_mode="left_to_right",
        description="the objective: weights {crossed, apples_per_agent, speed}, or "
        "{lexicographic: [{metric, at_least}, ...]} (ctma.roles.strategist.objective)",
    )
    game: dict[str, Any] = Field(default_factory=dict, description="other CrossingConfig fields (e.g. rules)")
    window: tuple[int, int] = DEFAULT_WINDOW
    near_spawn: int = Field(12, ge=0)

    @field_validator("game")
    @classmethod
    def _game_fields(cls, game: dict[str, Any]) -> dict[str, Any]:
        owned = sorted({"map", "episode_length"} & set(game))
        if owned:
            raise ValueError(f"game may not set {owned}: each variant has its map, and `steps` is the length")
        return check_config_fields(game)

    @field_validator("score", mode="before")
    @classmethod
    def _crossing_metrics(cls, score: Any) -> Any:
        # One form or the other by its key, each metric checked against the Crossing's names, in one line.
        if isinstance(score, dict):
            try:
                objective_of(score, CROSSED)
            except ConfigError as error:
                raise ValueError(str(error).removeprefix("score: ")) from None
            if "lexicographic" in score:
                return LexicographicScore.model_validate(score)
        return score

    def objective(self) -> Objective:
        """The score each cell is ranked by (:mod:`ctma.roles.strategist.objective`)."""
        return objective_of(self.score, CROSSED)


def payoff_table(
    variants: Sequence[Variant],
    candidates: CandidateSetConfig,
    settings: EvaluationSettings | None = None,
    seed: int = 0,
    progress: Callable[[str, str, dict[str, Any]], None] | None = None,
) -> PayoffTable:
    """Play every candidate pair on every variant (:func:`~ctma.roles.leaders.evaluate_leader`, one batch).

    A cell's score is its mean episode score for a weighted objective (a :class:`~ctma.eval.leader.LeaderScore`),
    and a lexicographic objective's :meth:`~ctma.roles.strategist.objective.Objective.scalar` of the cell's
    means (its first criterion, capped) otherwise, with the cells' speed measured too.

    The leader goes to the perceived goal of each variant; the crossed region is the variant's rich region
    (none: nobody crosses). Episode seeds derive from ``seed``, the variant and the pair, so cells are
    reproducible one by one.

    Args:
        variants: The games.
        candidates: The pairs.
        settings: Episodes, steps, score.
        seed: Root seed.
        progress: Called with (variant name, pair name, evaluation dict) after each cell.
    """
    if not variants:
        raise ConfigError("payoff_table needs at least one variant")
    settings = settings or EvaluationSettings()
    objective = settings.objective()
    # A lexicographic objective reads the means; the episodes' score is then the speed, which it may name.
    episode_score = SPEED_ONLY if objective.lexicographic else settings.score
    pairs = candidates.pair_list()
    scores, crossed, apples, features, speeds = [], [], [], [], []
    for variant in variants:
        config = variant.config(**settings.game, episode_length=settings.steps)
        problem = perceive(variant, settings.window, settings.near_spawn)
        features.append(problem.feature_vector().tolist())
        row_s, row_c, row_a, row_v = [], [], [], []
        for choice in pairs:
            leader = make_candidate_leader(candidates.leader(choice.leader_id))
            follower = candidates.follower(choice.follower_id)
            cell_seed = derive_seed(seed, "payoff", variant.name, pair_name(choice))

            def factory(
                num_envs: int,
                actor_seed: int,
                follower: FollowerCandidate = follower,
                config: CrossingConfig = config,
            ) -> Actor:
                return make_candidate_follower(follower, config, actor_seed)

            result = evaluate_leader(
                leader,
                factory,
                config,
                settings.episodes,
                settings.steps,
                variant.rich_region,
                cell_seed,
                problem=problem,
                score=episode_score,
            )
            row_c.append(result["crossed_mean"])
            row_a.append(result["apples_per_agent_mean"])
            if objective.lexicographic:
                row_v.append(result["score_mean"])
                means = {"crossed": [row_c[-1]], "apples_per_agent": [row_a[-1]], "speed": [row_v[-1]]}
                row_s.append(float(objective.scalar(means)[0]))
            else:
                row_s.append(result["score_mean"])
            if progress is not None:
                progress(variant.name, pair_name(choice), result)
        scores.append(row_s)
        crossed.append(row_c)
        apples.append(row_a)
        speeds.append(row_v)
    return PayoffTable(
        variants=[v.name for v in variants],
        pairs=[pair_name(c) for c in pairs],
        scores=scores,
        crossed=crossed,
        apples_per_agent=apples,
        features=features,
        speed=speeds if objective.lexicographic else None,
    )


__all__ = ["EvaluationSettings", "PayoffTable", "payoff_table"]
