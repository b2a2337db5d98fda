"""The Crossing's registered strategist ``"master-policy"`` (:class:`MasterPolicyStrategist`): a master policy
over the perceived features, learned on Crossing variants (:mod:`ctma.games.crossing.strategist.training`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ctma.config import ConfigError, StrictModel
from ctma.games.crossing.strategist.features import FEATURE_NAMES, PerceivedProblem
from ctma.games.crossing.strategist.payoffs import PayoffTable
from ctma.games.crossing.strategist.training import MasterPolicyTrainConfig, check_held_out, learn_master_policy
from ctma.roles.base import PolicyChoice, register_role
from ctma.roles.capabilities import CROSSING_VARIANTS
from ctma.roles.strategist.base import CandidateStrategist, StrategistConfig
from ctma.roles.strategist.candidates import pair_name
from ctma.roles.strategist.master_policy import MasterPolicy, MasterPolicyConfig
from ctma.roles.strategist.objective import Objective
from ctma.roles.trainable import LearnedStrategist, StrategistLesson
from ctma.roles.world import Problem


@register_role("strategist", "master-policy", description="a learned master policy over perceived features")
class MasterPolicyStrategist(CandidateStrategist):
    """Picks the pair its trained :class:`MasterPolicy` rates best for the perceived problem.

    Untrained, it picks the first candidate pair. Train it with :func:`train_strategist` (or :meth:`fit`); in a
    pipeline, step 4 trains it through :meth:`learn` (it is :class:`~ctma.roles.trainable.Trainable`).
    """

    TrainConfig = MasterPolicyTrainConfig
    requires: ClassVar[frozenset[str]] = frozenset({CROSSING_VARIANTS})  # it learns on Crossing variants
    report_name: ClassVar[str] = "the master policy"  # how the pipeline's report names it

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.policy: MasterPolicy | None = None
        if self.config.policy is not None:
            self.policy = MasterPolicy.from_dict(self.config.policy)
            expected = [pair_name(c) for c in self.pairs()]
            if self.policy.pairs != expected:
                raise ConfigError(f"the policy's pairs {self.policy.pairs} differ from the candidates' {expected}")

    def fit(
        self, table: PayoffTable, config: MasterPolicyConfig | None = None, objective: Objective | None = None
    ) -> dict[str, float]:
        """Fit the master policy to a payoff table over this strategist's candidate pairs: to its scores, or
        where ``objective`` is lexicographic and ``config.targets`` is ``rank`` (the default) to each variant's
        rank scores in its order (:meth:`PayoffTable.fit_scores`), so the targets follow the objective exactly."""
        expected = [pair_name(c) for c in self.pairs()]
        if table.pairs != expected:
            raise ConfigError(f"the payoff table's pairs {table.pairs} differ from the candidates' {expected}")
        self.policy = MasterPolicy(expected, FEATURE_NAMES, config)
        ranked = self.policy.config.targets == "rank"
        scores = table.fit_scores(objective) if objective is not None and ranked else table.score_array()
        stats = self.policy.fit(table.feature_array(), scores)
        self.config = self.config.model_copy(update={"policy": self.policy.to_dict()})
        return stats

    def learn(self, lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> LearnedStrategist:
        """A master policy over the lesson's candidates, fitted on game variants and reported on held-out ones
        (see :func:`~ctma.games.crossing.strategist.training.learn_master_policy`)."""
        return learn_master_policy(lesson, settings)

    def check_lesson(self, lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> None:
        """Raise :class:`ConfigError` if ``settings`` name pairs the lesson's candidates do not have, or held-out
        variants that are not held out (:func:`~ctma.games.crossing.strategist.training.check_held_out`: a named
        or counted family holding the actual game's map or a training variant's; a fresh draw from the training
        variants' seed)."""
        settings.candidates(lesson)
        check_held_out(lesson, settings)

    def choose(self, problem: Problem) -> PolicyChoice:
        """The pair for ``problem`` (a :class:`PerceivedProblem`; a plain Problem's features count as 0)."""
        pairs = self.pairs()
        if self.policy is None:
            return pairs[0]
        features = problem.feature_vector() if isinstance(problem, PerceivedProblem) else np.zeros(len(FEATURE_NAMES))
        return pairs[int(self.policy.choose(features)[0])]

    def state_dict(self) -> dict[str, Any]:
        """JSON-able config, trained policy included."""
        return {"id": self.id, "config": self.config.model_dump(mode="json")}


__all__ = ["MasterPolicyStrategist", "StrategistConfig"]
