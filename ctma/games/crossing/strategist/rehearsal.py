"""A strategist that rehearses before it chooses: every candidate pair played in a sim of the perceived map.

:class:`RehearsalStrategist` (registry id ``"rehearsal"``) is a :class:`MasterPolicyStrategist` whose
:meth:`~RehearsalStrategist.choose` does not read the answer off features: for the problem it perceives it
builds the game of the perceived map (:func:`perceived_variant`: the map text the scouts saw, the goal zone as
the crossed region when the goal lies away from the spawn's food), plays every candidate pair there
(:func:`~ctma.games.crossing.strategist.payoffs.payoff_table`, ``rehearsal.episodes`` episodes each) and picks the best
score. It is what the scouts' sims are for, applied to the choice itself: the choice is as good as the
perception and costs one payoff row per decision (every pair, ``rehearsal.episodes`` episodes of
``rehearsal.steps`` steps). Without a perceived map (a plain :class:`~ctma.roles.world.Problem`) it falls back on
its master policy, which it trains as the master-policy strategist does; its report gives both held-out ratios.

It is the Crossing's: the game it rehearses in is a Crossing variant built from the perceived map text. On any
game, :class:`~ctma.roles.strategist.simulate.SimulateStrategist` (``"simulate"``) plays the candidates in the
sims the scouts built instead; ``rehearsal`` stays registered, with its config and its picks, for the
Crossing's configs and published results.

Example (a pipeline's strategist section)::

    strategist:
      id: rehearsal
      train: {variants: 16, rehearsal: {episodes: 8, steps: 500}}
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field, model_validator

from ctma.games.crossing.config import CROSSED
from ctma.games.crossing.strategist.features import PerceivedProblem, perceive
from ctma.games.crossing.strategist.payoffs import EvaluationSettings, PayoffTable, payoff_table
from ctma.games.crossing.strategist.strategists import MasterPolicyStrategist, StrategistConfig
from ctma.games.crossing.strategist.training import (
    MasterPolicyTrainConfig,
    fit_master_policy,
    held_out_variants,
    learned_strategist,
    report_choices,
)
from ctma.games.crossing.variants import Variant
from ctma.roles.base import PolicyChoice, register_role
from ctma.roles.strategist.candidates import CandidateSetConfig, pair_name
from ctma.roles.strategist.objective import Objective
from ctma.roles.trainable import LearnedStrategist, StrategistLesson
from ctma.roles.world import Problem
from ctma.seeding import derive_seed


def perceived_variant(problem: PerceivedProblem) -> Variant:
    """The game of a perceived map, as a variant: its map text, and as its rich (crossed) region the goal zone
    when the goal is worth the trip (``food_gain > 0``: richer than any window near the spawn), else none.

    Raises:
        ValueError: If the problem carries no perceived map.
    """
    if not problem.map_text:
        raise ValueError("the problem carries no perceived map (map_text); perceive a world model or a map")
    worth_the_trip = problem.goal_zone is not None and problem.features.get("food_gain", 0.0) > 0
    return Variant(
        name=f"perceived:{problem.source or 'map'}",
        kind="perceived",
        map_text=problem.map_text,
        rich_region=problem.goal_zone if worth_the_trip else None,
    )


def rehearse(
    problem: PerceivedProblem, candidates: CandidateSetConfig, settings: EvaluationSettings, seed: int
) -> PayoffTable:
    """Every candidate pair played in the game of the perceived map: a payoff table of one row."""
    return payoff_table([perceived_variant(problem)], candidates, settings, seed)


class RehearsalStrategistConfig(StrategistConfig):
    """A rehearsal strategist: the master-policy strategist's fields, how it rehearses and its seed."""

    rehearsal: EvaluationSettings = Field(
        default_factory=EvaluationSettings, description="how each pair is played in the perceived map's game"
    )
    rehearsal_seed: int = Field(0, description="root seed of the rehearsal episodes")


