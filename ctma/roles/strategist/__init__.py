"""The strategist (CTMA step 4): perceive the problem, then pick the leader and follower policies for it.

One room per concern, none naming a game:

* :mod:`~ctma.roles.strategist.perception` — :func:`perceive`: the favourability goal and the features
  (:data:`FEATURE_NAMES`) a master policy needs to tell problems apart, read off the protocol's map.
* :mod:`~ctma.roles.strategist.candidates` — the candidate (leader, follower) pairs
  (:class:`CandidateSetConfig`; followers are registry roles, scripted ones in :mod:`ctma.roles.scripted`).
* :mod:`~ctma.roles.strategist.master_policy` — :class:`MasterPolicy`, a softmax-linear policy over the
  features fitted to a payoff table.
* :mod:`~ctma.roles.strategist.base` — :class:`StrategistConfig` and :class:`CandidateStrategist`, the base of
  the strategists that choose among candidate pairs.
* :mod:`~ctma.roles.strategist.strategists` — ``"fixed"`` (:class:`FixedStrategist`).
* :mod:`~ctma.roles.strategist.simulate` — ``"simulate"`` (:class:`SimulateStrategist`), for any game: every
  candidate pair played in the sims the scouts built, the pick lexicographic in success, then food.
* :mod:`~ctma.roles.strategist.lesson` — :class:`LessonCandidates`: the pairs of a pipeline's lesson.
* :mod:`~ctma.roles.strategist.objective` — :class:`Objective`: the score a strategist optimises, stated once
  (weights, or a lexicographic order with caps), for every strategist that scores pairs and for the report.

The Crossing's strategists are the game's own (:mod:`ctma.games.crossing.strategist`, registered with the game):
``"master-policy"`` (:class:`~ctma.games.crossing.strategist.MasterPolicyStrategist`, learned on a family of
Crossing variants where no fixed pair is right everywhere: every candidate pair plays every training variant,
the policy is fitted to that payoff table, and the report compares, on held-out variants, the strategist's
choice with every fixed choice and with the best choice per variant) and ``"rehearsal"``. Their names (and the
Crossing's ``FoodSeekingActor``) are still importable from here, and the modules ``features``, ``payoffs``,
``training`` and ``rehearsal`` from their old paths (deprecated).
"""

from __future__ import annotations

from typing import Any

from ctma.roles.strategist.base import CandidateStrategist, StrategistConfig
from ctma.roles.strategist.candidates import (
    CandidateSetConfig,
    FollowerCandidate,
    LeaderCandidate,
    candidate_team,
    default_candidates,
    make_candidate_follower,
    make_candidate_leader,
    pair_name,
)
from ctma.roles.strategist.lesson import LessonCandidates
from ctma.roles.strategist.master_policy import MasterPolicy, MasterPolicyConfig
from ctma.roles.strategist.objective import Criterion, LexicographicScore, Objective, lexicographic, objective_of
from ctma.roles.strategist.perception import (
    FEATURE_NAMES,
    PerceivedProblem,
    Terrain,
    perceive,
    register_perception_source,
    terrain_of,
)
from ctma.roles.strategist.simulate import (
    SimulateStrategist,
    SimulateTrainConfig,
    SimulationSettings,
    SimulationTable,
    select_sims,
    simulate_pairs,
    success_of,
)
from ctma.roles.strategist.strategists import FixedStrategist

MOVED_TO_THE_CROSSING: dict[str, str] = {
    "EvaluationSettings": "ctma.games.crossing.strategist.payoffs",
    "PayoffTable": "ctma.games.crossing.strategist.payoffs",
    "payoff_table": "ctma.games.crossing.strategist.payoffs",
    "MasterPolicyStrategist": "ctma.games.crossing.strategist.strategists",
    "RehearsalStrategist": "ctma.games.crossing.strategist.rehearsal",
    "perceived_variant": "ctma.games.crossing.strategist.rehearsal",
    "rehearse": "ctma.games.crossing.strategist.rehearsal",
    "StrategistReport": "ctma.games.crossing.strategist.training",
    "StrategistTrainConfig": "ctma.games.crossing.strategist.training",
    "VariantOutcome": "ctma.games.crossing.strategist.training",
    "report_on": "ctma.games.crossing.strategist.training",
    "train_strategist": "ctma.games.crossing.strategist.training",
    "FoodSeekingActor": "ctma.games.crossing.scripted",
}
"""Names this package used to give that are the Crossing's, with the module they live in now."""


def __getattr__(name: str) -> Any:
    """The deprecated import path of the Crossing's strategist names."""
    if name in MOVED_TO_THE_CROSSING:
        from ctma.games.crossing import scripted
        from ctma.games.crossing.strategist import payoffs, rehearsal, strategists, training

        homes = {module.__name__: module for module in (scripted, payoffs, rehearsal, strategists, training)}
        return getattr(homes[MOVED_TO_THE_CROSSING[name]], name)
    raise AttributeError(f"module 'ctma.roles.strategist' has no attribute {name!r}")


__all__ = [
    "FEATURE_NAMES",
    "CandidateSetConfig",
    "CandidateStrategist",
    "Criterion",
    "FixedStrategist",
    "FollowerCandidate",
    "LeaderCandidate",
    "LessonCandidates",
    "LexicographicScore",
    "MasterPolicy",
    "MasterPolicyConfig",
    "Objective",
    "PerceivedProblem",
    "SimulateStrategist",
    "SimulateTrainConfig",
    "SimulationSettings",
    "SimulationTable",
    "StrategistConfig",
    "Terrain",
    "candidate_team",
    "default_candidates",
    "make_candidate_follower",
    "lexicographic",
    "make_candidate_leader",
    "objective_of",
    "pair_name",
    "perceive",
    "register_perception_source",
    "select_sims",
    "simulate_pairs",
    "success_of",
    "terrain_of",
]
