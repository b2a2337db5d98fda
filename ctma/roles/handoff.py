"""A follower team in two phases: every agent follows the zone with one trained team's network until it has
eaten inside the zone, then eats with another's.

:class:`HandoffFollower` (registry id ``"handoff"``) joins two trained follower teams
(:class:`~ctma.roles.followers.ReinforceFollower` run directories) of the same size in time rather than by agent
(:class:`~ctma.roles.split.SplitFollower` splits by agent): agent i acts with network i of the ``first`` team
until the first step at which it eats an apple while standing in its team's target zone, and with network i of
the ``then`` team from the next step on. A team trained to follow the zone (``first``) carries each agent to the
rich pile the leader parked the zone on; a team trained to eat without a zone (``then``) harvests there.
Nothing is trained; the two teams were. By default the ``then`` networks see no zone (the target-zone layer of
their observations is cleared): they trained without one, and the zone the leader keeps on the pile is not what
they learned to read.

The switch uses only what the agent itself perceives: whether it stands in the zone and whether it ate; the
actor reads both from each step's events (the Crossing's ``in_target_zone`` and the protocol's ``ate``)
(:meth:`HandoffActor.after_step`, called by :func:`ctma.eval.episodes.play_episodes`).

Example (a pipeline strategist's ``train:`` section builds such candidates from its trained followers)::

    handoff_followers:
      - {name: handoff, first: harvester, then: eater}

Deprecated: a handoff, late-call or keepers' team is a configuration of the composed follower
(:mod:`ctma.roles.composed`, id ``"composed"``): the policies ``first``, ``then`` (and ``after``), the rules
``ate-in-zone``, ``step-before`` and ``ate-outside-zone-lately`` and the view ``hide-zone``, which the game
registers (the Crossing's: :mod:`ctma.games.crossing.rules`); :func:`handoff_composition` converts a handoff
config. The id ``"handoff"`` keeps loading, and builds the composed follower of that configuration; its team
directories keep their layout (``team.json``'s ``handoff``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, model_validator

from ctma.config import ConfigError, StrictModel
from ctma.learn.networks import BatchedTeamPolicy
from ctma.roles.assembled import TrainedRun, trained_policy
from ctma.roles.base import TEAM_NETWORKS_FILE, Actor, ActorFactory, TeamExport, TeamExporter, register_role
from ctma.roles.capabilities import CROSSING_OBSERVATIONS
from ctma.roles.composed import ComposedActor, ComposedFollower, ComposedFollowerConfig, RuleRef

THEN_NETWORKS_FILE = "then.safetensors"
"""A handoff team directory's second networks (``team.json``'s ``handoff.networks``)."""
AFTER_NETWORKS_FILE = "after.safetensors"
"""A handoff team directory's networks after the handoff (``handoff.after_networks``), when it has its own."""
HIDE_ZONE_VIEW = "hide-zone"
"""The view (registered by the game: the Crossing's clears its target-zone layer) of networks that see no zone."""


class HandoffStage(TrainedRun):
    """One phase of a handoff team: the trained team whose networks the agents act with."""


class HandoffFollowerConfig(StrictModel):
    """The two phases of a handoff team and the temperature every agent samples at."""

    first: HandoffStage = Field(..., description="the team each agent acts with until it has eaten in the zone")
    then: HandoffStage = Field(..., description="the team each agent acts with afterwards")
    after_handoff: HandoffStage | None = Field(
        None,
        description="the team each agent acts with once it has eaten in the zone (e.g. `then` with members: a "
        "team of its best harvester's clones); default: `then`, each agent its own network",
    )
    then_sees_zone: bool = Field(
        False, description="whether the `then` networks see the target zone (default: cleared from their views)"
    )
    follow_from: int = Field(
        0,
        ge=0,
        description="the step from which the agents that have not eaten in the zone follow it; before it every "
        "agent acts with its `then` network (0: all follow from the start)",
    )
    keepers_until: int | None = Field(
        None,
        ge=0,
        description="with follow_from: an agent that ate outside the zone in the last keeper_window steps (it "
        "keeps a pile at home) goes on eating with its `then` network until this step, when it follows too "
        "(none: keepers follow at follow_from with the others)",
    )
    keeper_window: int = Field(
        32, ge=1, description="steps since an agent last ate outside the zone within which it counts as a keeper"
    )
    follow_when: RuleRef | None = Field(
        None,
        description="a registered follower rule: an agent not yet handed off follows (acts with `first`) only "
        "while it holds, and acts with `then` otherwise (e.g. the Crossing's sees-zone: the leader calls an "
        "agent by bringing the zone into its view); none: it follows at every step",
    )
    temperature: float = Field(
        1.0, gt=0, description="sampling temperature of every agent (annealed teams end at 1, the paper's)"
    )

    @model_validator(mode="after")
    def _keepers_after_the_call(self) -> HandoffFollowerConfig:
        if self.keepers_until is not None and self.keepers_until < self.follow_from:
            raise ValueError(
                f"keepers_until ({self.keepers_until}) must not come before follow_from ({self.follow_from})"
            )
        return self


