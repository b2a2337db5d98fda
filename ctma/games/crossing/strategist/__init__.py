"""The Crossing's strategists and what they read of the game (registered with the game by
:mod:`ctma.games.crossing.plugin`).

* :mod:`~ctma.games.crossing.strategist.features` — the Crossing's variants as perception sources of the core's
  :func:`~ctma.roles.strategist.perception.perceive` (the favourability goal and :data:`FEATURE_NAMES`).
* :mod:`~ctma.games.crossing.strategist.payoffs` — :func:`payoff_table`: every candidate pair on every variant.
* :mod:`~ctma.games.crossing.strategist.training` — :func:`train_strategist` (the master policy over Crossing
  variants) and its :class:`StrategistReport`; the pipeline's step 4 for ``"master-policy"``.
* :mod:`~ctma.games.crossing.strategist.strategists` — ``"master-policy"`` (:class:`MasterPolicyStrategist`).
* :mod:`~ctma.games.crossing.strategist.rehearsal` — ``"rehearsal"`` (:class:`RehearsalStrategist`): every
  candidate pair played in the game of the perceived map before it chooses (kept for its configs and published
  results; a new config on any game uses the core's ``"simulate"``).

The master policy itself (:class:`~ctma.roles.strategist.MasterPolicy`) and the game-free strategists
``"fixed"`` and ``"simulate"`` are the core's (:mod:`ctma.roles.strategist`).
"""

from __future__ import annotations

from ctma.games.crossing.strategist.features import (
    FEATURE_NAMES,
    PerceivedProblem,
    Terrain,
    perceive,
    terrain_of,
    variant_terrain,
)
from ctma.games.crossing.strategist.payoffs import EvaluationSettings, PayoffTable, payoff_table
from ctma.games.crossing.strategist.rehearsal import (
    RehearsalStrategist,
    RehearsalStrategistConfig,
    RehearsalTrainConfig,
    perceived_variant,
    rehearse,
)
from ctma.games.crossing.strategist.strategists import MasterPolicyStrategist
from ctma.games.crossing.strategist.training import (
    DEFAULT_HELD_OUT,
    HELD_OUT_SEED,
    HELD_OUT_VARIANTS,
    CloneCandidate,
    HandoffCandidate,
    HeldOutDraw,
    MasterPolicyTrainConfig,
    SplitCandidate,
    StrategistReport,
    StrategistTrainConfig,
    VariantOutcome,
    member_trials,
    report_on,
    train_strategist,
)

__all__ = [
    "DEFAULT_HELD_OUT",
    "FEATURE_NAMES",
    "HELD_OUT_SEED",
    "HELD_OUT_VARIANTS",
    "CloneCandidate",
    "EvaluationSettings",
    "HandoffCandidate",
    "HeldOutDraw",
    "MasterPolicyStrategist",
    "MasterPolicyTrainConfig",
    "PayoffTable",
    "PerceivedProblem",
    "RehearsalStrategist",
    "RehearsalStrategistConfig",
    "RehearsalTrainConfig",
    "SplitCandidate",
    "StrategistReport",
    "StrategistTrainConfig",
    "Terrain",
    "VariantOutcome",
    "member_trials",
    "payoff_table",
    "perceive",
    "perceived_variant",
    "rehearse",
    "report_on",
    "terrain_of",
    "train_strategist",
    "variant_terrain",
]
