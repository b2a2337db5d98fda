"""Evaluation: the paper's metrics (agents crossed, apples per agent, t confidence intervals) and protocol."""

from __future__ import annotations

from ctma.eval.metrics import PAPER_CROSSED_REGION, EpisodeMetrics, mean_ci, t_quantile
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

__all__ = [
    "PAPER_CROSSED_REGION",
    "AggregateRow",
    "CaseResult",
    "EpisodeMetrics",
    "EvalProtocolConfig",
    "EvalReport",
    "aggregate",
    "aggregate_markdown",
    "case_seed",
    "evaluate",
    "mean_ci",
    "protocol_cases",
    "run_case",
    "t_quantile",
]
