"""The game-free registered strategist ``"fixed"`` (:class:`FixedStrategist`, always the same pair: the
favourability goal with no choice, like the original), on the bases of :mod:`ctma.roles.strategist.base`.

The Crossing's ``"master-policy"`` (:class:`~ctma.games.crossing.strategist.MasterPolicyStrategist`) moved to
:mod:`ctma.games.crossing.strategist.strategists`; it is still importable from here (deprecated path).
"""

from __future__ import annotations

import json
from typing import Any

from ctma.config import ConfigError
from ctma.roles.base import PolicyChoice, register_role
from ctma.roles.strategist.base import CandidateStrategist, StrategistConfig
from ctma.roles.strategist.candidates import CandidateSetConfig, pair_name
from ctma.roles.strategist.lesson import LessonCandidates
from ctma.roles.trainable import LearnedStrategist, StrategistLesson, StrategistSummary
from ctma.roles.world import Problem

_CandidateStrategist = CandidateStrategist  # its name before it moved to ctma.roles.strategist.base

MOVED_TO_THE_CROSSING = ("MasterPolicyStrategist",)
"""Names this module used to give that moved to :mod:`ctma.games.crossing.strategist.strategists`."""


def __getattr__(name: str) -> Any:
    """The deprecated import path of the Crossing's master-policy strategist."""
    if name in MOVED_TO_THE_CROSSING:
        from ctma.games.crossing.strategist import strategists

        return getattr(strategists, name)
    raise AttributeError(f"module 'ctma.roles.strategist.strategists' has no attribute {name!r}")


class FixedTrainConfig(LessonCandidates):
    """The fixed strategist's ``train:`` section: the pairs it may be fixed to, the pipeline's leaders and
    followers (plus ``scripted_followers``; ``pairs`` picks some). It plays nothing."""


@register_role("strategist", "fixed", description="the favourability goal and always the same pair")
class FixedStrategist(CandidateStrategist):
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
            strategist=fixed,
            summary=StrategistSummary(),
            report_json=json.dumps(report, indent=2),
            report_markdown=markdown,
        )


__all__ = ["CandidateStrategist", "FixedStrategist", "FixedTrainConfig", "StrategistConfig"]
