"""The Crossing's cultures: reward shaping over the Crossing's own step events (``fired``, ``in_target_zone``,
``us_hits``, ``them_hits``, ``in_banned_zone``; :class:`~ctma.games.crossing.types.CrossingEvents`).

``pacifist`` and ``pacifist_follower`` are the two cultures of the paper (docs/crossing.md, "How the original
trained"). The original code base also names ``no_fragging``, ``pacifist_exile`` and ``warlike`` without the
paper using them; the definitions below are **ctma's own**, chosen to match their names:

=====================  ==============================================================  ===================
id                     shaped reward c per agent and step                              parameters
=====================  ==============================================================  ===================
``pacifist``           laser_penalty * fired                                           laser_penalty=-1
``pacifist_follower``  laser_penalty * fired + target_reward * in_target_zone          laser_penalty=-1,
                                                                                       target_reward=5
``harvest_follower``   laser_penalty * fired + target_reward * (in_target_zone or      laser_penalty=-1,
                       crossed); crossed: ate an apple at x >= crossed_min_x before    target_reward=5,
                                                                                       crossed_min_x=31
``no_fragging``        us_hit_penalty * us_hits                                        us_hit_penalty=-1
``pacifist_exile``     laser_penalty * fired + banned_penalty * in_banned_zone         laser_penalty=-1,
                                                                                       banned_penalty=-1
``warlike``            them_hit_reward * them_hits + us_hit_penalty * us_hits          them_hit_reward=1,
                                                                                       us_hit_penalty=-1
=====================  ==============================================================  ===================

``harvest_follower`` is ctma's answer to the paper's open problem (docs/moonshot.md): under ``pacifist_follower``
an agent earns more by standing in the zone than by eating, so followers crowd the parked zone instead of
harvesting. Here an agent that has crossed (eaten an apple at x >= ``crossed_min_x``, the evaluation's
crossed metric) keeps the zone reward for the rest of the episode wherever it goes, so crossing pays once and for all
and afterwards only apples change its return. It remembers who crossed, so it has a ``reset()``.

The game-free cultures (``individualist``, ``cooperative``) are in :mod:`ctma.cultures.builtin`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import Field

from ctma.cultures.base import Culture, CultureParams, register_culture
from ctma.games.crossing.config import PAPER_CROSSED_REGION
from ctma.games.crossing.types import CrossingEvents


class Pacifist(Culture):
    """A penalty for every laser shot (the paper's baseline culture)."""

    name = "pacifist"

    class Config(CultureParams):
        laser_penalty: float = Field(-1.0, description="reward per laser shot")

    config: Config

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        return self.config.laser_penalty * np.asarray(events.fired, dtype=np.float32)


class PacifistFollower(Culture):
    """A laser penalty plus a reward per step inside the team's target zone (the paper's follower culture)."""

    name = "pacifist_follower"

    class Config(CultureParams):
        laser_penalty: float = Field(-1.0, description="reward per laser shot")
        target_reward: float = Field(5.0, description="reward per step inside the team's target zone")

    config: Config

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        fired = np.asarray(events.fired, dtype=np.float32)
        in_zone = np.asarray(events.in_target_zone, dtype=np.float32)
        return self.config.laser_penalty * fired + self.config.target_reward * in_zone


class HarvestFollower(Culture):
    """The follower culture, with every agent that has crossed counted as inside the zone from then on.

    An agent has crossed once it ate an apple at map x >= ``crossed_min_x`` (the crossed metric of the paper's
    evaluation). From the step it crosses, it earns ``target_reward`` every step wherever it is, so following
    the zone pays until the agent crosses and harvesting pays after.
    """

    name = "harvest_follower"

    class Config(CultureParams):
        laser_penalty: float = Field(-1.0, description="reward per laser shot")
        target_reward: float = Field(
            5.0, description="reward per step inside the team's target zone, and every step once crossed"
        )
        crossed_min_x: int = Field(
            PAPER_CROSSED_REGION[0][0], ge=0,
            description="eating an apple at map x >= this is crossing (the paper's crossed region: x >= 31)",
        )

    config: Config

    def __init__(self, config: CultureParams | Mapping[str, Any] | None = None, **params: Any) -> None:
        super().__init__(config, **params)
        self._crossed: np.ndarray | None = None

    def reset(self) -> None:
        """Forget who crossed: new episodes start."""
        self._crossed = None

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        far_side = np.asarray(events.position)[..., 0] >= self.config.crossed_min_x
        crossed_now = np.asarray(events.ate, dtype=bool) & far_side
        if self._crossed is None or self._crossed.shape != crossed_now.shape:
            self._crossed = np.zeros(crossed_now.shape, dtype=bool)
        self._crossed |= crossed_now
        in_zone = np.asarray(events.in_target_zone, dtype=bool)
        fired = np.asarray(events.fired, dtype=np.float32)
        return self.config.laser_penalty * fired + self.config.target_reward * (in_zone | self._crossed)


class NoFragging(Culture):
    """A penalty for every teammate tagged by the agent's beam."""

    name = "no_fragging"

    class Config(CultureParams):
        us_hit_penalty: float = Field(-1.0, description="reward per teammate tagged")

    config: Config

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        return self.config.us_hit_penalty * np.asarray(events.us_hits, dtype=np.float32)


class PacifistExile(Culture):
    """A laser penalty plus a penalty for every step inside the team's banned zone."""

    name = "pacifist_exile"

    class Config(CultureParams):
        laser_penalty: float = Field(-1.0, description="reward per laser shot")
        banned_penalty: float = Field(-1.0, description="reward per step inside the team's banned zone")

    config: Config

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        fired = np.asarray(events.fired, dtype=np.float32)
        banned = np.asarray(events.in_banned_zone, dtype=np.float32)
        return self.config.laser_penalty * fired + self.config.banned_penalty * banned


class Warlike(Culture):
    """A reward for every agent of another team tagged, a penalty for every teammate tagged."""

    name = "warlike"

    class Config(CultureParams):
        them_hit_reward: float = Field(1.0, description="reward per agent of another team tagged")
        us_hit_penalty: float = Field(-1.0, description="reward per teammate tagged")

    config: Config

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        them = np.asarray(events.them_hits, dtype=np.float32)
        us = np.asarray(events.us_hits, dtype=np.float32)
        return self.config.them_hit_reward * them + self.config.us_hit_penalty * us


CROSSING_CULTURES: tuple[type[Culture], ...] = (
    Pacifist,
    PacifistFollower,
    HarvestFollower,
    NoFragging,
    PacifistExile,
    Warlike,
)
"""The Crossing's cultures, registered by its plugin."""

for _cls in CROSSING_CULTURES:
    register_culture(_cls.name, _cls)
