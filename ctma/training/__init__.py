"""Training runs: a training config (:class:`TrainConfig`) trained into a run directory.

* :mod:`ctma.training.config` — :class:`TrainConfig` (YAML; ``runs:`` for several runs of one shape,
  ``zones:`` a schedule or a per-env list) and :class:`RunOverride`.
* :mod:`ctma.training.run` — :func:`train` (what ``ctma train`` calls: metrics, checkpoints, exact resume),
  :func:`build_trainer`, :func:`load_trainer`, :func:`evaluate_checkpoint`, :func:`check_config`.

This layer sits on :mod:`ctma.learn` (the trainer), :mod:`ctma.eval` (the evaluation protocol) and
:mod:`ctma.io` (run directories); the roles (a follower's training) and the experiments (the paper's grid)
build on it.
"""

from ctma.training.config import RunOverride, TrainConfig
from ctma.training.run import (
    build_trainer,
    check_config,
    evaluate_checkpoint,
    load_run_config,
    load_trainer,
    train,
)

__all__ = [
    "RunOverride",
    "TrainConfig",
    "build_trainer",
    "check_config",
    "evaluate_checkpoint",
    "load_run_config",
    "load_trainer",
    "train",
]
