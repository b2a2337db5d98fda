"""The strategist (CTMA step 4): perceive the problem, then pick the leader and follower policies for it.

One room per concern:

* :mod:`~ctma.roles.strategist.features` — :func:`perceive`: the favourability goal and the features
  (:data:`FEATURE_NAMES`) a master policy needs to tell problems apart.
* :mod:`~ctma.roles.strategist.candidates` — the candidate (leader, follower) pairs
  (:class:`CandidateSetConfig`; followers are registry roles, scripted ones in :mod:`ctma.roles.scripted`).
* :mod:`~ctma.roles.strategist.payoffs` — :func:`payoff_table`: every candidate pair on every variant.
* :mod:`~ctma.roles.strategist.master_policy` — :class:`MasterPolicy`, a softmax-linear policy over the
  features fitted to a payoff table.
* :mod:`~ctma.roles.strategist.strategists` — the registered strategists ``"master-policy"``
  (:class:`MasterPolicyStrategist`) and ``"fixed"`` (:class:`FixedStrategist`).
* :mod:`~ctma.roles.strategist.training` — :func:`train_strategist` and its :class:`StrategistReport`.
* :mod:`~ctma.roles.strategist.simulate` — ``"simulate"`` (:class:`SimulateStrategist`), for any game: every
  candidate pair played in the sims the scouts built, the pick lexicographic in success, then food.
* :mod:`~ctma.roles.strategist.lesson` — :class:`LessonCandidates`: the pairs of a pipeline's lesson.
* :mod:`~ctma.roles.strategist.rehearsal` — ``"rehearsal"`` (:class:`RehearsalStrategist`), the Crossing's:
  every candidate pair played in the game of the perceived map before it chooses (kept for its configs and
  published results; a new config on any game uses ``"simulate"``).

The master policy is learned on a family of game variants (:mod:`ctma.games.crossing.variants`) where no fixed
pair is right everywhere: every candidate pair plays every training variant, the policy is fitted to that
table, and the report compares, on held-out variants, the strategist's choice with every fixed choice and with
the best choice per variant.
"""

from __future__ import annotations

from ctma.roles.strategist.candidates import (
    CandidateSetConfig,
    FollowerCandidate,
    FoodSeekingActor,
    LeaderCandidate,
    candidate_team,
    default_candidates,
    make_candidate_follower,
    make_candidate_leader,
    pair_name,
)
from ctma.roles.strategist.features import FEATURE_NAMES, PerceivedProblem, Terrain, perceive, terrain_of
from ctma.roles.strategist.lesson import LessonCandidates
from ctma.roles.strategist.master_policy import MasterPolicy, MasterPolicyConfig
from ctma.roles.strategist.payoffs import EvaluationSettings, PayoffTable, payoff_table
from ctma.roles.strategist.rehearsal import RehearsalStrategist, perceived_variant, rehearse
from ctma.roles.strategist.simulate import (
    SimulateStrategist,
    SimulateTrainConfig,
    SimulationSettings,
    SimulationTable,
    select_sims,
    simulate_pairs,
    success_of,
)
from ctma.roles.strategist.strategists import FixedStrategist, MasterPolicyStrategist, StrategistConfig
from ctma.roles.strategist.training import (
    StrategistReport,
    StrategistTrainConfig,
    VariantOutcome,
    report_on,
    train_strategist,
)

__all__ = [
    "FEATURE_NAMES",
    "CandidateSetConfig",
    "EvaluationSettings",
    "FixedStrategist",
    "FollowerCandidate",
    "FoodSeekingActor",
    "LeaderCandidate",
    "LessonCandidates",
    "MasterPolicy",
    "MasterPolicyConfig",
    "MasterPolicyStrategist",
    "PayoffTable",
    "PerceivedProblem",
    "RehearsalStrategist",
    "SimulateStrategist",
    "SimulateTrainConfig",
    "SimulationSettings",
    "SimulationTable",
    "StrategistConfig",
    "StrategistReport",
    "StrategistTrainConfig",
    "Terrain",
    "VariantOutcome",
    "candidate_team",
    "default_candidates",
    "make_candidate_follower",
    "make_candidate_leader",
    "pair_name",
    "payoff_table",
    "perceive",
    "perceived_variant",
    "rehearse",
    "report_on",
    "select_sims",
    "simulate_pairs",
    "success_of",
    "terrain_of",
    "train_strategist",
]
