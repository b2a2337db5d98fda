"""The candidate pairs a pipeline hands a learning strategist: :class:`LessonCandidates`, the ``train:`` fields
that add scripted followers to the lesson's leaders and followers and pick the pairs played.

A strategist that learns in step 4 chooses among the pipeline's own leaders and followers (learned leaders
with their learned parameters, trained followers with their run directories: the
:class:`~ctma.roles.trainable.StrategistLesson`'s). Nothing here plays an episode or names a game.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, ValidationError, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.roles.strategist.candidates import CandidateSetConfig, FollowerCandidate

if TYPE_CHECKING:
    from ctma.roles.trainable import StrategistLesson


class LessonCandidates(StrictModel):
    """The candidate pairs of a lesson: its leaders and followers, plus ``scripted_followers``; ``pairs``
    picks some of them (default: every leader with every follower)."""

    scripted_followers: list[str] = Field(
        default_factory=list, description="scripted follower ids to add (e.g. zone-seeking, food-seeking)"
    )
    pairs: list[tuple[str, str]] | None = Field(None, description="(leader, follower) name pairs to play")

    @field_validator("scripted_followers")
    @classmethod
    def _known_followers(cls, names: list[str]) -> list[str]:
        from ctma.roles.scripted import scripted_follower_ids

        known = scripted_follower_ids()
        unknown = [name for name in names if name not in known]
        if unknown:
            raise ValueError(f"unknown scripted followers {unknown}; known: {', '.join(known)}")
        return names

    def candidates(self, lesson: StrategistLesson) -> CandidateSetConfig:
        """The candidate set of ``lesson``: its leaders, its followers and the scripted ones, ``pairs`` of them.

        Raises:
            ConfigError: If a pair names no candidate (naming the known ones), in one line.
        """
        scripted = [FollowerCandidate(name=name, id=name) for name in self.scripted_followers]
        try:
            return CandidateSetConfig(
                leaders=list(lesson.leaders), followers=[*lesson.followers, *scripted], pairs=self.pairs
            )
        except ValidationError as error:
            problems = (e["msg"].removeprefix("Value error, ") for e in error.errors())
            raise ConfigError("; ".join(problems)) from None


__all__ = ["LessonCandidates"]
