"""The feedback leader's parameters (:class:`FeedbackLeaderConfig`), apart from the leader so that its training
settings (:mod:`~ctma.roles.leaders.cem_settings`) can check a search's fixed fields without importing the
leader."""

from __future__ import annotations

from pydantic import Field

from ctma.roles.leaders.base import LeaderConfig


class FeedbackLeaderConfig(LeaderConfig):
    """A closed-loop leader's parameters (those :func:`~ctma.roles.leaders.feedback.train_feedback_leader`
    learns are marked *learned*)."""

    start: tuple[int, int] | None = Field(None, description="path start corner (default: the spawn's)")
    advance_fraction: float = Field(
        0.6, ge=0.0, le=1.0, description="learned: advance when this fraction of the team is with the zone"
    )
    cells_per_advance: int = Field(1, ge=1, le=64, description="learned: cells moved along the path per advance")
    min_dwell: int = Field(5, ge=1, description="learned: steps at a position before the next advance")
    max_wait: int = Field(
        150, ge=1, description="learned: patience; advance anyway after this many steps at one position"
    )
    near_radius: int = Field(1, ge=0, le=20, description="learned: followers this close to the zone count as with it")
    start_cells: int = Field(5, ge=0, description="learned: the zone starts this many cells along its path")
    via_u: float = Field(0.5, ge=0.0, le=1.0, description="learned: bend point x, as a fraction of start->goal")
    via_v: float = Field(0.5, ge=0.0, le=1.0, description="learned: bend point y, as a fraction of start->goal")
    final_dwell: int | None = Field(
        None, ge=0, description="steps at the goal before the zone is lifted (None: it stays to the end)"
    )


INTEGER_PARAMS: frozenset[str] = frozenset(
    {"cells_per_advance", "min_dwell", "max_wait", "near_radius", "start_cells", "final_dwell"}
)
"""The parameters that are integers (a search's real values are rounded to them)."""

__all__ = ["FeedbackLeaderConfig", "INTEGER_PARAMS"]
