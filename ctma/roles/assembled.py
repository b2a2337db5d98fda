"""Follower teams assembled from trained teams' networks (:mod:`ctma.roles.split`, :mod:`ctma.roles.handoff`):
what they share. They train nothing: their config names the trained run directories, and they only act."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from pydantic import Field

from ctma.config import ConfigError, StrictModel
from ctma.learn.networks import BatchedTeamPolicy
from ctma.roles.base import Follower

A = TypeVar("A", bound="AssembledFollower")


class TrainedRun(StrictModel):
    """A trained follower team an assembled team takes networks from: its run directory and checkpoint."""

    run_dir: str = Field(..., min_length=1, description="the trained follower team's run directory")
    checkpoint: int | None = Field(None, ge=1, description="which checkpoint (default: the latest)")
    members: list[int] | None = Field(
        None,
        description="which of the team's networks each agent acts with (agent i: members[i]; a member named "
        "for every agent makes a team of its clones); default: agent i acts with network i",
    )


def trained_policy(run: TrainedRun, device: Any = "cpu") -> BatchedTeamPolicy:
    """The networks of a trained team, read from its run (the run's first run of the batch), each agent's
    network chosen by ``run.members``.

    Raises:
        ConfigError: If ``members`` does not name one of the team's networks for each of its agents.
    """
    from ctma.io.runs import RunDir
    from ctma.training.run import load_trainer

    _, trainer, _ = load_trainer(RunDir.open(run.run_dir), run.checkpoint)
    policy = trainer.policy_for_run(0)
    if run.members is not None:
        policy = with_members(policy, run.members, what=run.run_dir)
    return policy.to(device)


def with_members(policy: BatchedTeamPolicy, members: Sequence[int], what: str = "the team") -> BatchedTeamPolicy:
    """A policy whose agent i acts with ``policy``'s member ``members[i]`` (one network per agent).

    Raises:
        ConfigError: If ``members`` does not name one member of ``policy`` per agent.
    """
    count = policy.num_members
    if len(members) != count or any(not 0 <= m < count for m in members):
        raise ConfigError(
            f"members of {what} must name one of its networks 0..{count - 1} for each of its {count} agents, "
            f"got {list(members)}"
        )
    return policy.select_networks([policy.network_of(m) for m in members], members_per_network=1)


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


__all__ = ["AssembledFollower", "TrainedRun", "trained_policy", "with_members"]