def handoff_table(
    *,
    follow_from: int = 0,
    keepers_until: int | None = None,
    keeper_window: int = 32,
    after: bool = False,
    follow_when: RuleRef | str | Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The composed follower's table of a handoff team (policies ``first``, ``then`` and, with ``after``,
    ``after``): every agent acts with ``first``; once it has eaten in the zone (rule ``ate-in-zone``) with
    ``after`` (else ``then``); before ``follow_from`` (rule ``step-before``) and, until ``keepers_until``, while it
    ate outside the zone within ``keeper_window`` steps (rules ``step-before`` and ``ate-outside-zone-lately``)
    with ``then``; while ``follow_when`` does not hold (rule ``not``), with ``then``; the first case that holds
    wins."""
    switch: list[dict[str, Any]] = [{"when": "ate-in-zone", "use": "after" if after else "then"}]
    if follow_when is not None:
        rule = RuleRef.model_validate(follow_when).model_dump(mode="json")
        switch.append({"when": {"id": "not", "params": {"rule": rule}}, "use": "then"})
    if follow_from:
        switch.append({"when": {"id": "step-before", "params": {"step": follow_from}}, "use": "then"})
    if keepers_until is not None:
        keeper = {"id": "ate-outside-zone-lately", "params": {"window": keeper_window}}
        until = {"id": "step-before", "params": {"step": keepers_until}}
        switch.append({"when": {"id": "all", "params": {"rules": [until, keeper]}}, "use": "then"})
    return [{"agents": "all", "use": "first", "switch": switch}]


def handoff_composition(config: HandoffFollowerConfig) -> ComposedFollowerConfig:
    """The composed follower a handoff (late-call, keepers') team is: its stages as the policies ``first``,
    ``then`` and ``after`` (the last two seeing no zone unless ``then_sees_zone``: the Crossing's view
    ``hide-zone``), switched by :func:`handoff_table`."""
    view = None if config.then_sees_zone else {"id": HIDE_ZONE_VIEW}
    stages = {"first": (config.first, None), "then": (config.then, view), "after": (config.after_handoff, view)}
    return ComposedFollowerConfig(
        policies={name: {**run.model_dump(), "view": seen} for name, (run, seen) in stages.items() if run is not None},
        table=handoff_table(
            follow_from=config.follow_from,
            keepers_until=config.keepers_until,
            keeper_window=config.keeper_window,
            after=config.after_handoff is not None,
            follow_when=config.follow_when,
        ),
        temperature=config.temperature,
    )


class HandoffActor(ComposedActor):
    """Samples each agent's action from its ``first`` network until it has eaten inside the target zone, then
    from its ``then`` network: ``actor(packed_obs (E, N, W, D)) -> actions (E, N)``.

    Deprecated: the :class:`~ctma.roles.composed.ComposedActor` of :func:`handoff_table` over the three teams
    (kept for its arguments and attributes). Call :meth:`after_step` with every step's events
    (:func:`~ctma.eval.episodes.play_episodes` does) and :meth:`reset` between batches of episodes. One numpy
    stream samples every agent, one uniform per agent and step, by inverse CDF, as
    :class:`~ctma.learn.rollout.PolicyActor` does.

    Args:
        first: The networks before the handoff (N members).
        then: The networks after it (N members, the same shape of observations).
        temperature: Softmax temperature of both.
        seed: Seed of the sampling stream (``ctma.seeding.numpy_rng(seed, "actor")``), or a Generator.
        then_sees_zone: Whether the ``then`` networks see the target-zone layer (else the game's ``hide-zone``
            view clears it).
        follow_from: The step (0-based, counted by :meth:`after_step` since :meth:`reset`) from which the
            agents that have not yet eaten in the zone act with ``first``; before it every agent acts with
            ``then``, and eating in the zone counts all along.
        keepers_until: From ``follow_from`` until this step, an agent that ate outside the zone within the
            last ``keeper_window`` steps (a keeper of a pile at home) still acts with ``then``; ``None``: no
            agent is kept.
        keeper_window: Steps since an agent's last apple outside the zone within which it is a keeper.
        after: The networks an agent acts with once it has eaten in the zone (``None``: ``then``'s); agents
            not yet handed off (before ``follow_from``, keepers) act with ``then``.

    Raises:
        ConfigError: If the two teams differ in size or in their views.
    """

    def __init__(
        self,
        first: BatchedTeamPolicy,
        then: BatchedTeamPolicy,
        temperature: float = 1.0,
        seed: int | np.random.Generator = 0,
        *,
        then_sees_zone: bool = False,
        follow_from: int = 0,
        keepers_until: int | None = None,
        keeper_window: int = 32,
        after: BatchedTeamPolicy | None = None,
    ) -> None:
        for name, team in (("then", then), ("after", after)):
            if team is None:
                continue
            if first.num_members != team.num_members:
                raise ConfigError(f"handoff teams must be of one size: first has {first.num_members} agents, "
                                  f"{name} {team.num_members}")
            if (first.view_width, first.view_depth) != (team.view_width, team.view_depth):
                raise ConfigError(
                    f"handoff teams must see one view: first {first.view_width}x{first.view_depth}, "
                    f"{name} {team.view_width}x{team.view_depth}"
                )
        if not temperature > 0:
            raise ValueError(f"temperature must be > 0, got {temperature!r}")
        if follow_from < 0:
            raise ValueError(f"follow_from must be >= 0, got {follow_from!r}")
        if keepers_until is not None and keepers_until < follow_from:
            raise ValueError(f"keepers_until must be >= follow_from ({follow_from}), got {keepers_until!r}")
        if keeper_window < 1:
            raise ValueError(f"keeper_window must be >= 1, got {keeper_window!r}")
        self.first, self.then, self.after = first, then, after
        self.then_sees_zone = bool(then_sees_zone)
        self.follow_from = int(follow_from)
        self.keepers_until = None if keepers_until is None else int(keepers_until)
        self.keeper_window = int(keeper_window)
        view = None if self.then_sees_zone else {"id": HIDE_ZONE_VIEW}
        teams = {"first": (first, None), "then": (then, view), "after": (after, view)}
        composition = ComposedFollowerConfig(
            policies={name: {"file": name, "view": seen} for name, (team, seen) in teams.items() if team is not None},
            table=handoff_table(follow_from=self.follow_from, keepers_until=self.keepers_until,
                                keeper_window=self.keeper_window, after=after is not None),
            temperature=float(temperature),
        )
        super().__init__(composition, {name: team for name, (team, _) in teams.items() if team is not None}, seed)

    @property
    def handed_off(self) -> np.ndarray | None:
        """Bool ``(E, N)``: the agents that have eaten inside the zone (``None`` before the first step's
        observations since :meth:`reset`)."""
        return None if self._shape is None else self.rules[0].seen  # type: ignore[attr-defined]


@register_role(
    "follower", "handoff", description="deprecated: a composed follower that follows the zone with one team, then eats"
)
class HandoffFollower(ComposedFollower):
    """A follower team joined in time from two trained teams (see the module doc); it does not train.

    Deprecated: the composed follower of :func:`handoff_composition` (its actor a :class:`HandoffActor`, which is
    that follower's actor); what it needs of a game is what its rules and views need (the Crossing's zone).
    """

    Config = HandoffFollowerConfig  # type: ignore[assignment]
    config: HandoffFollowerConfig

    # Its switch (the Crossing's rule ate-in-zone) and, by default, its view (hide-zone) read the Crossing's
    # perception; requirements() names them from its composition.
    requires: ClassVar[frozenset[str]] = frozenset({CROSSING_OBSERVATIONS})

    def composition(self) -> ComposedFollowerConfig:
        """The composed follower this handoff team is (:func:`handoff_composition`)."""
        return handoff_composition(self.config)

    train_instead = "its two teams (reinforce followers) and name them in the strategist's handoff_followers"

    def policies(self) -> tuple[BatchedTeamPolicy, BatchedTeamPolicy]:
        """The ``first`` and ``then`` teams' networks."""
        return trained_policy(self.config.first, self.device), trained_policy(self.config.then, self.device)

    def after_policy(self) -> BatchedTeamPolicy | None:
        """The ``after_handoff`` team's networks (``None``: the agents go on with ``then``'s)."""
        after = self.config.after_handoff
        return None if after is None else trained_policy(after, self.device)

    def actor(self, *, seed: int = 0, **options: Any) -> Actor:
        """A sampling :class:`HandoffActor` of the two teams (one stream for the whole team, seeded ``seed``)."""
        if options:
            raise ConfigError(f"unknown follower actor options: {sorted(options)}")
        first, then = self.policies()
        return HandoffActor(
            first,
            then,
            self.config.temperature,
            seed,
            then_sees_zone=self.config.then_sees_zone,
            follow_from=self.config.follow_from,
            keepers_until=self.config.keepers_until,
            keeper_window=self.config.keeper_window,
            after=self.after_policy(),
        )

    # ------------------------------------------------------------------ a team directory (docs/teams.md)

    def export_team_part(self, exporter: TeamExporter) -> TeamExport:
        """The ``first`` team's networks at the top level (its culture, zones and provenance too), the ``then``
        team's in :data:`THEN_NETWORKS_FILE` and ``team.json``'s ``handoff`` (with the switch's settings), the
        ``after_handoff`` team's in :data:`AFTER_NETWORKS_FILE`; each stage's chosen members (clones included)
        as the agents act with them.

        Raises:
            ConfigError: If the teams differ in size, or a stage's run or checkpoint does not exist.
        """
        from ctma.roles.split import chosen_members

        config = self.config
        first = exporter.trained(config.first.run_dir, config.first.checkpoint)
        then = exporter.trained(config.then.run_dir, config.then.checkpoint)
        if then.policy.num_members != first.policy.num_members:
            raise ConfigError(
                f"handoff teams must be of one size: first has {first.policy.num_members} agents, "
                f"then {then.policy.num_members}"
            )
        first_policy, then_policy = chosen_members(first.policy, config.first), chosen_members(then.policy, config.then)
        networks = {TEAM_NETWORKS_FILE: first_policy, THEN_NETWORKS_FILE: then_policy}
        after_entry = None
        if config.after_handoff is not None:
            after = exporter.trained(config.after_handoff.run_dir, config.after_handoff.checkpoint)
            networks[AFTER_NETWORKS_FILE] = chosen_members(after.policy, config.after_handoff)
            after_entry = exporter.networks_entry(networks[AFTER_NETWORKS_FILE], AFTER_NETWORKS_FILE).model_dump()
        handoff = {
            "networks": exporter.networks_entry(then_policy, THEN_NETWORKS_FILE).model_dump(),
            "after_networks": after_entry,
            "then_sees_zone": config.then_sees_zone,
            "follow_from": config.follow_from,
            "keepers_until": config.keepers_until,
            "keeper_window": config.keeper_window,
            "culture": then.spec.culture.model_dump(),
            "zones": [zone.model_dump() for zone in then.spec.zones],
            "provenance": then.spec.provenance.model_dump(),
        }
        description = (
            f"a late-call team ({then.spec.description} until step {config.follow_from}, then for the agents "
            f"not yet in the zone {first.spec.description} until they eat in it)"
            if config.follow_from
            else f"a handoff team ({first.spec.description}, then {then.spec.description})"
        ) + _members_text(config)
        spec = {**first.spec.model_dump(), "name": "handoff", "description": description,
                "temperature": config.temperature, "handoff": handoff}
        return TeamExport(spec=spec, networks=networks)

    @classmethod
    def restore_team_part(cls, spec: Any, networks: Mapping[str, Any]) -> ActorFactory:
        """:class:`HandoffActor` samplers of the team's two (or three) networks, switched as ``team.json``'s
        ``handoff`` records."""
        handoff = spec.handoff
        if handoff is None:
            raise ConfigError(f"team {spec.name}: a handoff follower's team.json needs its handoff section")
        first, then = networks[spec.networks.file], networks[handoff.networks.file]
        after = None if handoff.after_networks is None else networks[handoff.after_networks.file]

        def factory(seed: int) -> Actor:
            return HandoffActor(
                first, then, float(spec.temperature), seed, then_sees_zone=handoff.then_sees_zone,
                follow_from=handoff.follow_from, keepers_until=handoff.keepers_until,
                keeper_window=handoff.keeper_window, after=after,
            )

        return factory


def _members_text(config: HandoffFollowerConfig) -> str:
    """What a handoff team's chosen members are, for its description ("" when every agent acts as itself)."""
    parts = []
    for what, run in (("follows", config.first), ("eats at home", config.then),
                      ("eats once handed off", config.after_handoff)):
        if run is not None and run.members is not None:
            chosen = sorted(set(run.members))
            parts.append(f"{what} as member{'s' if len(chosen) > 1 else ''} {', '.join(map(str, chosen))} of "
                         f"{Path(run.run_dir).name}")
    return f"; every agent {'; '.join(parts)}" if parts else ""


__all__ = [
    "AFTER_NETWORKS_FILE",
    "HIDE_ZONE_VIEW",
    "THEN_NETWORKS_FILE",
    "HandoffActor",
    "HandoffFollower",
    "HandoffFollowerConfig",
    "HandoffStage",
    "handoff_composition",
    "handoff_table",
]
