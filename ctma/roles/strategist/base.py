"""The bases of the candidate-choosing strategists: :class:`StrategistConfig` and :class:`CandidateStrategist`
(perceiving a world model with :func:`~ctma.roles.strategist.perception.perceive`, the candidate pairs and
their teams), shared by ``"fixed"``, ``"simulate"`` and the games' strategists (the Crossing's
``"master-policy"`` and ``"rehearsal"``). Nothing here names a game.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from ctma.config import StrictModel
from ctma.roles.base import Actor, PolicyChoice, Strategist, make_role
from ctma.roles.leaders.base import LeaderBase
from ctma.roles.strategist.candidates import CandidateSetConfig, candidate_team, default_candidates
from ctma.roles.strategist.perception import PerceivedProblem, PerceptionSource, perceive
from ctma.roles.trainable import is_trainable
from ctma.roles.world import DEFAULT_WINDOW, Problem
from ctma.sims.protocol import GameConfig


class StrategistConfig(StrictModel):
    """A strategist: how it perceives, its candidate pairs and (once trained) its master policy."""

    window: tuple[int, int] = Field(DEFAULT_WINDOW, description="favourability window (w, h)")
    near_spawn: int = Field(12, ge=0, description="cells around the spawn's zone that count as near it")
    candidates: CandidateSetConfig = Field(default_factory=default_candidates)
    policy: dict[str, Any] | None = Field(None, description="a trained MasterPolicy's to_dict()")
    fixed_pair: tuple[str, str] | None = Field(None, description="fixed strategist: the (leader, follower) names")


class CandidateStrategist(Strategist):
    """Shared perception and team building of the strategists that choose among candidate pairs."""

    Config = StrategistConfig
    config: StrategistConfig

    def perceive(self, world_model: PerceptionSource) -> PerceivedProblem:
        """The problem perceived from a world model (or a game config, a map, a game's registered source such as
        a Crossing variant): see :func:`perceive`."""
        return perceive(world_model, self.config.window, self.config.near_spawn)

    def perception(self) -> dict[str, Any]:
        """The favourability perception's settings: every strategist here perceives alike with the same ones."""
        return {"perceive": "favourability", "window": list(self.config.window), "near_spawn": self.config.near_spawn}

    def chooses_configured_candidates(self) -> bool:
        """Whether it chooses among its configured candidates in a pipeline too; one that learns is handed the
        pipeline's (checked as the pipeline's roles) instead."""
        return not is_trainable(type(self))

    def requirements(self) -> dict[str, str]:
        """Its own needs and, where it chooses among its configured candidates
        (:meth:`chooses_configured_candidates`), those of the candidates."""
        needs = super().requirements()
        if not self.chooses_configured_candidates():
            return needs
        candidates = self.config.candidates
        for kind, items in (("leader", candidates.leaders), ("follower", candidates.followers)):
            for candidate in items:
                role = make_role(kind, candidate.id, candidate.params)
                for capability in role.requirements():
                    needs.setdefault(capability, f"its candidate {kind} {candidate.name!r}")
        return needs

    def pairs(self) -> list[PolicyChoice]:
        """The candidate pairs."""
        return self.config.candidates.pair_list()

    def team(
        self,
        choice: PolicyChoice,
        problem: Problem,
        env_config: GameConfig,
        num_envs: int = 1,
        seed: int = 0,
    ) -> tuple[LeaderBase, Actor]:
        """A pair's leader (reset toward the problem's goal for ``num_envs`` episodes) and follower actor.

        Raises:
            KeyError: If ``choice`` names no candidate.
            ConfigError: If the goal is off the game's map.
        """
        candidates = self.config.candidates
        return candidate_team(
            candidates.leader(choice.leader_id),
            candidates.follower(choice.follower_id),
            problem,
            env_config,
            num_envs,
            seed,
        )


__all__ = ["CandidateStrategist", "StrategistConfig"]
