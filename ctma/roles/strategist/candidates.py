"""The candidate (leader, follower) pairs a strategist chooses from.

:class:`CandidateSetConfig` names leader candidates and follower candidates by registry id with parameters,
and the pairs played. Followers are roles like any other: learned ones (``"reinforce"``) and scripted ones
(``"zone-seeking"``, which walks to the zone it sees, and ``"food-seeking"``, a baseline-like actor that
ignores zones and stays near the food it sees; :mod:`ctma.roles.scripted`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, cast

from pydantic import Field, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles.base import Actor, PolicyChoice, make_role
from ctma.roles.leaders.base import LeaderBase
from ctma.roles.refs import RoleRef
from ctma.roles.world import Problem
from ctma.seeding import derive_seed
from ctma.sims.protocol import GameConfig

MOVED_TO_THE_CROSSING = ("FoodSeekingActor",)
"""Names this module used to give that are the Crossing's (:mod:`ctma.games.crossing.scripted`)."""


def __getattr__(name: str) -> Any:
    """The deprecated import path of the Crossing's food-seeking actor."""
    if name in MOVED_TO_THE_CROSSING:
        from ctma.games.crossing import scripted

        return getattr(scripted, name)
    raise AttributeError(f"module 'ctma.roles.strategist.candidates' has no attribute {name!r}")


# ---------------------------------------------------------------------- candidate sets


