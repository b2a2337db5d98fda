"""How leaders learn in a leader sim with the followers frozen (CTMA step 3): the learners' import path.

* :func:`train_feedback_leader`: the cross-entropy method (:func:`ctma.learn.cem.cross_entropy_search`) over
  :class:`~ctma.roles.leaders.feedback.FeedbackLeader` parameters; one generation is one batched rollout, one
  env per candidate and repeat.
* :func:`train_drone_leader`: REINFORCE for the :class:`~ctma.roles.leaders.drone.DroneLeader`'s network.

:func:`learn_feedback_leader` and :func:`learn_drone_leader` are the two leaders' ``learn(lesson, settings)``
(:mod:`ctma.roles.trainable`): what the pipeline's step 3 calls. Each learner lives beside its leader
(:mod:`~ctma.roles.leaders.feedback`, :mod:`~ctma.roles.leaders.drone`), so that a leader's ``learn`` needs no
import of this module; this module gathers them.
"""

from __future__ import annotations

from ctma.roles.leaders.cem_settings import CEMConfig, FeedbackTrainConfig
from ctma.roles.leaders.drone import (
    DroneTrainConfig,
    DroneTrainResult,
    learn_drone_leader,
    train_drone_leader,
)
from ctma.roles.leaders.feedback import CEMResult, learn_feedback_leader, train_feedback_leader
from ctma.roles.leaders.leader_sim import leader_sim

__all__ = [
    "CEMConfig",
    "CEMResult",
    "DroneTrainConfig",
    "DroneTrainResult",
    "FeedbackTrainConfig",
    "leader_sim",
    "learn_drone_leader",
    "learn_feedback_leader",
    "train_drone_leader",
    "train_feedback_leader",
]
