"""ctma's built-in cultures.

``pacifist`` and ``pacifist_follower`` are the two cultures of the paper (docs/crossing.md, "How the original
trained"). The original code base also names ``individualist``, ``cooperative``, ``no_fragging``,
``pacifist_exile`` and ``warlike`` without the paper using them; the definitions below are **ctma's own**,
chosen to match their names:

=====================  ==============================================================  ===================
id                     shaped reward c per agent and step                              parameters
=====================  ==============================================================  ===================
``individualist``      0 (the agent keeps only its env reward)                         none
``pacifist``           laser_penalty * fired                                           laser_penalty=-1
``pacifist_follower``  laser_penalty * fired + target_reward * in_target_zone          laser_penalty=-1,
                                                                                       target_reward=5
``cooperative``        share * (mean env reward of the agent's team - own env reward)  share=1
``no_fragging``        us_hit_penalty * us_hits                                        us_hit_penalty=-1
``pacifist_exile``     laser_penalty * fired + banned_penalty * in_banned_zone         laser_penalty=-1,
                                                                                       banned_penalty=-1
``warlike``            them_hit_reward * them_hits + us_hit_penalty * us_hits          them_hit_reward=1,
                                                                                       us_hit_penalty=-1
=====================  ==============================================================  ===================

With ``share=1`` a cooperative agent's total reward ``r + c`` is exactly its team's mean env reward, so the
team's summed reward is unchanged and every teammate sees the same signal. ``cooperative`` takes ``teams``
(team index per agent; ``None`` = one team).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ctma.cultures.base import Culture, check_number, register_culture
from ctma.sims.crossing.types import CrossingEvents


class Individualist(Culture):
    """No shaping: every agent keeps only its env reward."""

    name = "individualist"

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        return np.zeros(env_rewards.shape, dtype=np.float32)


class Pacifist(Culture):
    """A penalty for every laser shot (the paper's baseline culture)."""

    name = "pacifist"

    def __init__(self, laser_penalty: float = -1.0) -> None:
        self.laser_penalty = check_number("laser_penalty", laser_penalty)

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        return self.laser_penalty * np.asarray(events.fired, dtype=np.float32)


class PacifistFollower(Culture):
    """A laser penalty plus a reward per step inside the team's target zone (the paper's follower culture)."""

    name = "pacifist_follower"

    def __init__(self, laser_penalty: float = -1.0, target_reward: float = 5.0) -> None:
        self.laser_penalty = check_number("laser_penalty", laser_penalty)
        self.target_reward = check_number("target_reward", target_reward)

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        fired = np.asarray(events.fired, dtype=np.float32)
        in_zone = np.asarray(events.in_target_zone, dtype=np.float32)
        return self.laser_penalty * fired + self.target_reward * in_zone


class Cooperative(Culture):
    """Each agent's total reward moves toward its team's mean env reward (``share`` = 1: exactly the mean)."""

    name = "cooperative"

    def __init__(self, share: float = 1.0, teams: Sequence[int] | None = None) -> None:
        self.share = check_number("share", share)
        if teams is not None:
            teams = [int(t) for t in teams]
            if any(t < 0 for t in teams):
                raise ValueError(f"teams must hold team indices >= 0, got {teams}")
        self.teams = teams

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        rewards = env_rewards.astype(np.float32, copy=False)
        num_agents = rewards.shape[-1]
        if self.teams is None:
            team_mean = np.broadcast_to(rewards.mean(axis=-1, keepdims=True), rewards.shape)
        else:
            if len(self.teams) != num_agents:
                raise ValueError(
                    f"cooperative culture has {len(self.teams)} teams entries, the step has "
                    f"{num_agents} agents"
                )
            team_mean = _team_mean(rewards, np.asarray(self.teams))
        return self.share * (team_mean - rewards)


def _team_mean(values: np.ndarray, teams: np.ndarray) -> np.ndarray:
    """For each agent (last axis), the mean of ``values`` over the agents of its team."""
    one_hot = (teams[:, None] == np.arange(teams.max() + 1)[None, :]).astype(np.float32)  # (N, K)
    sums = values @ one_hot  # (..., K)
    counts = one_hot.sum(axis=0)  # (K,), every used team has >= 1 member
    means = sums / np.maximum(counts, 1.0)
    return means[..., teams]


class NoFragging(Culture):
    """A penalty for every teammate tagged by the agent's beam."""

    name = "no_fragging"

    def __init__(self, us_hit_penalty: float = -1.0) -> None:
        self.us_hit_penalty = check_number("us_hit_penalty", us_hit_penalty)

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        return self.us_hit_penalty * np.asarray(events.us_hits, dtype=np.float32)


class PacifistExile(Culture):
    """A laser penalty plus a penalty for every step inside the team's banned zone."""

    name = "pacifist_exile"

    def __init__(self, laser_penalty: float = -1.0, banned_penalty: float = -1.0) -> None:
        self.laser_penalty = check_number("laser_penalty", laser_penalty)
        self.banned_penalty = check_number("banned_penalty", banned_penalty)

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        fired = np.asarray(events.fired, dtype=np.float32)
        banned = np.asarray(events.in_banned_zone, dtype=np.float32)
        return self.laser_penalty * fired + self.banned_penalty * banned


class Warlike(Culture):
    """A reward for every agent of another team tagged, a penalty for every teammate tagged."""

    name = "warlike"

    def __init__(self, them_hit_reward: float = 1.0, us_hit_penalty: float = -1.0) -> None:
        self.them_hit_reward = check_number("them_hit_reward", them_hit_reward)
        self.us_hit_penalty = check_number("us_hit_penalty", us_hit_penalty)

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        them = np.asarray(events.them_hits, dtype=np.float32)
        us = np.asarray(events.us_hits, dtype=np.float32)
        return self.them_hit_reward * them + self.us_hit_penalty * us


BUILTIN_CULTURES: tuple[type[Culture], ...] = (
    Individualist,
    Pacifist,
    PacifistFollower,
    Cooperative,
    NoFragging,
    PacifistExile,
    Warlike,
)

for _cls in BUILTIN_CULTURES:
    register_culture(_cls.name, _cls)
