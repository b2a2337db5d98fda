"""Evaluation: the paper's metrics (agents crossed, apples per agent, t confidence intervals) and protocol."""

from __future__ import annotations

from typing import Any

from ctma.eval.metrics import EpisodeMetrics, default_region, mean_ci, t_quantile
from ctma.eval.protocol import (
    AggregateRow,
    CaseResult,
    EvalProtocolConfig,
    EvalReport,
    aggregate,
    aggregate_markdown,
    case_seed,
    evaluate,
    protocol_cases,
    run_case,
)


def __getattr__(name: str) -> Any:
    # PAPER_CROSSED_REGION, the Crossing's region: deprecated, given by ctma.eval.metrics (warned here, where the
    # caller's line is one frame up).
    if name == "PAPER_CROSSED_REGION":
        import warnings

        from ctma.eval import metrics

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            region = metrics.__getattr__(name)
        warnings.warn(
            "ctma.eval.PAPER_CROSSED_REGION is deprecated: it is the Crossing's, "
            "ctma.games.crossing.config.PAPER_CROSSED_REGION (ctma.eval.default_region() gives the default game's)",
            DeprecationWarning,
            stacklevel=2,
        )
        return region
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AggregateRow",
    "CaseResult",
    "EpisodeMetrics",
    "EvalProtocolConfig",
    "EvalReport",
    "aggregate",
    "aggregate_markdown",
    "case_seed",
    "default_region",
    "evaluate",
    "mean_ci",
    "protocol_cases",
    "run_case",
    "t_quantile",
]
