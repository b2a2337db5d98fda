"""A cross-functional follower team: some agents act with one trained team's networks, the rest with another's.

:class:`SplitFollower` (registry id ``"split"``) builds one team of N agents from the networks of trained follower
teams (:class:`~ctma.roles.followers.ReinforceFollower` run directories): agent i acts with network i of the part
that lists i. Nothing is trained; the parts were. A team split this way can hold agents that stay at home and
eat (a team trained without a zone) beside agents that follow the leader's zone across (a zone-following team):
the division of labour one zone for the whole team cannot express (docs/moonshot.md).

Example (a pipeline strategist's ``train:`` section builds such candidates from its trained followers)::

    split_followers:
      - {name: split, parts: {eater: [0, 1], harvester: [2, 3, 4, 5, 6, 7, 8, 9]}}

Deprecated: a split team is a configuration of the composed follower (:mod:`ctma.roles.composed`, id
``"composed"``): one policy per part and one table row per part, no rules (:func:`split_composition` converts a
split config). The id ``"split"`` keeps loading, and builds the composed follower of that configuration; its team
directories keep their layout (``team.json``'s ``parts``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from ctma.config import ConfigError, StrictModel
from ctma.learn.networks import BatchedTeamPolicy
from ctma.roles.assembled import TrainedRun, trained_policy, with_members
from ctma.roles.base import TEAM_NETWORKS_FILE, ActorFactory, TeamExport, TeamExporter, register_role
from ctma.roles.composed import ComposedFollower, ComposedFollowerConfig, combine_members, composed_actors


class SplitPart(TrainedRun):
    """One trained team's share of a split team: its run directory and the agents that act with its networks."""

    agents: list[int] = Field(..., min_length=1, description="the agents (indices) acting with its networks")

    @field_validator("agents")
    @classmethod
    def _distinct(cls, agents: list[int]) -> list[int]:
        if any(a < 0 for a in agents) or len(set(agents)) != len(agents):
            raise ValueError(f"agents must be distinct indices >= 0, got {agents}")
        return agents


def check_agents_cover(parts: list[list[int]], num_agents: int) -> None:
    """Raise ValueError unless the parts' agents are 0..num_agents-1, each in exactly one part."""
    agents = sorted(a for agents in parts for a in agents)
    if agents != list(range(num_agents)):
        raise ValueError(
            f"the parts' agents must be 0..N-1, each in exactly one part (N = {num_agents}); got {agents}"
        )


class SplitFollowerConfig(StrictModel):
    """The parts of a split team and the temperature every agent samples at."""

    parts: list[SplitPart] = Field(..., min_length=1, description="the trained teams and their agents")
    temperature: float = Field(
        1.0, gt=0, description="sampling temperature of every agent (annealed teams end at 1, the paper's)"
    )

    @model_validator(mode="after")
    def _agents_cover_the_team(self) -> SplitFollowerConfig:
        check_agents_cover([part.agents for part in self.parts], self.num_agents)
        return self

    @property
    def num_agents(self) -> int:
        """N, the team's size."""
        return sum(len(part.agents) for part in self.parts)

    def part_of_agent(self) -> list[int]:
        """For each agent, the index of the part it acts with."""
        owner = [0] * self.num_agents
        for index, part in enumerate(self.parts):
            for agent in part.agents:
                owner[agent] = index
        return owner


def split_policy(parts: list[SplitPart], device: Any = "cpu") -> BatchedTeamPolicy:
    """One policy whose member i is network i of the part that lists agent i, each part read from its run.

    Raises:
        ConfigError: As :func:`combine_parts`.
    """
    return combine_parts(parts, [trained_policy(part) for part in parts]).to(device)


def combine_parts(parts: list[SplitPart], policies: list[BatchedTeamPolicy]) -> BatchedTeamPolicy:
    """The split team's policy from each part's trained team (``policies[k]`` is part k's): member i is network
    i of the part that lists agent i (exact copies of the weights).

    Raises:
        ConfigError: If a part's team is not of the split team's size, or the parts' networks differ in shape or
            normalisation.
    """
    config = SplitFollowerConfig(parts=parts)
    for part, policy in zip(parts, policies, strict=True):
        if policy.num_members != config.num_agents:
            raise ConfigError(
                f"split part {part.run_dir!r} is a team of {policy.num_members} agents; the split team has "
                f"{config.num_agents} (its parts' agents)"
            )
    settings = {(p.norm_kind, p.stable_norm, p.view_width, p.view_depth, p.in_layers) for p in policies}
    if len(settings) != 1:
        raise ConfigError(f"split parts must share one network shape and normalisation, got {sorted(settings)}")
    owner = config.part_of_agent()
    return combine_members([policies[owner[agent]] for agent in range(config.num_agents)])


