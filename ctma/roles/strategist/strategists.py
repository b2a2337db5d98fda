"""The registered strategists: ``"master-policy"`` (:class:`MasterPolicyStrategist`, a learned master policy)
and ``"fixed"`` (:class:`FixedStrategist`, always the same pair: the favourability goal with no choice,
like the original).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from ctma.config import ConfigError, StrictModel
from ctma.roles.base import Actor, PolicyChoice, Strategist, make_role, register_role
from ctma.roles.capabilities import CROSSING_VARIANTS
from ctma.roles.leaders.base import LeaderBase
from ctma.roles.strategist.candidates import (
    CandidateSetConfig,
    candidate_team,
    default_candidates,
    pair_name,
)
from ctma.roles.strategist.features import FEATURE_NAMES, PerceivedProblem, PerceptionSource, perceive
from ctma.roles.strategist.lesson import LessonCandidates
from ctma.roles.strategist.master_policy import MasterPolicy, MasterPolicyConfig
from ctma.roles.strategist.payoffs import PayoffTable
from ctma.roles.strategist.training import MasterPolicyTrainConfig, learn_master_policy
from ctma.roles.trainable import LearnedStrategist, StrategistLesson, StrategistSummary, is_trainable
from ctma.roles.world import DEFAULT_WINDOW, Problem
from ctma.sims.protocol import GameConfig

# ---------------------------------------------------------------------- strategists


class StrategistConfig(StrictModel):
    """A strategist: how it perceives, its candidate pairs and (once trained) its master policy."""

    window: tuple[int, int] = Field(DEFAULT_WINDOW, description="favourability window (w, h)")
    near_spawn: int = Field(12, ge=0, description="cells around the spawn's zone that count as near it")
    candidates: CandidateSetConfig = Field(default_factory=default_candidates)
    policy: dict[str, Any] | None = Field(None, description="a trained MasterPolicy's to_dict()")
    fixed_pair: tuple[str, str] | None = Field(
        None, description="fixed strategist: the (leader, follower) names"
    )


class _CandidateStrategist(Strategist):
    """Shared perception and team building of the strategists here."""

    Config = StrategistConfig
    config: StrategistConfig

    def perceive(self, world_model: PerceptionSource) -> PerceivedProblem:
        """The problem perceived from a world model (or variant, game config, map): see :func:`perceive`."""
        return perceive(world_model, self.config.window, self.config.near_spawn)

    def perception(self) -> dict[str, Any]:
        """The favourability perception's settings: every strategist here perceives alike with the same ones."""
        return {"perceive": "favourability", "window": list(self.config.window),
                "near_spawn": self.config.near_spawn}

    def chooses_configured_candidates(self) -> bool:
        """Whether it chooses among its configured candidates in a pipeline too; one that learns is handed the
        pipeline's (checked as the pipeline's roles) instead."""
        return not is_trainable(type(self))

    def requirements(self) -> dict[str, str]:
        """Its own needs and, where it chooses among its configured candidates
        (:meth:`chooses_configured_candidates`), those of the candidates."""
        needs = super().requirements()
        if not self.chooses_configured_candidates():
            return needs
        candidates = self.config.candidates
        for kind, items in (("leader", candidates.leaders), ("follower", candidates.followers)):
            for candidate in items:
                role = make_role(kind, candidate.id, candidate.params)
                for capability in role.requirements():
                    needs.setdefault(capability, f"its candidate {kind} {candidate.name!r}")
        return needs

    def pairs(self) -> list[PolicyChoice]:
        """The candidate pairs."""
        return self.config.candidates.pair_list()

    def team(
        self,
        choice: PolicyChoice,
        problem: Problem,
        env_config: GameConfig,
        num_envs: int = 1,
        seed: int = 0,
    ) -> tuple[LeaderBase, Actor]:
        """A pair's leader (reset toward the problem's goal for ``num_envs`` episodes) and follower actor.

        Raises:
            KeyError: If ``choice`` names no candidate.
            ConfigError: If the goal is off the game's map.
        """
        candidates = self.config.candidates
        return candidate_team(
            candidates.leader(choice.leader_id), candidates.follower(choice.follower_id), problem, env_config,
            num_envs, seed,
        )


