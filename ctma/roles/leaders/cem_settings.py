"""The feedback leader's training settings: the cross-entropy method's search (:class:`CEMConfig`) and the
pipeline's ``train:`` section of a ``feedback`` leader (:class:`FeedbackTrainConfig`).

Apart from :mod:`ctma.roles.leaders.training` (which plays the search) so that
:class:`~ctma.roles.leaders.feedback.FeedbackLeader` can declare its ``TrainConfig`` without importing the
training loop.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, field_validator, model_validator

from ctma.config import StrictModel
from ctma.eval.leader import LeaderScore
from ctma.roles.leaders.feedback_config import FeedbackLeaderConfig
from ctma.roles.trainable import LeaderTrainConfig

LEARNED_BOUNDS: dict[str, tuple[float, float]] = {
    "advance_fraction": (0.0, 1.0),
    "cells_per_advance": (1.0, 6.0),
    "min_dwell": (1.0, 40.0),
    "max_wait": (10.0, 300.0),
    "near_radius": (0.0, 4.0),
    "start_cells": (0.0, 20.0),
    "via_u": (0.0, 1.0),
    "via_v": (0.0, 1.0),
}
"""The search box of each parameter the cross-entropy method learns (integers are rounded when used)."""


class CEMConfig(StrictModel):
    """The cross-entropy method over :class:`FeedbackLeader` parameters.

    Each generation samples ``population`` parameter vectors from a Gaussian (clipped to ``bounds``), plays
    each for ``episodes_per_candidate`` episodes in one batched rollout, keeps the best ``elite_fraction`` and
    moves the mean and standard deviation toward them (``smoothing``; the deviation never falls below
    ``min_std`` of the range).
    """

    generations: int = Field(8, ge=1, le=1000)
    population: int = Field(16, ge=2, le=4096)
    episodes_per_candidate: int = Field(2, ge=1, le=256)
    elite_fraction: float = Field(0.25, gt=0.0, le=1.0)
    smoothing: float = Field(0.7, gt=0.0, le=1.0, description="weight of the elite in the new mean and std")
    init_std: float = Field(0.35, gt=0.0, description="initial std as a fraction of each range")
    min_std: float = Field(0.03, ge=0.0, description="std floor as a fraction of each range")
    include_mean: bool = Field(True, description="candidate 0 of every generation is the current mean")
    steps: int | None = Field(None, ge=1, description="steps per episode (default: the sim's episode length)")
    final_episodes: int = Field(8, ge=1, description="episodes to score the learned parameters at the end")
    score: LeaderScore = Field(default_factory=LeaderScore)
    bounds: dict[str, tuple[float, float]] = Field(default_factory=lambda: dict(LEARNED_BOUNDS))
    initial: dict[str, float] = Field(default_factory=dict, description="initial mean (default: box centre)")
    fixed: dict[str, Any] = Field(default_factory=dict, description="other FeedbackLeaderConfig fields")
    seed: int = Field(0, description="root seed of sampling and of the follower factory")

    @field_validator("bounds")
    @classmethod
    def _known_bounds(cls, bounds: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        if not bounds:
            raise ValueError("bounds must name at least one parameter to learn")
        for name, (lo, hi) in bounds.items():
            if name not in LEARNED_BOUNDS:
                raise ValueError(f"cannot learn {name!r}; learnable: {', '.join(LEARNED_BOUNDS)}")
            if not lo <= hi:
                raise ValueError(f"bounds of {name!r} must have low <= high, got {(lo, hi)}")
        return bounds

    @model_validator(mode="after")
    def _consistent(self) -> CEMConfig:
        unknown = [k for k in self.initial if k not in self.bounds]
        if unknown:
            raise ValueError(f"initial values for parameters not learned: {unknown}")
        clash = [k for k in self.fixed if k in self.bounds]
        if clash:
            raise ValueError(f"parameters both fixed and learned: {clash}")
        bad = [k for k in self.fixed if k not in FeedbackLeaderConfig.model_fields]
        if bad:
            raise ValueError(f"unknown fixed parameters {bad}; allowed: {', '.join(FeedbackLeaderConfig.model_fields)}")
        return self


class FeedbackTrainConfig(LeaderTrainConfig, CEMConfig):
    """A ``feedback`` leader's ``train:`` section: the search, and which followers stay frozen."""

    seed: int | None = Field(  # type: ignore[assignment]
        None, description="root seed of the search (default: derived from the pipeline's seed and the leader)"
    )

    def search(self, seed: int) -> CEMConfig:
        """The :class:`CEMConfig` of this section, seeded with ``seed`` unless the section sets one."""
        fields = self.model_dump(exclude={"follower", "seed"}, exclude_unset=True)
        return CEMConfig.model_validate({**fields, "seed": seed if self.seed is None else self.seed})


__all__ = ["CEMConfig", "FeedbackTrainConfig", "LEARNED_BOUNDS"]
