"""The Crossing's follower rules and view: what the composed follower (:mod:`ctma.roles.composed`) reads of the
Crossing's own perception, registered by the Crossing as any game registers its own.

Rules (registry kind ``"follower-rule"``), each over the Crossing's ``in_target_zone`` event (the agent's cell lies
in its team's target zone after the step):

* ``in-zone`` — the agent stood in the zone at the last step;
* ``ate-in-zone`` — the agent has eaten an apple while standing in the zone this episode (a handoff's switch);
* ``ate-outside-zone-lately`` (``window``, default 32) — the agent ate an apple outside the zone within the last
  ``window`` steps (a keeper of a pile at home).

One rule reads the agent's observation instead of its events:

* ``sees-zone`` — a cell of its team's target zone lies in the agent's view now (the target-zone layer of its
  observation is set somewhere): the zone is near enough to follow. A team whose agents eat with a network that
  sees no zone and follow with another while they see the zone is called by its leader bringing the zone to them,
  with no step of the call set in the followers.

View (registry kind ``"follower-view"``): ``hide-zone`` — the observations with the Crossing's target-zone layer
cleared (for networks that trained without a zone).

This module imports only the foundation (configs, the registry) and the Crossing's own config, so that the game's
package registers them on import without importing the roles.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from ctma import registry
from ctma.config import StrictModel, coerce
from ctma.games.crossing.config import LAYER_NAMES

RULE_KIND = "follower-rule"  # ctma.roles.composed.RULE_KIND, named here without importing the roles
VIEW_KIND = "follower-view"  # ctma.roles.composed.VIEW_KIND
CROSSING_OBSERVATIONS = "crossing-observations"  # ctma.roles.capabilities.CROSSING_OBSERVATIONS

TARGET_ZONE_LAYER = LAYER_NAMES.index("target_zone")
"""The layer of the Crossing's observations that marks its team's target zone (bit 6 of a packed cell)."""


class _NoParams(StrictModel):
    pass


class WindowConfig(StrictModel):
    window: int = Field(32, ge=1, description="steps back from the current one")


class _CrossingRule:
    """A rule (or view) of the Crossing: its parameters validated as its ``Config`` says, one line on error."""

    id: ClassVar[str] = ""
    Config: ClassVar[type[StrictModel]] = _NoParams
    requires: ClassVar[frozenset[str]] = frozenset({CROSSING_OBSERVATIONS})

    def __init__(self, **params: Any) -> None:
        self.config: Any = coerce(type(self).Config, params, what=f"rule {type(self).id!r}")

    def reset(self, num_envs: int, num_agents: int) -> None:
        """Start new episodes."""

    def after_step(self, step: int, events: Any) -> None:
        """Note what the agents perceived of ``step``."""


def _in_zone(events: Any) -> np.ndarray:
    return np.asarray(events.in_target_zone, dtype=bool)


class InZone(_CrossingRule):
    """Holds for an agent that stood in its team's target zone at the last step."""

    def reset(self, num_envs: int, num_agents: int) -> None:
        self.inside = np.zeros((num_envs, num_agents), dtype=bool)

    def holds(self, step: int, observations: np.ndarray) -> np.ndarray:
        return self.inside

    def after_step(self, step: int, events: Any) -> None:
        self.inside = _in_zone(events).copy()


class AteInZone(_CrossingRule):
    """Holds for an agent once it has eaten an apple while standing in its team's target zone this episode."""

    def reset(self, num_envs: int, num_agents: int) -> None:
        self.seen = np.zeros((num_envs, num_agents), dtype=bool)

    def holds(self, step: int, observations: np.ndarray) -> np.ndarray:
        return self.seen

    def after_step(self, step: int, events: Any) -> None:
        self.seen |= np.asarray(events.ate, dtype=bool) & _in_zone(events)


class AteOutsideZoneLately(_CrossingRule):
    """Holds for an agent that ate an apple outside its team's target zone within the last ``window`` steps."""

    Config = WindowConfig

    def reset(self, num_envs: int, num_agents: int) -> None:
        self.last = np.full((num_envs, num_agents), -(self.config.window + 1), dtype=np.int64)

    def holds(self, step: int, observations: np.ndarray) -> np.ndarray:
        return (step - self.last) <= self.config.window

    def after_step(self, step: int, events: Any) -> None:
        self.last[np.asarray(events.ate, dtype=bool) & ~_in_zone(events)] = step


class SeesZone(_CrossingRule):
    """Holds for an agent whose view shows a cell of its team's target zone (its observation's target-zone layer)."""

    def holds(self, step: int, observations: np.ndarray) -> np.ndarray:
        obs = np.asarray(observations)
        if obs.ndim == 5:  # unpacked layers (E, N, L, W, D)
            return np.asarray(obs[:, :, TARGET_ZONE_LAYER].reshape(obs.shape[0], obs.shape[1], -1).any(axis=2))
        if obs.ndim != 4:
            raise ValueError(
                f"sees-zone: observations must be (E, N, W, D) packed or (E, N, L, W, D) unpacked, got {obs.shape}"
            )
        bit = np.asarray(1 << TARGET_ZONE_LAYER, dtype=obs.dtype)
        return np.asarray(((obs & bit) != 0).reshape(obs.shape[0], obs.shape[1], -1).any(axis=2))


class HideZone(_CrossingRule):
    """The observations with the Crossing's target-zone layer cleared (networks trained without a zone)."""

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        obs = np.asarray(observations)
        if obs.ndim == 5:  # unpacked layers
            cleared = obs.copy()
            cleared[:, :, TARGET_ZONE_LAYER] = 0
            return cleared
        return obs & np.asarray(~(1 << TARGET_ZONE_LAYER) & np.iinfo(obs.dtype).max, dtype=obs.dtype)


def register_rules() -> None:
    """Register the Crossing's follower rules and view (idempotent: a second import registers nothing new)."""
    entries = (
        (RULE_KIND, "in-zone", InZone),
        (RULE_KIND, "ate-in-zone", AteInZone),
        (RULE_KIND, "ate-outside-zone-lately", AteOutsideZoneLately),
        (RULE_KIND, "sees-zone", SeesZone),
        (VIEW_KIND, "hide-zone", HideZone),
    )
    for kind, rule_id, cls in entries:
        cls.id = rule_id
        doc = (cls.__doc__ or "").strip().splitlines()
        registry.register(kind, rule_id, cls, description=doc[0] if doc else "", override=True)


register_rules()

__all__ = [
    "TARGET_ZONE_LAYER",
    "AteInZone",
    "AteOutsideZoneLately",
    "HideZone",
    "InZone",
    "SeesZone",
    "register_rules",
]
