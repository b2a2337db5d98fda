"""ctma's game-free cultures: they read only what every game reports (env rewards, the team of each agent).

=====================  ==============================================================  ===================
id                     shaped reward c per agent and step                              parameters
=====================  ==============================================================  ===================
``individualist``      0 (the agent keeps only its env reward)                         none
``cooperative``        share * (mean env reward of the agent's team - own env reward)  share=1
=====================  ==============================================================  ===================

With ``share=1`` a cooperative agent's total reward ``r + c`` is exactly its team's mean env reward, so the
team's summed reward is unchanged and every teammate sees the same signal. ``cooperative`` takes ``teams``
(team index per agent; ``None`` = one team).

A game's own cultures read its own event fields and live with the game: the Crossing's (``pacifist``,
``pacifist_follower``, ``harvest_follower``, ``no_fragging``, ``pacifist_exile``, ``warlike``) are in
:mod:`ctma.games.crossing.cultures`; their classes are still importable from here (deprecated path).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field, field_validator

from ctma.cultures.base import Culture, CultureParams, register_culture

MOVED_TO_THE_CROSSING = ("Pacifist", "PacifistFollower", "HarvestFollower", "NoFragging", "PacifistExile", "Warlike")
"""Classes of this module's former contents that moved to :mod:`ctma.games.crossing.cultures`."""


def __getattr__(name: str) -> Any:
    """The deprecated import path of the Crossing's cultures."""
    if name in MOVED_TO_THE_CROSSING:
        from ctma.games.crossing import cultures

        return getattr(cultures, name)
    raise AttributeError(f"module 'ctma.cultures.builtin' has no attribute {name!r}")


class Individualist(Culture):
    """No shaping: every agent keeps only its env reward."""

    name = "individualist"

    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        return np.zeros(env_rewards.shape, dtype=np.float32)


class Cooperative(Culture):
    """Each agent's total reward moves toward its team's mean env reward (``share`` = 1: exactly the mean)."""

    name = "cooperative"

    class Config(CultureParams):
        share: float = Field(1.0, description="how far each total moves toward the team mean (1: all the way)")
        teams: list[int] | None = Field(None, description="team index per agent (None: one team)")

        @field_validator("teams")
        @classmethod
        def _team_indices(cls, teams: list[int] | None) -> list[int] | None:
            if teams is not None and any(t < 0 for t in teams):
                raise ValueError(f"teams must hold team indices >= 0, got {teams}")
            return teams

    config: Config

    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        rewards = env_rewards.astype(np.float32, copy=False)
        num_agents = rewards.shape[-1]
        teams = self.config.teams
        if teams is None:
            team_mean = np.broadcast_to(rewards.mean(axis=-1, keepdims=True), rewards.shape)
        else:
            if len(teams) != num_agents:
                raise ValueError(
                    f"cooperative culture has {len(teams)} teams entries, the step has {num_agents} agents"
                )
            team_mean = _team_mean(rewards, np.asarray(teams))
        return self.config.share * (team_mean - rewards)


def _team_mean(values: np.ndarray, teams: np.ndarray) -> np.ndarray:
    """For each agent (last axis), the mean of ``values`` over the agents of its team."""
    one_hot = (teams[:, None] == np.arange(teams.max() + 1)[None, :]).astype(np.float32)  # (N, K)
    sums = values @ one_hot  # (..., K)
    counts = one_hot.sum(axis=0)  # (K,), every used team has >= 1 member
    means = sums / np.maximum(counts, 1.0)
    return means[..., teams]


BUILTIN_CULTURES: tuple[type[Culture], ...] = (Individualist, Cooperative)
"""The game-free cultures, registered on import."""

for _cls in BUILTIN_CULTURES:
    register_culture(_cls.name, _cls)