@register_role("strategist", "master-policy", description="a learned master policy over perceived features")
class MasterPolicyStrategist(_CandidateStrategist):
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
                raise ConfigError(
                    f"the policy's pairs {self.policy.pairs} differ from the candidates' {expected}"
                )

    def fit(self, table: PayoffTable, config: MasterPolicyConfig | None = None) -> dict[str, float]:
        """Fit the master policy to a payoff table over this strategist's candidate pairs."""
        expected = [pair_name(c) for c in self.pairs()]
        if table.pairs != expected:
            raise ConfigError(
                f"the payoff table's pairs {table.pairs} differ from the candidates' {expected}"
            )
        self.policy = MasterPolicy(expected, FEATURE_NAMES, config)
        stats = self.policy.fit(table.feature_array(), table.score_array())
        self.config = self.config.model_copy(update={"policy": self.policy.to_dict()})
        return stats

    def learn(self, lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> LearnedStrategist:
        """A master policy over the lesson's candidates, fitted on game variants and reported on held-out ones
        (see :func:`~ctma.roles.strategist.training.learn_master_policy`)."""
        return learn_master_policy(lesson, settings)

    def check_lesson(self, lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> None:
        """Raise :class:`ConfigError` if ``settings`` name pairs the lesson's candidates do not have."""
        settings.candidates(lesson)

    def choose(self, problem: Problem) -> PolicyChoice:
        """The pair for ``problem`` (a :class:`PerceivedProblem`; a plain Problem's features count as 0)."""
        pairs = self.pairs()
        if self.policy is None:
            return pairs[0]
        features = (
            problem.feature_vector()
            if isinstance(problem, PerceivedProblem)
            else np.zeros(len(FEATURE_NAMES))
        )
        return pairs[int(self.policy.choose(features)[0])]

    def state_dict(self) -> dict[str, Any]:
        """JSON-able config, trained policy included."""
        return {"id": self.id, "config": self.config.model_dump(mode="json")}


class FixedTrainConfig(LessonCandidates):
    """The fixed strategist's ``train:`` section: the pairs it may be fixed to, the pipeline's leaders and
    followers (plus ``scripted_followers``; ``pairs`` picks some). It plays nothing."""


@register_role("strategist", "fixed", description="the favourability goal and always the same pair")
class FixedStrategist(_CandidateStrategist):
    """Always one pair (``fixed_pair``; default the first candidate): the original's goal, no choice.

    In a pipeline, step 4 hands it the pipeline's leaders and followers as its candidates (:meth:`learn` plays
    nothing), so ``fixed_pair`` names them by their labels; candidates given in its params are kept instead.
    """

    TrainConfig = FixedTrainConfig

    def chooses_configured_candidates(self) -> bool:
        """Whether its params name its candidates (then a pipeline keeps them): only for this class's learn."""
        return type(self).learn is FixedStrategist.learn and "candidates" in self.config.model_fields_set

    def choose(self, problem: Problem) -> PolicyChoice:
        if self.config.fixed_pair is not None:
            choice = PolicyChoice(*self.config.fixed_pair)
            self.config.candidates.leader(choice.leader_id)
            self.config.candidates.follower(choice.follower_id)
            return choice
        return self.pairs()[0]

    def lesson_candidates(self, lesson: StrategistLesson, settings: FixedTrainConfig) -> CandidateSetConfig:
        """The candidates it is fixed among in a pipeline: its configured ones if its params name them, else
        the lesson's (the pipeline's leaders and followers) as ``settings`` build them.

        Raises:
            ConfigError: If ``fixed_pair`` is not one of their pairs, in one line naming them.
        """
        candidates = self.config.candidates if self.chooses_configured_candidates() else settings.candidates(lesson)
        pair = self.config.fixed_pair
        names = [tuple(p) for p in candidates.pair_list()]
        if pair is not None and tuple(pair) not in names:
            raise ConfigError(
                f"fixed_pair {list(pair)} is not a candidate pair; the pipeline's pairs: "
                f"{', '.join('+'.join(n) for n in names)}"
            )
        return candidates

    def check_lesson(self, lesson: StrategistLesson, settings: Any) -> None:
        """Raise :class:`ConfigError` (one line) if ``fixed_pair`` names no pair of the pipeline's candidates."""
        if isinstance(settings, FixedTrainConfig) and type(self).learn is FixedStrategist.learn:
            self.lesson_candidates(lesson, settings)

    def learn(self, lesson: StrategistLesson, settings: FixedTrainConfig) -> LearnedStrategist:
        """Take the pipeline's candidates (:meth:`lesson_candidates`); nothing is played."""
        candidates = self.lesson_candidates(lesson, settings)
        fixed = type(self)(self.config.model_copy(update={"candidates": candidates}))
        choice = fixed.choose(Problem())
        pairs = [pair_name(p) for p in fixed.pairs()]
        report = {"fixed": pair_name(choice), "pairs": pairs}
        markdown = (
            f"# Fixed strategist\n\nAlways `{pair_name(choice)}`, among the {len(pairs)} candidate pairs "
            f"{', '.join(f'`{p}`' for p in pairs)} (nothing played).\n"
        )
        return LearnedStrategist(
            strategist=fixed, summary=StrategistSummary(), report_json=json.dumps(report, indent=2),
            report_markdown=markdown,
        )
