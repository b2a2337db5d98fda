"""Scripted followers: hand-written actors registered as follower roles, so that a strategist, a pipeline or a
user names them by registry id like the learned ones.

* ``"zone-seeking"`` (:class:`ZoneSeekingFollower`): walks to the target zone it sees and waits there.
* ``"food-seeking"`` (:class:`FoodSeekingFollower`): ignores zones, walks to the nearest food it sees (the
  local optimum of the paper's baseline, written by hand).

A scripted follower learns nothing: :meth:`ScriptedFollower.train` returns at once and says so. Write another
by subclassing :class:`ScriptedFollower` with a ``Config`` and an ``actor_class``, and
registering it with :func:`~ctma.roles.base.register_role` (kind ``"follower"``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

from pydantic import Field

from ctma.config import ConfigError, StrictModel
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.scripted import FoodSeekingActor, ZoneSeekingActor
from ctma.roles.base import Actor, Follower, TeamExport, TeamExporter, register_role
from ctma.roles.world import SimSpec


class ScriptedFollower(Follower):
    """A follower whose policy is written by hand: no training, an actor for any game config it can read.

    Attributes:
        actor_class: The actor, built as ``actor_class(config, seed=seed, **params)`` (or override
            :meth:`make_actor`).
    """

    actor_class: ClassVar[Callable[..., Actor]]
    requires: ClassVar[frozenset[str]] = frozenset({"crossing-observations"})  # the actors read its layers

    def train(self, sims: Sequence[SimSpec], *, seed: int = 0, **options: Any) -> Mapping[str, Any]:
        """Nothing to learn: returns ``{"trained": False}`` (the pipeline records that)."""
        return {"trained": False, "scripted": self.id}

    def actor(self, *, config: CrossingConfig | None = None, seed: int = 0, **options: Any) -> Actor:
        """The actor for the game ``config`` (its view size; default the paper's), seeded with ``seed``.

        Raises:
            TypeError: For options the scripted actor does not take.
        """
        if options:
            raise TypeError(f"follower {self.id!r} takes only config and seed, got {sorted(options)}")
        return self.make_actor(config if config is not None else CrossingConfig(), seed)

    def make_actor(self, config: CrossingConfig, seed: int) -> Actor:
        """Build the scripted actor for ``config`` with this role's parameters (by default
        ``actor_class(config, seed=seed, **params)``)."""
        return self.actor_class(config, seed=seed, **self.config.model_dump())

    def export_team_part(self, exporter: TeamExporter) -> TeamExport:
        """A scripted follower has no networks, and a team directory holds networks: it is refused in one line.

        Raises:
            ConfigError: Always, naming the follower.
        """
        raise ConfigError(
            f"follower {self.id!r} is scripted: it has no trained networks to export into a team; evaluate it "
            "in a pipeline, or export a trained follower"
        )


class ZoneSeekingConfig(StrictModel):
    """Parameters of the zone-seeking follower."""

    explore: float = Field(0.05, ge=0.0, le=1.0, description="probability of a random move or rotation")


@register_role("follower", "zone-seeking")
class ZoneSeekingFollower(ScriptedFollower):
    """Walks to the target zone it sees and waits there; otherwise heads east (scripted)."""

    Config = ZoneSeekingConfig
    actor_class = ZoneSeekingActor


class FoodSeekingConfig(StrictModel):
    """Parameters of the food-seeking follower."""

    turn: float = Field(0.25, ge=0.0, le=1.0, description="probability of a random rotation while wandering")


@register_role("follower", "food-seeking")
class FoodSeekingFollower(ScriptedFollower):
    """Ignores zones: walks to the nearest food it sees, else wanders (scripted)."""

    Config = FoodSeekingConfig
    actor_class = FoodSeekingActor


def scripted_follower_ids() -> list[str]:
    """The registered follower ids whose role is scripted (needs no training)."""
    from ctma import registry

    def scripted(entry: Any) -> bool:
        return isinstance(entry, type) and issubclass(entry, ScriptedFollower)

    return [i for i in registry.ids("follower") if scripted(registry.spec("follower", i).entry_point)]


__all__ = [
    "FoodSeekingFollower",
    "ScriptedFollower",
    "ZoneSeekingFollower",
    "scripted_follower_ids",
]