class _Candidate(RoleRef):
    """A candidate always has a name (default: its id) and a registered id of its ``kind``."""

    kind: ClassVar[str] = ""

    name: str = Field(..., min_length=1, description="its name among the candidates (default: the id)")

    @model_validator(mode="before")
    @classmethod
    def _named(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and data.get("name") is None and "id" in data:
            return {**data, "name": data["id"]}
        return data

    @field_validator("id")
    @classmethod
    def _registered(cls, role_id: str) -> str:
        known = registry.ids(cls.kind)
        if role_id not in known:
            raise ValueError(f"unknown {cls.kind} id {role_id!r}; registered {cls.kind} ids: {', '.join(known)}")
        return role_id


class LeaderCandidate(_Candidate):
    """A leader policy the strategist may pick: a registry ``"leader"`` id (e.g. none, goal-straight, feedback,
    paper-T8), a name and its parameters."""

    kind: ClassVar[str] = "leader"


class FollowerCandidate(_Candidate):
    """A follower policy the strategist may pick: a registry ``"follower"`` role (scripted, e.g. zone-seeking
    and food-seeking, or learned), a name and its parameters."""

    kind: ClassVar[str] = "follower"


class CandidateSetConfig(StrictModel):
    """The (leader, follower) pairs a master policy chooses from.

    ``pairs`` lists (leader name, follower name); default: every leader with every follower.
    """

    leaders: list[LeaderCandidate]
    followers: list[FollowerCandidate]
    pairs: list[tuple[str, str]] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> CandidateSetConfig:
        if not self.leaders or not self.followers:
            raise ValueError("the candidate set is empty: it needs at least one leader and one follower")
        for what, items in (("leader", self.leaders), ("follower", self.followers)):
            names = [c.name for c in items]
            if len(set(names)) != len(names):
                raise ValueError(f"{what} candidate names must be unique, got {names}")
        if self.pairs is not None:
            if not self.pairs:
                raise ValueError("the candidate set is empty: pairs must not be an empty list")
            leaders = {c.name for c in self.leaders}
            followers = {c.name for c in self.followers}
            for leader, follower in self.pairs:
                if leader not in leaders:
                    raise ValueError(
                        f"pair ({leader}, {follower}): unknown leader {leader!r}; known: {sorted(leaders)}"
                    )
                if follower not in followers:
                    raise ValueError(
                        f"pair ({leader}, {follower}): unknown follower {follower!r}; known: {sorted(followers)}"
                    )
            if len(set(self.pairs)) != len(self.pairs):
                raise ValueError("pairs must not repeat")
        return self

    def pair_list(self) -> list[PolicyChoice]:
        """Every candidate pair, in order."""
        if self.pairs is not None:
            return [PolicyChoice(leader, follower) for leader, follower in self.pairs]
        return [PolicyChoice(leader.name, follower.name) for leader in self.leaders for follower in self.followers]

    def leader(self, name: str) -> LeaderCandidate:
        """The leader candidate called ``name``."""
        for candidate in self.leaders:
            if candidate.name == name:
                return candidate
        raise KeyError(f"unknown leader candidate {name!r}; candidates: {[c.name for c in self.leaders]}")

    def follower(self, name: str) -> FollowerCandidate:
        """The follower candidate called ``name``."""
        for candidate in self.followers:
            if candidate.name == name:
                return candidate
        raise KeyError(f"unknown follower candidate {name!r}; candidates: {[c.name for c in self.followers]}")


def pair_name(choice: PolicyChoice) -> str:
    """``"leader+follower"``."""
    return f"{choice.leader_id}+{choice.follower_id}"


def default_candidates(feedback_params: Mapping[str, Any] | None = None) -> CandidateSetConfig:
    """A small candidate set: zone-following teams under five leaders, and a zone-ignoring baseline team.

    Leaders: ``none``, three goal-directed trajectories (straight, east-then-south, south-then-east; waypoints
        every
    10 cells, 60 steps each) and the ``feedback`` leader (``feedback_params``: e.g. a
    :class:`~ctma.roles.leaders.CEMResult`'s ``config.model_dump()``, default its defaults). Followers:
    ``zone-seeking`` and ``food-seeking``. A zone-ignoring follower plays the same episodes under every
    leader, so it is paired with ``none`` only.
    """
    params = {k: v for k, v in dict(feedback_params or {}).items() if k != "goal"}  # the goal is the problem's
    trajectory = {"step_cells": 10, "dwell": 60, "final_dwell": 400}
    leaders = [
        LeaderCandidate(name="none", id="none"),
        LeaderCandidate(name="straight", id="goal-straight", params=trajectory),
        LeaderCandidate(name="east-then-south", id="goal-east-then-south", params=trajectory),
        LeaderCandidate(name="south-then-east", id="goal-south-then-east", params=trajectory),
        LeaderCandidate(name="feedback", id="feedback", params=params),
    ]
    followers = [
        FollowerCandidate(name="zone-seeking", id="zone-seeking"),
        FollowerCandidate(name="food-seeking", id="food-seeking"),
    ]
    pairs = [(leader.name, "zone-seeking") for leader in leaders] + [("none", "food-seeking")]
    return CandidateSetConfig(leaders=leaders, followers=followers, pairs=pairs)


def make_candidate_leader(candidate: LeaderCandidate) -> LeaderBase:
    """A fresh leader for ``candidate`` (reset it with the problem before use)."""
    leader = registry.make("leader", candidate.id, **candidate.params)
    if not isinstance(leader, LeaderBase):
        raise ConfigError(f"leader {candidate.id!r} does not have the batched leader interface (reset/zones)")
    return leader


def make_candidate_follower(candidate: FollowerCandidate, config: GameConfig, seed: int) -> Actor:
    """The actor of ``candidate`` for the game ``config``, seeded with ``seed``."""
    from ctma.roles.scripted import ScriptedFollower

    role = make_role("follower", candidate.id, candidate.params)
    if isinstance(role, ScriptedFollower):  # written for a game: it needs the game's view size
        return role.actor(config=cast(Any, config), seed=seed)  # the game it is written for, as the game types it
    return role.actor(seed=seed)  # type: ignore[attr-defined]


def candidate_team(
    leader: LeaderCandidate,
    follower: FollowerCandidate,
    problem: Problem,
    env_config: GameConfig,
    num_envs: int = 1,
    seed: int = 0,
) -> tuple[LeaderBase, Actor]:
    """A pair's leader (reset toward ``problem``'s goal for ``num_envs`` episodes) and follower actor, each
    seeded from ``seed`` as every evaluation of a pair seeds them (a strategist's team, a payoff cell's)."""
    made = make_candidate_leader(leader)
    made.reset(problem, num_envs=num_envs, seed=derive_seed(seed, "leader"), env_config=env_config)
    return made, make_candidate_follower(follower, env_config, derive_seed(seed, "follower"))
