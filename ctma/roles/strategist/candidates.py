"""The candidate (leader, follower) pairs a strategist chooses from, and the scripted followers they can name.

:class:`CandidateSetConfig` names leader candidates (registry ids with parameters) and follower candidates (a
scripted actor of :data:`SCRIPTED_FOLLOWERS` — ``"zone-seeking"``, which walks to the zone it sees, and
``"food-seeking"`` (:class:`FoodSeekingActor`), a baseline-like actor that ignores zones and stays near the
food it sees — or any follower role in the registry) and the pairs played.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles.base import Actor, PolicyChoice, make_role
from ctma.roles.leaders.base import LeaderBase
from ctma.roles.refs import RoleRef
from ctma.sims.crossing.config import (
    FORWARD,
    NOOP,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    STEP_RIGHT,
    CrossingConfig,
)
from ctma.sims.crossing.engine import FOOD, US, WALL
from ctma.sims.crossing.scripted import ZoneSeekingActor

# ---------------------------------------------------------------------- candidate followers


class FoodSeekingActor:
    """A baseline-like follower that ignores zones: it walks to the nearest food it sees, else wanders.

    Per agent, from its own packed observation: out of play (all-zero view) NOOP; food in view (its own cell
    excluded: that apple is being eaten) — aim at the nearest (Manhattan in the view, ties at random): rotate
        to
    face it when it is level, step forward when it is at least as far ahead as aside (sideways round a
    teammate or wall ahead), else step sideways; no food in view — rotate with probability ``turn`` (either
    way), else step forward (rotate when blocked). It never fires. Like the paper's baseline it tends to stay
    by the first food it finds, the local optimum.

    Args:
        config: The game (view size); default the paper's.
        seed: Seed of its random choices.
        turn: Probability of a random rotation while wandering.
    """

    follows_zone = False

    def __init__(self, config: CrossingConfig | None = None, seed: int = 0, turn: float = 0.25) -> None:
        config = config if config is not None else CrossingConfig()
        if not 0.0 <= turn <= 1.0:
            raise ValueError(f"turn must lie in [0, 1], got {turn}")
        self.turn = turn
        self.view_shape = (config.view_width, config.view_depth)
        self.left = config.view_width // 2
        self._rng = np.random.default_rng(seed)
        lateral = np.arange(config.view_width)[:, None] - self.left
        depth = np.arange(config.view_depth)[None, :]
        distance = (np.abs(lateral) + depth).astype(np.float64)
        distance[self.left, 0] = np.inf  # its own cell
        self._distance = distance.ravel()
        self._lateral = np.broadcast_to(lateral, self.view_shape).ravel()
        self._depth = np.broadcast_to(depth, self.view_shape).ravel()

    def reset(self) -> None:
        """Nothing to forget (it keeps no per-episode state); the random stream goes on."""

    def __call__(self, packed: np.ndarray) -> np.ndarray:
        """Actions (B, N) int64 for packed observations (B, N, W, D)."""
        packed = np.asarray(packed, dtype=np.uint8)
        if packed.ndim != 4 or packed.shape[2:] != self.view_shape:
            raise ValueError(
                f"expected packed observations (B, N, {self.view_shape[0]}, {self.view_shape[1]}), "
                f"got {packed.shape}"
            )
        batch = packed.shape[:2]
        flat = packed.reshape(*batch, -1)
        own = self.left * self.view_shape[1]
        out = (flat[..., own] & US) == 0
        if self.view_shape[1] > 1:
            blocked = (flat[..., own + 1] & (US | WALL)) != 0
        else:
            blocked = np.ones(batch, dtype=bool)
        score = np.where((flat & FOOD) != 0, self._distance + self._rng.random(flat.shape) * 0.5, np.inf)
        target = score.argmin(axis=-1)
        sees_food = np.isfinite(score.min(axis=-1))
        lateral, depth = self._lateral[target], self._depth[target]
        coin = self._rng.random(batch) < 0.5
        side = np.where(
            lateral > 0, STEP_RIGHT, np.where(lateral < 0, STEP_LEFT, np.where(coin, STEP_RIGHT, STEP_LEFT))
        )
        seek = np.where(
            depth == 0,
            np.where(lateral > 0, ROTATE_RIGHT, ROTATE_LEFT),
            np.where(depth >= np.abs(lateral), np.where(blocked, side, FORWARD), side),
        )
        turn = np.where(coin, ROTATE_RIGHT, ROTATE_LEFT)
        wander = np.where(blocked | (self._rng.random(batch) < self.turn), turn, FORWARD)
        actions = np.where(sees_food, seek, wander)
        return np.where(out, NOOP, actions).astype(np.int64)


ScriptedFollowerFactory = Callable[..., Actor]
"""``factory(config: CrossingConfig, seed: int, **params) -> actor``."""

SCRIPTED_FOLLOWERS: dict[str, ScriptedFollowerFactory] = {
    "zone-seeking": lambda config, seed, **params: ZoneSeekingActor(config, seed=seed, **params),
    "food-seeking": lambda config, seed, **params: FoodSeekingActor(config, seed=seed, **params),
}
"""Scripted follower actors a candidate set can name (add one with :func:`register_scripted_follower`)."""


def register_scripted_follower(name: str, factory: ScriptedFollowerFactory, override: bool = False) -> None:
    """Make ``factory(config, seed, **params) -> actor`` available to candidate sets under ``name``."""
    if name in SCRIPTED_FOLLOWERS and not override:
        raise ValueError(f"scripted follower {name!r} exists; pass override=True to replace it")
    SCRIPTED_FOLLOWERS[name] = factory


# ---------------------------------------------------------------------- candidate sets


class _Candidate(RoleRef):
    """A candidate always has a name (default: its id)."""

    name: str = Field(..., min_length=1, description="its name among the candidates (default: the id)")

    @model_validator(mode="before")
    @classmethod
    def _named(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and data.get("name") is None and "id" in data:
            return {**data, "name": data["id"]}
        return data


class LeaderCandidate(_Candidate):
    """A leader policy the strategist may pick: a registry ``"leader"`` id (e.g. none, goal-straight, feedback,
    paper-T8), a name and its parameters."""

    @field_validator("id")
    @classmethod
    def _registered(cls, leader_id: str) -> str:
        known = registry.ids("leader")
        if leader_id not in known:
            raise ValueError(f"unknown leader id {leader_id!r}; registered leader ids: {', '.join(known)}")
        return leader_id


class FollowerCandidate(_Candidate):
    """A follower policy the strategist may pick: a scripted follower (zone-seeking, food-seeking) or a
    registry ``"follower"`` role, a name and its parameters."""

    @field_validator("id")
    @classmethod
    def _known(cls, follower_id: str) -> str:
        if follower_id not in SCRIPTED_FOLLOWERS and follower_id not in registry.ids("follower"):
            known = sorted(SCRIPTED_FOLLOWERS) + registry.ids("follower")
            raise ValueError(f"unknown follower id {follower_id!r}; known: {', '.join(known)}")
        return follower_id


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
                        f"pair ({leader}, {follower}): unknown follower {follower!r}; "
                        f"known: {sorted(followers)}"
                    )
            if len(set(self.pairs)) != len(self.pairs):
                raise ValueError("pairs must not repeat")
        return self

    def pair_list(self) -> list[PolicyChoice]:
        """Every candidate pair, in order."""
        if self.pairs is not None:
            return [PolicyChoice(leader, follower) for leader, follower in self.pairs]
        return [
            PolicyChoice(leader.name, follower.name) for leader in self.leaders for follower in self.followers
        ]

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
    params = {
        k: v for k, v in dict(feedback_params or {}).items() if k != "goal"
    }  # the goal is the problem's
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


def make_candidate_follower(candidate: FollowerCandidate, config: CrossingConfig, seed: int) -> Actor:
    """The actor of ``candidate`` for the game ``config``, seeded with ``seed``."""
    if candidate.id in SCRIPTED_FOLLOWERS:
        return SCRIPTED_FOLLOWERS[candidate.id](config, seed, **candidate.params)
    role = make_role("follower", candidate.id, candidate.params)
    return role.actor(seed=seed)  # type: ignore[attr-defined]
