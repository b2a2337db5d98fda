"""Scripted followers: hand-written actors registered as follower roles, so that a strategist, a pipeline or a
user names them by registry id like the learned ones.

:class:`ScriptedFollower` is their base and knows no game: a scripted actor is written for a game's
observations, so each game brings its own. The Crossing's, ``"zone-seeking"`` and ``"food-seeking"``, are
:mod:`ctma.games.crossing.followers`, registered by its plugin (their classes are still importable from
:mod:`ctma.roles`, a deprecated path).

A scripted follower learns nothing: :meth:`ScriptedFollower.train` returns at once and says so. Write another
by subclassing :class:`ScriptedFollower` with a ``Config``, an ``actor_class`` and the capabilities its actor
needs (``requires``), and registering it with :func:`~ctma.roles.base.register_role` (kind ``"follower"``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

from ctma.config import ConfigError
from ctma.roles.base import Actor, Follower, TeamExport, TeamExporter
from ctma.roles.world import SimSpec
from ctma.sims.games import default_game


class ScriptedFollower(Follower):
    """A follower whose policy is written by hand: no training, an actor for any game config it can read.

    Attributes:
        actor_class: The actor, built as ``actor_class(config, seed=seed, **params)`` (or override
            :meth:`make_actor`).
    """

    actor_class: ClassVar[Callable[..., Actor]]

    def train(self, sims: Sequence[SimSpec], *, seed: int = 0, **options: Any) -> Mapping[str, Any]:
        """Nothing to learn: returns ``{"trained": False}`` (the pipeline records that)."""
        return {"trained": False, "scripted": self.id}

    def actor(self, *, config: Any = None, seed: int = 0, **options: Any) -> Actor:
        """The actor for the game ``config`` (its view size; default the default game's), seeded with ``seed``.

        Raises:
            TypeError: For options the scripted actor does not take.
        """
        if options:
            raise TypeError(f"follower {self.id!r} takes only config and seed, got {sorted(options)}")
        return self.make_actor(config if config is not None else default_game(), seed)

    def make_actor(self, config: Any, seed: int) -> Actor:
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


def scripted_follower_ids() -> list[str]:
    """The registered follower ids whose role is scripted (needs no training)."""
    from ctma import registry

    def scripted(entry: Any) -> bool:
        return isinstance(entry, type) and issubclass(entry, ScriptedFollower)

    return [i for i in registry.ids("follower") if scripted(registry.spec("follower", i).entry_point)]


__all__ = ["ScriptedFollower", "scripted_follower_ids"]
