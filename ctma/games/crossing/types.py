"""Data returned by a Crossing step, shared by the batched engine and the reference implementation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class CrossingEvents:
    """Per-agent events of one step. Arrays have shape (num_envs, num_agents) ((..., 2) for positions).

    The reference implementation returns the same fields with shape (num_agents,).

    Attributes:
        ate: The agent ate an apple this step (its env reward includes +1).
        fired: The agent's (possibly NOOP-replaced) action was LASER.
        tagged: The agent was tagged out this step.
        in_target_zone: The agent's post-move cell lies in its team's target zone.
        in_banned_zone: The agent's post-move cell lies in its team's banned zone (none in the paper).
        us_hits: Agents of the firer's own team tagged by its beam this step.
        them_hits: Agents of other teams tagged by its beam this step.
        position: The agent's cell during this step (post-move, before tagging), map (x, y); (-1, -1) if it was
            out (tagged) at the start of the step.
        orientation: The agent's orientation after this step's rotation (0 UP, 1 RIGHT, 2 DOWN, 3 LEFT).
    """

    ate: np.ndarray
    fired: np.ndarray
    tagged: np.ndarray
    in_target_zone: np.ndarray
    in_banned_zone: np.ndarray
    us_hits: np.ndarray
    them_hits: np.ndarray
    position: np.ndarray
    orientation: np.ndarray

    FIELDS = ("ate", "fired", "tagged", "in_target_zone", "in_banned_zone", "us_hits", "them_hits", "position",
              "orientation")


@dataclass
class CrossingStep:
    """What one step of the game returns.

    Attributes:
        observations: uint8 (num_envs, num_agents, 7, view_width, view_depth), or the packed form
            (num_envs, num_agents, view_width, view_depth) whose bit k is layer k (see ``unpack_observations``).
        rewards: float32 (num_envs, num_agents): env rewards only (apples, river penalty), no culture terms.
        events: The per-agent events.
        truncated: True when this step reached the episode length (same for every env).
    """

    observations: np.ndarray
    rewards: np.ndarray
    events: CrossingEvents
    truncated: bool
