"""Follower teams assembled from trained teams' networks (:mod:`ctma.roles.split`, :mod:`ctma.roles.handoff`):
what they share. They train nothing: their config names the trained run directories, and they only act."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from ctma.config import ConfigError, StrictModel
from ctma.roles.base import Follower

A = TypeVar("A", bound="AssembledFollower")


class AssembledFollower(Follower):
    """A follower team built from trained teams; :meth:`train` refuses, naming what to train instead.

    Attributes:
        train_instead: What the refusal tells the user to train, e.g. ``"its parts (reinforce followers) and
            name them in the strategist's split_followers"``.
    """

    train_instead: ClassVar[str] = "the trained teams it is built from"

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.device: Any = "cpu"

    def train(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        """An assembled team does not train; train the teams it is built from."""
        raise ConfigError(f"a {self.id} follower team does not train: train {self.train_instead}")

    def load(self: A, run_dir: str | Path | None = None, device: Any = "cpu") -> A:
        """Act on ``device`` (the trained teams' run directories are in the config)."""
        self.device = device
        return self


__all__ = ["AssembledFollower"]
