"""Softmax temperature schedules (docs/crossing.md, "How the original trained" and "... evaluated").

At the start of episode ``ep`` (0-based) of training every agent's temperature is

    T(ep) = max(1, T0 - (T0 - 1) * ep / E)

with E the schedule length (3000 in the paper, the number of training episodes). It is linear and reaches only
``T0 - (T0 - 1) * (E - 1) / E`` in the last episode (1.00033 for T0 = 2). A checkpoint saved after ``c``
episodes (after episode index ``c - 1``) keeps that episode's temperature, and the original evaluated it at
that temperature: for T0 = 2 the checkpoints 500, 1000, ..., 3000 run at 1.8337, 1.6670, 1.5003, 1.3337,
1.1670, 1.00033 (:func:`checkpoint_temperature`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _check(t0: float, episodes: int) -> None:
    if not (isinstance(t0, (int, float)) and math.isfinite(t0) and t0 >= 1.0):
        raise ValueError(f"t0 must be a finite number >= 1, got {t0!r}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")


def temperature(episode: int, t0: float, episodes: int) -> float:
    """The temperature of 0-based training episode ``episode``: max(1, t0 - (t0 - 1) * episode / episodes).

    Raises:
        ValueError: If ``episode`` < 0, ``t0`` < 1 or ``episodes`` < 1.
    """
    _check(t0, episodes)
    if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
        raise ValueError(f"episode must be an integer >= 0, got {episode!r}")
    return max(1.0, t0 - (t0 - 1.0) * episode / episodes)


def checkpoint_temperature(t0: float, episodes: int, checkpoint: int) -> float:
    """The temperature stored with the checkpoint saved after ``checkpoint`` episodes (that of episode index
    ``checkpoint - 1``), at which the original evaluated it.

    Raises:
        ValueError: If ``checkpoint`` < 1 (or the schedule is invalid).
    """
    if isinstance(checkpoint, bool) or not isinstance(checkpoint, int) or checkpoint < 1:
        raise ValueError(f"checkpoint must be an integer >= 1 (episodes completed), got {checkpoint!r}")
    return temperature(checkpoint - 1, t0, episodes)


@dataclass(frozen=True)
class TemperatureSchedule:
    """The paper's linear annealing: ``schedule(ep)`` is :func:`temperature` (ep, t0, episodes).

    Attributes:
        t0: Initial temperature (>= 1; 1 means a constant temperature of 1).
        episodes: Episodes over which it anneals towards 1.
    """

    t0: float = 1.0
    episodes: int = 3000

    def __post_init__(self) -> None:
        _check(self.t0, self.episodes)

    def __call__(self, episode: int) -> float:
        return temperature(episode, self.t0, self.episodes)

    def at_checkpoint(self, checkpoint: int) -> float:
        """See :func:`checkpoint_temperature`."""
        return checkpoint_temperature(self.t0, self.episodes, checkpoint)
