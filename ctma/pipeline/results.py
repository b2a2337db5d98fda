"""What each pipeline step returns: typed results, stored as the step's ``result.json`` (written last).

A resumed run reads them back into the same models, so later steps, callbacks and the report see the same
values whether a step ran now or before.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from ctma.roles.trainable import LeaderTraining
from ctma.sims.protocol import Zone


class StepResult(BaseModel):
    """Fields every step result has."""

    model_config = ConfigDict(extra="forbid")

    seconds: float = Field(0.0, description="how long the step took (wall clock)")
    artifacts: dict[str, str] | None = Field(
        None,
        description="every file the step wrote (relative to its directory) with its SHA-256, checked whenever the "
        "run is opened (None: a result written before artifacts were recorded)",
    )


class SimSummary(BaseModel):
    """One sim the scout built."""

    name: str
    kind: str
    episode_length: int


class ScoutResult(StepResult):
    """Step 1: what the scout saw, the strategist's problem and the sims."""

    goal: tuple[int, int] | None
    goal_zone: Zone | None
    food_in_goal: int
    window: tuple[int, int] | None = Field(
        None, description="the problem's window (w, h) food_in_goal counts in (None: a result written before)"
    )
    apples_seen: int
    cells_known: int
    sims: list[SimSummary]


class FollowersResult(StepResult):
    """Step 2: each follower candidate's training summary (its ``run_dir`` among the values)."""

    followers: dict[str, dict[str, Any]]


class TeamScore(BaseModel):
    """A team's scores over evaluation episodes (means with 95% t confidence half-widths).

    The ``crossed`` and ``crossing`` fields count the game's success metric
    (:func:`ctma.eval.metrics.game_metric`; the Crossing's is agents crossed): the report names it by its
    label (:func:`ctma.report.success_words`).
    """

    crossed_mean: float = Field(description="the success metric's mean (the Crossing's: agents crossed)")
    crossed_ci: float | None
    apples_per_agent_mean: float
    apples_per_agent_ci: float | None
    first_crossing_mean: float | None = Field(description="mean first step the success metric held")
    majority_crossing_mean: float | None = Field(
        description="mean first step a latched metric held for a majority of agents (None: a summed metric)"
    )
    episodes: int
    steps: int


class LeaderScoreRow(TeamScore):
    """A leader candidate scored in the leader sim (and, when it learned there, how)."""

    score_mean: float
    score_ci: float | None
    episodes_with_crossing: int = Field(description="episodes in which the success metric held at some step")
    with_zone_mean: float
    training: LeaderTraining | None = None


class LeadersResult(StepResult):
    """Step 3: every leader candidate scored in the leader sim with the followers frozen."""

    sim: str = Field(..., description="the leader sim's name")
    follower: str = Field(..., description="the follower candidate leaders are scored with")
    leaders: dict[str, LeaderScoreRow]


class Choice(BaseModel):
    """A (leader, follower) pair by candidate names."""

    leader: str
    follower: str


class StrategistResult(StepResult):
    """Step 4: the strategist's choice on the actual game and, if it learned, its held-out summary."""

    choice: Choice
    trained: bool = Field(..., description="whether the strategist learned in this step")
    held_out_ratio: float | None = None
    best_fixed: str | None = None
    best_fixed_ratio: float | None = None
    master_policy_ratio: float | None = Field(None, description="a rehearsing strategist's master policy's, alone")
    report: str | None = Field(None, description="the training report (markdown)")


class EvaluateResult(StepResult):
    """Step 5: the chosen team against the temperature baseline on the actual game (``*_crossed``: the game's
    success metric, as in :class:`TeamScore`)."""

    team: str
    team_crossed: float
    team_apples_per_agent: float
    baseline_crossed: float
    baseline_apples_per_agent: float
    report: str = Field(..., description="the pipeline report (markdown)")


__all__ = [
    "Choice",
    "EvaluateResult",
    "FollowersResult",
    "LeaderScoreRow",
    "LeadersResult",
    "ScoutResult",
    "SimSummary",
    "StepResult",
    "StrategistResult",
    "TeamScore",
]
