"""The Crossing's payoff tables: every candidate pair played on every variant of the game (:func:`payoff_table`),
each episode scored by a :class:`~ctma.eval.leader.LeaderScore` mixing agents crossed, apples per agent and speed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.eval.budget import budget_field
from ctma.eval.leader import LeaderScore, evaluate_leader
from ctma.games.crossing.config import CrossingConfig, check_config_fields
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
from ctma.roles.world import DEFAULT_WINDOW
from ctma.seeding import derive_seed

# ---------------------------------------------------------------------- payoffs


class PayoffTable(StrictModel):
    """Scores of every candidate pair on every variant.

    Attributes:
        variants: Variant names (rows).
        pairs: Pair names ``"leader+follower"`` (columns).
        scores: Mean episode score, ``scores[v][k]``.
        crossed: Mean agents crossed.
        apples_per_agent: Mean apples per agent.
        features: Each variant's perception features (:data:`FEATURE_NAMES` order).
    """

    variants: list[str]
    pairs: list[str]
    scores: list[list[float]]
    crossed: list[list[float]]
    apples_per_agent: list[list[float]]
    features: list[list[float]]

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
    score: LeaderScore = Field(default_factory=LeaderScore)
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


def payoff_table(
    variants: Sequence[Variant],
    candidates: CandidateSetConfig,
    settings: EvaluationSettings | None = None,
    seed: int = 0,
    progress: Callable[[str, str, dict[str, Any]], None] | None = None,
) -> PayoffTable:
    """Play every candidate pair on every variant (:func:`~ctma.roles.leaders.evaluate_leader`, one batch).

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
    pairs = candidates.pair_list()
    scores, crossed, apples, features = [], [], [], []
    for variant in variants:
        config = variant.config(**settings.game, episode_length=settings.steps)
        problem = perceive(variant, settings.window, settings.near_spawn)
        features.append(problem.feature_vector().tolist())
        row_s, row_c, row_a = [], [], []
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
                score=settings.score,
            )
            row_s.append(result["score_mean"])
            row_c.append(result["crossed_mean"])
            row_a.append(result["apples_per_agent_mean"])
            if progress is not None:
                progress(variant.name, pair_name(choice), result)
        scores.append(row_s)
        crossed.append(row_c)
        apples.append(row_a)
    return PayoffTable(
        variants=[v.name for v in variants],
        pairs=[pair_name(c) for c in pairs],
        scores=scores,
        crossed=crossed,
        apples_per_agent=apples,
        features=features,
    )


__all__ = ["EvaluationSettings", "PayoffTable", "payoff_table"]
