"""Learning: the paper's networks (batched), REINFORCE, temperature schedules, rollouts and the trainers.

* :class:`PaperPolicy` / :class:`BatchedTeamPolicy` — the paper's CNN, one agent / many independent agents,
  sized by the game: :func:`game_network_sizes` reads the layers, view and actions a game declares
  (:func:`ctma.sims.protocol.game_shapes`); the trainers call it, so a game's plugin overrides nothing here.
* :class:`ReinforceConfig`, :func:`policy_gradient_step`, :class:`StackedAdam` — REINFORCE as in the original.
* :func:`temperature`, :func:`checkpoint_temperature`, :class:`TemperatureSchedule` — softmax temperatures.
* :func:`collect_rollout`, :class:`Rollout`, :class:`PolicyActor` — batched episodes and evaluation actors.
* :class:`MultiRunTrainer` — R independent runs sharing one process and each step's batched forward;
  :class:`PaperLoopTrainer` — the original's per-agent loop, the oracle for tests and benchmarks.

The modules' building blocks (parameter initialisation, per-network gradient clipping, the sampler, the malloc
tuning of :mod:`ctma.learn.trainer`) are imported from their modules.
"""

from __future__ import annotations

from ctma.learn.networks import BatchedTeamPolicy, PaperPolicy, game_network_sizes
from ctma.learn.reinforce import (
    ReinforceConfig,
    StackedAdam,
    discounted_returns,
    normalize_returns,
    policy_gradient_step,
)
from ctma.learn.rollout import PolicyActor, Rollout, collect_rollout
from ctma.learn.schedules import TemperatureSchedule, checkpoint_temperature, temperature
from ctma.learn.trainer import MultiRunTrainer, PaperLoopTrainer

__all__ = [
    "BatchedTeamPolicy",
    "MultiRunTrainer",
    "PaperLoopTrainer",
    "PaperPolicy",
    "PolicyActor",
    "ReinforceConfig",
    "Rollout",
    "StackedAdam",
    "TemperatureSchedule",
    "checkpoint_temperature",
    "collect_rollout",
    "discounted_returns",
    "game_network_sizes",
    "normalize_returns",
    "policy_gradient_step",
    "temperature",
]