class RehearsalTrainConfig(MasterPolicyTrainConfig):
    """A rehearsal strategist's ``train:`` section: the master policy's, and how it rehearses (default: as
    the payoff tables are played, ``evaluation``)."""

    rehearsal: EvaluationSettings | None = Field(
        None,
        description="episodes, steps, score and game of a rehearsal (default: `evaluation`; its score, unless "
        "stated here, the evaluation's)",
    )

    @model_validator(mode="after")
    def _score_stated_once(self) -> RehearsalTrainConfig:
        # A rehearsal section that states no score ranks by the evaluation's: the score is stated once.
        if self.rehearsal is not None and "score" not in self.rehearsal.model_fields_set:
            self.rehearsal = self.rehearsal.model_copy(update={"score": self.evaluation.score})
        return self

    def scored_by(self, success: str = CROSSED) -> Objective:
        """The score its rehearsals choose by: ``rehearsal.score`` (which defaults to ``evaluation.score``)."""
        return (self.rehearsal or self.evaluation).objective()


@register_role("strategist", "rehearsal", description="plays every candidate pair in the perceived map first")
class RehearsalStrategist(MasterPolicyStrategist):
    """Chooses the pair that scores best in a rehearsal in the perceived map (see the module doc)."""

    Config = RehearsalStrategistConfig
    TrainConfig = RehearsalTrainConfig
    config: RehearsalStrategistConfig

    def rehearsal(self, problem: PerceivedProblem) -> PayoffTable:
        """The rehearsal of every candidate pair for ``problem`` (seeded by the strategist's seed and what was
        perceived)."""
        seed = derive_seed(self.config.rehearsal_seed, "rehearsal", problem.source)
        return rehearse(problem, self.config.candidates, self.config.rehearsal, seed)

    def choose(self, problem: Problem) -> PolicyChoice:
        """The pair the rehearsal ranks first by the rehearsal's objective (``rehearsal.score``: a weighted sum
        or a lexicographic order; ties to the first in candidate order); the master policy's choice without a
        perceived map."""
        if not isinstance(problem, PerceivedProblem) or not problem.map_text:
            return super().choose(problem)
        table = self.rehearsal(problem)
        return self.pairs()[table.best_pairs(self.config.rehearsal.objective())[0]]

    def master_policy_choice(self, problem: Problem) -> PolicyChoice:
        """What its master policy alone picks for ``problem`` (the paper's step 4, reported beside the
        rehearsal's choice)."""
        return super().choose(problem)

    def learn(self, lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> LearnedStrategist:
        """Train the master policy (the fallback) as :class:`MasterPolicyStrategist` does, then report the
        rehearsal's choices on the held-out variants against the same held-out payoff table."""
        master, report = fit_master_policy(lesson, settings)
        rehearsal = getattr(settings, "rehearsal", None) or settings.evaluation
        fields: dict[str, Any] = {
            **master.config.model_dump(),
            "rehearsal": rehearsal.model_dump(),
            "rehearsal_seed": lesson.seed if settings.seed is None else settings.seed,
        }
        strategist = RehearsalStrategist(fields)
        variants = held_out_variants(lesson, settings)
        if lesson.message is not None:
            lesson.message(
                f"strategist: rehearsing {len(strategist.pairs())} pairs on {len(variants)} held-out variants"
            )
        names = [pair_name(pair) for pair in strategist.pairs()]
        chosen = []
        for variant in variants:
            problem = perceive(variant, strategist.config.window, strategist.config.near_spawn)
            chosen.append(names.index(pair_name(strategist.choose(problem))))
        rehearsed = report_choices(
            np.asarray(chosen),
            report.train,
            report.test,
            report.train_fit,
            report.seed,
            report.settings,
            chooser="rehearsal",
            objective=settings.evaluation.objective(),
        )
        update = {"master_policy_ratio": report.ratio, "objective": report.objective}
        return learned_strategist(strategist, rehearsed.model_copy(update=update))


__all__ = [
    "RehearsalStrategist",
    "RehearsalStrategistConfig",
    "RehearsalTrainConfig",
    "perceived_variant",
    "rehearse",
]
