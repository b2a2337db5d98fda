"""How much an evaluation plays: :class:`EpisodeBudget` (episodes of so many steps), declared once.

ctma has three evaluation configs, each for its own caller:

* :class:`~ctma.eval.protocol.EvalProtocolConfig` — the paper's evaluation of a training run's checkpoints
  (``ctma evaluate``; baseline or follower cases, 30 episodes by default);
* :class:`~ctma.pipeline.config.PipelineEvaluationConfig` — a pipeline's step 5, the team against the
  temperature baseline on the actual game (30 x 500, and the GIF);
* :class:`~ctma.roles.strategist.payoffs.EvaluationSettings` — how the strategist's payoff table plays each
  (variant, pair) cell (8 x 600, the leader score).

Their ``episodes`` and ``steps`` are :class:`EpisodeBudget`'s fields (:func:`budget_field`), each with its own
default and, where a caller needs it, tighter bounds.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from ctma.config import StrictModel, field_like


class EpisodeBudget(StrictModel):
    """Episodes, played as one batch, of ``steps`` steps each."""

    episodes: int = Field(30, ge=1, le=100_000, description="episodes, run as one batch")
    steps: int = Field(500, ge=1, description="steps per episode")


def budget_field(
    name: str,
    default: Any,
    description: str | None = None,
    *,
    at_least: int | None = None,
    at_most: int | None = None,
) -> Any:
    """A field declared as :class:`EpisodeBudget`'s ``name`` is, with another default and, optionally, tighter
    bounds (``at_least``, ``at_most``: those the error message then names).

    Example:
        >>> class Settings(StrictModel):                                     # doctest: +SKIP
        ...     episodes: int = budget_field("episodes", 8, at_most=10_000)
    """
    field = field_like(EpisodeBudget, name, default, description)
    # Later bounds take the place of the budget's in the validator (and in the JSON schema).
    field.metadata = [*field.metadata, *Field(ge=at_least, le=at_most).metadata]
    return field


__all__ = ["EpisodeBudget", "budget_field"]