def split_composition(config: SplitFollowerConfig) -> ComposedFollowerConfig:
    """The composed follower a split team is: part k's run as the policy ``part{k}`` (its checkpoint and chosen
    members), one table row per part (its agents acting with it), no rules."""
    parts = list(config.parts)
    return ComposedFollowerConfig(
        policies={f"part{k}": part.model_dump(exclude={"agents"}) for k, part in enumerate(parts)},
        table=[{"agents": part.agents, "use": f"part{k}"} for k, part in enumerate(parts)],
        num_agents=config.num_agents,
        temperature=config.temperature,
    )


@register_role(
    "follower", "split", description="deprecated: a composed follower of several trained teams' networks, by agent"
)
class SplitFollower(ComposedFollower):
    """A follower team assembled from trained teams' networks (see the module doc); it does not train.

    Deprecated: the composed follower of :func:`split_composition` (its actor is that follower's).
    """

    Config = SplitFollowerConfig  # type: ignore[assignment]
    config: SplitFollowerConfig

    train_instead = "its parts (reinforce followers) and name them in the strategist's split_followers"

    def composition(self) -> ComposedFollowerConfig:
        """The composed follower this split team is (:func:`split_composition`)."""
        return split_composition(self.config)

    def policy(self) -> BatchedTeamPolicy:
        """The combined networks (member i = agent i)."""
        return split_policy(list(self.config.parts), self.device)

    def check_networks(self, networks: Mapping[str, BatchedTeamPolicy]) -> None:
        """Refuse a part whose team is not of the split team's size (naming the part's run)."""
        for k, part in enumerate(self.config.parts):
            if networks[f"part{k}"].num_members != self.config.num_agents:
                raise ConfigError(
                    f"split part {part.run_dir!r} is a team of {networks[f'part{k}'].num_members} agents; the split "
                    f"team has {self.config.num_agents} (its parts' agents)"
                )

    # ------------------------------------------------------------------ a team directory (docs/teams.md)

    def export_team_part(self, exporter: TeamExporter) -> TeamExport:
        """The combined networks (each part's chosen members, clones included, as its agents act with them);
        ``team.json``'s ``parts`` hold each part's agents, culture, zone schedules and provenance, its top level
        the first part's.

        Raises:
            ConfigError: As :func:`combine_parts`, or for a part's run or checkpoint that does not exist.
        """
        parts = list(self.config.parts)
        teams = [exporter.trained(part.run_dir, part.checkpoint) for part in parts]
        policy = combine_parts(parts, [chosen_members(t.policy, p) for p, t in zip(parts, teams, strict=True)])
        shares = "; ".join(f"agents {p.agents}: {t.spec.description}{_part_members_text(p)}"
                           for p, t in zip(parts, teams, strict=True))
        records = [
            {"agents": part.agents, "culture": t.spec.culture.model_dump(),
             "zones": [z.model_dump() for z in t.spec.zones], "provenance": t.spec.provenance.model_dump()}
            for part, t in zip(parts, teams, strict=True)
        ]
        spec = {
            **teams[0].spec.model_dump(),
            "name": "split",
            "description": f"a split team ({shares})",
            "num_agents": self.config.num_agents,
            "temperature": self.config.temperature,
            "parts": records,
        }
        return TeamExport(spec=spec, networks={TEAM_NETWORKS_FILE: policy})

    @classmethod
    def restore_team_part(cls, spec: Any, networks: Mapping[str, Any]) -> ActorFactory:
        """A sampling actor of the combined networks (member i = agent i) at the team's temperature: the composed
        follower of one policy, the team's networks, for every agent."""
        composition = ComposedFollowerConfig(
            policies={"team": {"file": spec.networks.file}},
            table=[{"agents": "all", "use": "team"}],
            temperature=float(spec.temperature),
        )
        return composed_actors(composition, networks)


def chosen_members(policy: BatchedTeamPolicy, run: TrainedRun) -> BatchedTeamPolicy:
    """``policy`` with the members ``run`` chooses, if any (the networks its agents act with)."""
    return policy if run.members is None else with_members(policy, run.members, what=run.run_dir)


def _part_members_text(part: SplitPart) -> str:
    """Which members a split part's agents act as ("" when each acts as itself)."""
    if part.members is None:
        return ""
    chosen = sorted(set(part.members))
    plural = "s" if len(chosen) > 1 else ""
    return f", acting as member{plural} {', '.join(map(str, chosen))} of {Path(part.run_dir).name}"


__all__ = [
    "SplitFollower",
    "SplitFollowerConfig",
    "SplitPart",
    "check_agents_cover",
    "chosen_members",
    "combine_parts",
    "split_composition",
    "split_policy",
]
