"""The CTMA pipeline: scouts build sims, followers learn to follow, leaders learn to lead, the strategist
learns to choose — then the team is evaluated on the actual game against the temperature baseline.

Each step (:data:`~ctma.pipeline.steps.STEPS`) is a function of a :class:`~ctma.pipeline.steps.StepContext`
(the config, its validated training plan, the run layout, messages and the earlier steps' typed results) and
returns its own typed result (:mod:`ctma.pipeline.results`), stored as ``steps/<n>_<name>/result.json``,
written last and atomically, so :meth:`Pipeline.run` resumes from the last finished step. Steps only see each
other's results and artifacts, never each other's internals; callbacks (``on_step_start(name)``,
``on_step_end(name, result)``, ``on_message(text)``, ``on_progress(task, done, total, unit, status)``) are the
hook for logging and progress bars.

One room per concern:

* :mod:`~ctma.pipeline.config` — :class:`PipelineConfig` and its sections.
* :mod:`~ctma.pipeline.plan` — the whole config checked before step 1 (role ids, params, ``train`` sections).
* :mod:`~ctma.pipeline.layout` — :class:`RunLayout`, every artifact path (paths stored relative, so a run
  directory can move).
* :mod:`~ctma.pipeline.results` — the steps' result models.
* :mod:`~ctma.pipeline.steps` — the five steps.
* :mod:`~ctma.pipeline.runner` — :class:`Pipeline`: fingerprints, resume, locking, callbacks.
"""

from __future__ import annotations

from ctma.pipeline.config import (
    STEP_ORDER,
    BaselineConfig,
    PipelineConfig,
    PipelineEvaluationConfig,
    RoleSpec,
    StepName,
)
from ctma.pipeline.layout import RunLayout
from ctma.pipeline.runner import Pipeline, PipelineCallback

__all__ = [
    "BaselineConfig",
    "Pipeline",
    "PipelineCallback",
    "PipelineConfig",
    "PipelineEvaluationConfig",
    "RoleSpec",
    "RunLayout",
    "STEP_ORDER",
    "StepName",
]
