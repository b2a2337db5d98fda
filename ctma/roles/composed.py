"""A composed follower: one table of per-agent policies, each agent switched between its policies by rules.

:class:`ComposedFollower` (registry id ``"composed"``) builds a follower team from trained teams' networks (its
*policies*, each a :class:`~ctma.roles.assembled.TrainedRun` and an optional *view* of the observations) and a
*table*: each row names some agents, the policy they act with by default and an ordered *switch* of cases
``{when: RULE, use: POLICY}``. Before every step, each agent acts with the policy of the first case whose rule
holds for it, else with its row's default. Nothing is trained; the policies were.

A *rule* is a predicate over what one agent perceives (its observation, its events) and the step, with state of
its own over the episode ("has eaten", "ate in the last 32 steps"). Rules are registered in :mod:`ctma.registry`
under the kind :data:`RULE_KIND` (``"follower-rule"``), by the core (the game-free ones below), by a game (the
Crossing's zone rules, :mod:`ctma.games.crossing.rules`) or by a plugin (:func:`register_rule`). A *view*
(kind :data:`VIEW_KIND`) transforms the observations one policy sees, e.g. hides a layer it never trained with.

Game-free rules: ``always``; ``step-from`` / ``step-before`` (``step``: the step counted from the episode's
start); ``has-eaten`` (the agent has collected food this episode, the protocol's ``ate`` event); ``ate-lately``
(``window``: food within the last steps); and the combinators ``all`` / ``any`` (``rules``) and ``not``
(``rule``). Game-free view: ``hide-layers`` (``layers``: observation layers cleared, bit k = layer k of a packed
observation as the sim protocol has it).

Today's split, handoff, late-call, keepers' and clone teams are configurations of this follower
(:mod:`ctma.roles.split` and :mod:`ctma.roles.handoff` convert their configs: :func:`~ctma.roles.split.
split_composition`, :func:`~ctma.roles.handoff.handoff_composition`). A keepers' late call, in YAML::

    follower:
      id: composed
      params:
        num_agents: 10
        policies:
          harvester: {run_dir: runs/harvester}
          eater: {run_dir: runs/eater, view: hide-zone}
        table:
          - agents: all
            use: harvester
            switch:
              - {when: ate-in-zone, use: eater}
              - {when: {id: step-before, params: {step: 150}}, use: eater}
              - when: {id: all, params: {rules: [{id: step-before, params: {step: 400}},
                                                 {id: ate-outside-zone-lately, params: {window: 32}}]}}
                use: eater

A composed team exports itself into a team directory (``team.json``'s ``follower`` record holds the table and
each policy's tensor file) and is restored from one (:meth:`ComposedFollower.restore_team_part`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Literal, Protocol, TypeVar

import numpy as np
import torch
from pydantic import Field, ValidationError, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, SafeName, StrictModel, coerce
from ctma.learn.networks import BatchedTeamPolicy
from ctma.learn.rollout import action_probs, inverse_cdf_sample
from ctma.roles.assembled import AssembledFollower, TrainedRun, trained_policy, with_members
from ctma.roles.base import TEAM_NETWORKS_FILE, Actor, ActorFactory, TeamExport, TeamExporter, register_role

RULE_KIND = "follower-rule"
"""The registry namespace of the composed follower's rules."""
VIEW_KIND = "follower-view"
"""The registry namespace of the composed follower's views (observation transforms of one policy)."""
COMPOSITION_KEY = "composition"
"""Where a composed team's ``team.json`` follower record keeps its config (``follower.params``)."""


# ---------------------------------------------------------------------- rules and views

Held = np.ndarray | np.bool_ | bool
"""What a rule's :meth:`~FollowerRule.holds` gives: bool ``(E, N)``, or anything that broadcasts to it."""


class FollowerRule(Protocol):
    """What the composed follower asks of a rule: a predicate per agent, with state over the episode.

    Attributes:
        requires: The capabilities a game must offer for the rule (:mod:`ctma.roles.capabilities`).
    """

    requires: frozenset[str]

    def reset(self, num_envs: int, num_agents: int) -> None:
        """Start ``num_envs`` new episodes of ``num_agents`` agents (forget every earlier step)."""

    def holds(self, step: int, observations: np.ndarray) -> Held:
        """Bool ``(E, N)`` (or anything that broadcasts to it): whether the rule holds for each agent before
        step ``step`` (0-based from the episode's start), seeing ``observations`` ``(E, N, ...)``."""

    def after_step(self, step: int, events: Any) -> None:
        """What each agent perceived of step ``step``: its events (``(E, N)`` arrays, the game's fields)."""


class FollowerView(Protocol):
    """What the composed follower asks of a view: a transform of the observations one policy sees."""

    requires: frozenset[str]

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The observations ``(E, N, W, D)`` packed or ``(E, N, L, W, D)`` unpacked, as the policy sees them."""


class Rule:
    """A convenient base of a rule (or a view): a pydantic :attr:`Config` of its parameters and no-op hooks.

    Subclass it, give it a nested ``class Config(StrictModel)``, implement :meth:`holds` (a view:
    ``__call__``), and register it with :func:`register_rule` (:func:`register_view`).

    Args:
        **params: The rule's parameters (its ``Config`` fields).

    Raises:
        ConfigError: For an unknown or invalid parameter, naming it and the allowed ones.
    """

    id: ClassVar[str] = ""
    Config: ClassVar[type[StrictModel]] = StrictModel
    requires: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, **params: Any) -> None:
        self.config: Any = coerce(type(self).Config, params, what=f"rule {type(self).id or type(self).__name__!r}")

    def reset(self, num_envs: int, num_agents: int) -> None:  # noqa: B027 (optional hook: a stateless rule)
        """Start new episodes (a rule without state has nothing to forget)."""

    def holds(self, step: int, observations: np.ndarray) -> Held:
        """Whether the rule holds for each agent before ``step`` (see :class:`FollowerRule`)."""
        raise NotImplementedError

    def after_step(self, step: int, events: Any) -> None:  # noqa: B027 (optional hook: a rule of the step only)
        """Note what the agents perceived of ``step``."""


T = TypeVar("T", bound=type)


def register_rule(id: str, *, description: str = "", override: bool = False) -> Callable[[T], T]:
    """Class decorator: register a rule under :data:`RULE_KIND` (the class gets ``id``).

    Raises:
        ValueError: If ``id`` is already registered (unless ``override``) or not a safe name.
    """
    return _registrar(RULE_KIND, id, description, override)


def register_view(id: str, *, description: str = "", override: bool = False) -> Callable[[T], T]:
    """Class decorator: register a view under :data:`VIEW_KIND` (the class gets ``id``)."""
    return _registrar(VIEW_KIND, id, description, override)


def _registrar(kind: str, id: str, description: str, override: bool) -> Callable[[T], T]:
    def decorator(cls: T) -> T:
        doc = (cls.__doc__ or "").strip().splitlines()
        registry.register(kind, id, cls, description=description or (doc[0] if doc else ""), override=override)
        cls.id = id  # type: ignore[attr-defined]
        return cls

    return decorator


class RuleRef(StrictModel):
    """A registered rule (or view) and its parameters; a bare string is its id with no parameters."""

    id: str = Field(..., min_length=1, description="the rule's registry id")
    params: dict[str, Any] = Field(default_factory=dict, description="the rule's parameters")

    @model_validator(mode="before")
    @classmethod
    def _bare_id(cls, value: Any) -> Any:
        return {"id": value} if isinstance(value, str) else value


def _make(kind: str, ref: RuleRef | str | Mapping[str, Any]) -> Any:
    """The rule (or view) ``ref`` names, built through the registry.

    Raises:
        ConfigError: For an unknown id (listing the registered ones) or bad parameters, in one line.
    """
    ref = ref if isinstance(ref, RuleRef) else RuleRef.model_validate(ref)
    if ref.id not in registry.ids(kind):
        raise ConfigError(
            f"unknown {kind} {ref.id!r}; registered {kind}s: {', '.join(registry.ids(kind)) or 'none'} "
            "(a game or plugin registers its own: load it with --plugin)"
        )
    try:
        return registry.make(kind, ref.id, **ref.params)
    except (ValidationError, ConfigError, TypeError, ValueError) as error:
        raise ConfigError(f"{kind} {ref.id!r}: {_one_line(error)}") from None


def _one_line(error: Exception) -> str:
    """A nested config error's problems on one line (``field: problem; ...``, without its ``invalid X:`` head)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if len(lines) > 1 and lines[0].startswith("invalid "):
        lines = lines[1:]
    return "; ".join(lines)


def make_rule(ref: RuleRef | str | Mapping[str, Any]) -> FollowerRule:
    """A fresh rule (its own state) from its reference ``{id, params}`` or id."""
    return _make(RULE_KIND, ref)


def make_view(ref: RuleRef | str | Mapping[str, Any]) -> FollowerView:
    """A view from its reference ``{id, params}`` or id."""
    return _make(VIEW_KIND, ref)


def requirements_of(thing: Any) -> frozenset[str]:
    """The capabilities a rule or view needs (its ``requires``, nothing when it declares none)."""
    return frozenset(getattr(thing, "requires", ()) or ())


# ---------------------------------------------------------------------- the game-free rules and views


def _full(num_envs: int, num_agents: int, value: Any, dtype: Any) -> np.ndarray:
    return np.full((num_envs, num_agents), value, dtype=dtype)


@register_rule("always")
class Always(Rule):
    """Holds for every agent at every step."""

    def holds(self, step: int, observations: np.ndarray) -> Held:
        return np.bool_(True)


class StepConfig(StrictModel):
    step: int = Field(..., ge=0, description="the step (0-based from the episode's start)")


@register_rule("step-from")
class StepFrom(Rule):
    """Holds from step ``step`` on (step >= k)."""

    Config = StepConfig

    def holds(self, step: int, observations: np.ndarray) -> Held:
        return np.bool_(step >= self.config.step)


@register_rule("step-before")
class StepBefore(Rule):
    """Holds before step ``step`` (step < k)."""

    Config = StepConfig

    def holds(self, step: int, observations: np.ndarray) -> Held:
        return np.bool_(step < self.config.step)


class LatchedEvent(Rule):
    """Holds for an agent from the step after it first perceived :meth:`event` (to the episode's end)."""

    def reset(self, num_envs: int, num_agents: int) -> None:
        self.seen = _full(num_envs, num_agents, False, bool)

    def event(self, events: Any) -> np.ndarray:
        """Bool ``(E, N)``: the event this rule latches on."""
        raise NotImplementedError

    def holds(self, step: int, observations: np.ndarray) -> Held:
        return self.seen

    def after_step(self, step: int, events: Any) -> None:
        self.seen |= self.event(events)


@register_rule("has-eaten")
class HasEaten(LatchedEvent):
    """Holds for an agent once it has collected food this episode (the protocol's ``ate`` event)."""

    def event(self, events: Any) -> np.ndarray:
        return np.asarray(events.ate, dtype=bool)


class WindowConfig(StrictModel):
    window: int = Field(32, ge=1, description="steps back from the current one")


class RecentEvent(Rule):
    """Holds for an agent within ``window`` steps after it last perceived :meth:`event`."""

    Config = WindowConfig

    def reset(self, num_envs: int, num_agents: int) -> None:
        self.last = _full(num_envs, num_agents, -(self.config.window + 1), np.int64)  # never, within the window

    def event(self, events: Any) -> np.ndarray:
        """Bool ``(E, N)``: the event this rule remembers."""
        raise NotImplementedError

    def holds(self, step: int, observations: np.ndarray) -> Held:
        return (step - self.last) <= self.config.window

    def after_step(self, step: int, events: Any) -> None:
        self.last[self.event(events)] = step


@register_rule("ate-lately")
class AteLately(RecentEvent):
    """Holds for an agent that collected food within the last ``window`` steps."""

    def event(self, events: Any) -> np.ndarray:
        return np.asarray(events.ate, dtype=bool)


class RulesConfig(StrictModel):
    rules: list[RuleRef] = Field(..., min_length=1, description="the rules combined")


class Combined(Rule):
    """A rule over other rules (each built anew, with its own state)."""

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.rules = [make_rule(ref) for ref in self.parts()]
        self.requires = frozenset().union(*(requirements_of(rule) for rule in self.rules))  # type: ignore[misc]

    def parts(self) -> list[RuleRef]:
        return list(self.config.rules)

    def reset(self, num_envs: int, num_agents: int) -> None:
        for rule in self.rules:
            rule.reset(num_envs, num_agents)

    def after_step(self, step: int, events: Any) -> None:
        for rule in self.rules:
            rule.after_step(step, events)


@register_rule("all")
class AllOf(Combined):
    """Holds where every one of ``rules`` holds."""

    Config = RulesConfig

    def holds(self, step: int, observations: np.ndarray) -> Held:
        held = [np.asarray(rule.holds(step, observations), dtype=bool) for rule in self.rules]
        return np.logical_and.reduce(np.broadcast_arrays(*held))


@register_rule("any")
class AnyOf(Combined):
    """Holds where at least one of ``rules`` holds."""

    Config = RulesConfig

    def holds(self, step: int, observations: np.ndarray) -> Held:
        held = [np.asarray(rule.holds(step, observations), dtype=bool) for rule in self.rules]
        return np.logical_or.reduce(np.broadcast_arrays(*held))


class NotConfig(StrictModel):
    rule: RuleRef = Field(..., description="the rule negated")


@register_rule("not")
class Not(Combined):
    """Holds where ``rule`` does not."""

    Config = NotConfig

    def parts(self) -> list[RuleRef]:
        return [self.config.rule]

    def holds(self, step: int, observations: np.ndarray) -> Held:
        return ~np.asarray(self.rules[0].holds(step, observations), dtype=bool)


def clear_layers(observations: np.ndarray, layers: Sequence[int]) -> np.ndarray:
    """``observations`` with ``layers`` cleared: bits of packed ``(E, N, W, D)`` integers (bit k = layer k, the
    sim protocol's packing), or planes of unpacked ``(E, N, L, W, D)`` layers."""
    obs = np.asarray(observations)
    if obs.ndim == 5:
        cleared = obs.copy()
        cleared[:, :, list(layers)] = 0
        return cleared
    mask = 0
    for layer in layers:
        mask |= 1 << int(layer)
    return obs & np.asarray(~mask & np.iinfo(obs.dtype).max, dtype=obs.dtype)


class LayersConfig(StrictModel):
    layers: list[int] = Field(..., min_length=1, description="the observation layers cleared (0-based)")

    @field_validator("layers")
    @classmethod
    def _non_negative(cls, layers: list[int]) -> list[int]:
        if any(layer < 0 for layer in layers):
            raise ValueError(f"layers must be >= 0, got {layers}")
        return layers


@register_view("hide-layers")
class HideLayers(Rule):
    """The observations with some layers cleared (a policy that never trained with them)."""

    Config = LayersConfig

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        return clear_layers(observations, self.config.layers)


# ---------------------------------------------------------------------- the config


class ComposedPolicy(TrainedRun):
    """One policy of a composed team: a trained team's networks (its run, or a team directory's tensor file) and
    the view of the observations they act on."""

    run_dir: str | None = Field(None, min_length=1, description="the trained follower team's run directory")  # type: ignore[assignment]
    file: SafeName | None = Field(None, description="a restored team's tensor file (instead of run_dir)")
    view: RuleRef | None = Field(None, description="a registered view of the observations (default: as they are)")

    @model_validator(mode="after")
    def _one_source(self) -> ComposedPolicy:
        if (self.run_dir is None) == (self.file is None):
            raise ValueError("a policy names its networks by run_dir (a trained team) or file (a team's), one of them")
        if self.file is not None and (self.members is not None or self.checkpoint is not None):
            raise ValueError("a team file's policy takes no members or checkpoint (they were chosen on export)")
        if self.view is not None:
            make_view(self.view)
        return self


class Case(StrictModel):
    """One case of a row's switch: while ``when`` holds for an agent, it acts with ``use``."""

    when: RuleRef = Field(..., description="the rule (a registered follower-rule id, or {id, params})")
    use: str = Field(..., min_length=1, description="the policy the agent acts with while the rule holds")


class TableRow(StrictModel):
    """Some agents, their default policy and their switch (the first case whose rule holds wins)."""

    agents: list[int] | Literal["all"] = Field(..., description="the agents (indices) of this row, or all")
    use: str = Field(..., min_length=1, description="the policy they act with when no case holds")
    switch: list[Case] = Field(default_factory=list, description="the cases, in order")

    @field_validator("agents")
    @classmethod
    def _distinct(cls, agents: list[int] | str) -> list[int] | str:
        if isinstance(agents, list) and (not agents or any(a < 0 for a in agents) or len(set(agents)) != len(agents)):
            raise ValueError(f"agents must be 'all' or distinct indices >= 0, got {agents}")
        return agents


class ComposedFollowerConfig(StrictModel):
    """A composed team: its policies by name, the table that assigns and switches them, the temperature."""

    policies: dict[SafeName, ComposedPolicy] = Field(..., min_length=1, description="the policies by name")
    table: list[TableRow] = Field(..., min_length=1, description="which agents act with which policies, when")
    num_agents: int | None = Field(None, ge=1, description="the team's size (default: its policies' teams')")
    temperature: float = Field(1.0, gt=0, description="sampling temperature of every agent")

    @model_validator(mode="after")
    def _table_is_sound(self) -> ComposedFollowerConfig:
        known = ", ".join(self.policies)
        for index, row in enumerate(self.table):
            for use in [row.use, *(case.use for case in row.switch)]:
                if use not in self.policies:
                    raise ValueError(f"table row {index} uses policy {use!r}, which is not among the policies: {known}")
            for case in row.switch:
                make_rule(case.when)  # an unknown id or bad params fail here, in one line
        if any(row.agents == "all" for row in self.table) and len(self.table) > 1:
            raise ValueError("a table row of agents 'all' must be the table's only row")
        if self.num_agents is not None:
            check_table(self.table, self.num_agents)
        return self

    def main_policy(self) -> str:
        """The policy a team directory's ``networks.safetensors`` holds: the first row's default."""
        return self.table[0].use


def check_table(table: Sequence[TableRow], num_agents: int) -> None:
    """Raise ``ValueError`` unless the rows' agents exist and are 0..num_agents-1, each in exactly one row."""
    listed: list[int] = []
    for index, row in enumerate(table):
        if row.agents == "all":
            return
        for agent in row.agents:
            if agent >= num_agents:
                raise ValueError(
                    f"table row {index} names agent {agent}, which does not exist: the team has "
                    f"{num_agents} agents (0..{num_agents - 1})"
                )
        listed += row.agents
    if sorted(listed) != list(range(num_agents)):
        missing = sorted(set(range(num_agents)) - set(listed))
        twice = sorted({a for a in listed if listed.count(a) > 1})
        raise ValueError(
            f"the table must list each of the {num_agents} agents in exactly one row "
            f"(missing: {missing or 'none'}, listed twice: {twice or 'none'})"
        )


# ---------------------------------------------------------------------- the actor


class ComposedActor:
    """Samples each agent's action from the policy its row's switch picks: ``actor(obs (E, N, ...)) -> (E, N)``.

    Call :meth:`after_step` with every step's events (:func:`~ctma.eval.episodes.play_episodes` does) and
    :meth:`reset` between batches of episodes. One numpy stream samples every agent, one uniform per agent and
    step, by inverse CDF (as :class:`~ctma.learn.rollout.PolicyActor` does); only the policies some agent acts
    with this step run, each on the whole team's observations (its own view of them).

    Args:
        config: The composition (its policies' sources are not read: ``networks`` holds them).
        networks: Each policy's networks by policy name, before ``members`` (the config's choice is applied).
        seed: Seed of the sampling stream (``ctma.seeding.numpy_rng(seed, "actor")``), or a Generator.

    Raises:
        ConfigError: If a policy has no networks, the teams differ in size or view, or the table names an agent
            the team does not have.
    """

    def __init__(
        self,
        config: ComposedFollowerConfig,
        networks: Mapping[str, BatchedTeamPolicy],
        seed: int | np.random.Generator = 0,
    ) -> None:
        from ctma.seeding import numpy_rng

        self.config = config
        self.names = list(config.policies)
        self.policies = [_chosen(name, config.policies[name], networks) for name in self.names]
        self.num_agents = _team_size(self.names, self.policies, config.num_agents)
        try:
            check_table(config.table, self.num_agents)
        except ValueError as error:
            raise ConfigError(f"composed follower: {error}") from None
        self.views = [None if p.view is None else make_view(p.view) for p in config.policies.values()]
        index = {name: k for k, name in enumerate(self.names)}
        rows = [list(range(self.num_agents)) if row.agents == "all" else list(row.agents) for row in config.table]
        self.default = np.empty(self.num_agents, dtype=np.int64)
        # Each case's rule is its own instance (its own state); its mask is the agents of its row.
        self.cases: list[tuple[FollowerRule, np.ndarray, int]] = []
        for row, agents in zip(config.table, rows, strict=True):
            self.default[agents] = index[row.use]
            mask = np.zeros(self.num_agents, dtype=bool)
            mask[agents] = True
            self.cases += [(make_rule(case.when), mask, index[case.use]) for case in row.switch]
        self.temperature = float(config.temperature)
        self._temps = [
            torch.full((self.num_agents,), self.temperature, dtype=torch.float32, device=p.device)
            for p in self.policies
        ]
        self.combined = self._static_team()
        self.rng = seed if isinstance(seed, np.random.Generator) else numpy_rng(int(seed), "actor")
        self.step = 0  # steps played since the last reset
        self._shape: tuple[int, int] | None = None  # (E, N) of the episodes the rules follow

    @property
    def rules(self) -> list[FollowerRule]:
        """Every case's rule, in table order."""
        return [rule for rule, _, _ in self.cases]

    def _static_team(self) -> BatchedTeamPolicy | None:
        """Without cases, and with one view for all: one team whose member i is agent i's network (one forward
        per step, as a split team's combined networks)."""
        if self.cases or len({repr(self.config.policies[n].view) for n in self.names}) != 1:
            return None
        used = sorted(set(self.default.tolist()))
        if len(used) == 1:
            return self.policies[used[0]]
        try:
            return combine_members([self.policies[k] for k in self.default])
        except ConfigError:
            return None

    def reset(self) -> None:
        """Start new episodes: every rule forgets, the step count is 0."""
        self._shape = None
        self.step = 0

    def choice(self, packed_obs: np.ndarray) -> np.ndarray:
        """Int ``(E, N)``: the index (into :attr:`names`) of the policy each agent acts with this step."""
        obs = np.asarray(packed_obs)
        shape = (obs.shape[0], obs.shape[1])
        if self._shape != shape:
            self._shape = shape
            for rule in self.rules:
                rule.reset(*shape)
        chosen = np.broadcast_to(self.default, shape).copy()
        decided = np.zeros(shape, dtype=bool)
        for rule, mask, policy in self.cases:
            take = np.broadcast_to(np.asarray(rule.holds(self.step, obs), dtype=bool), shape) & mask & ~decided
            chosen[take] = policy
            decided |= take
        return chosen

    def probs(self, packed_obs: np.ndarray) -> np.ndarray:
        """Action probabilities ``(E, N, A)``: each agent's current policy's."""
        obs = np.asarray(packed_obs)
        if obs.ndim not in (4, 5) or obs.shape[1] != self.num_agents:
            raise ValueError(
                f"observations must be (E, {self.num_agents}, W, D) packed or (E, {self.num_agents}, "
                f"L, W, D) unpacked, got {obs.dtype} {obs.shape}"
            )
        chosen = self.choice(obs)
        if self.combined is not None:
            return action_probs(self.combined, self._seen(0, obs), self._temps[0], 1)[0]
        used = [int(k) for k in np.unique(chosen)]
        out = action_probs(self.policies[used[0]], self._seen(used[0], obs), self._temps[used[0]], 1)[0]
        for k in used[1:]:
            theirs = action_probs(self.policies[k], self._seen(k, obs), self._temps[k], 1)[0]
            out = np.where((chosen == k)[..., None], theirs, out)
        return out

    def _seen(self, policy: int, obs: np.ndarray) -> np.ndarray:
        view = self.views[policy]
        return obs if view is None else view(obs)

    def __call__(self, packed_obs: np.ndarray) -> np.ndarray:
        probs = self.probs(packed_obs)
        return inverse_cdf_sample(probs, self.rng.random(probs.shape[:-1]))

    def after_step(self, events: Any) -> None:
        """Hand every rule what the agents perceived of the step just played."""
        played = self.step
        self.step += 1
        if self._shape is None:
            return
        ate = np.shape(events.ate)
        if ate != self._shape:
            raise ValueError(f"events of shape {ate} for an actor of {self._shape} agents")
        for rule in self.rules:
            rule.after_step(played, events)


def _chosen(name: str, policy: ComposedPolicy, networks: Mapping[str, BatchedTeamPolicy]) -> BatchedTeamPolicy:
    if name not in networks:
        given = ", ".join(networks) or "none"
        raise ConfigError(f"composed follower: no networks for policy {name!r} (given: {given})")
    team = networks[name]
    return team if policy.members is None else with_members(team, policy.members, what=f"policy {name!r}")


def _team_size(names: Sequence[str], policies: Sequence[BatchedTeamPolicy], configured: int | None) -> int:
    sizes = {name: p.num_members for name, p in zip(names, policies, strict=True)}
    views = {name: (p.view_width, p.view_depth) for name, p in zip(names, policies, strict=True)}
    if len(set(sizes.values())) != 1:
        raise ConfigError(f"composed follower: its policies must be teams of one size, got {sizes}")
    if len(set(views.values())) != 1:
        raise ConfigError(f"composed follower: its policies must see one view (width, depth), got {views}")
    size = next(iter(sizes.values()))
    if configured is not None and configured != size:
        raise ConfigError(f"composed follower: num_agents is {configured}, its policies are teams of {size}")
    return size


def combine_members(by_agent: Sequence[BatchedTeamPolicy]) -> BatchedTeamPolicy:
    """One team whose member i is member i of ``by_agent[i]`` (exact copies of the weights).

    Raises:
        ConfigError: If the teams differ in network shape or normalisation.
    """
    settings = {(p.norm_kind, p.stable_norm, p.view_width, p.view_depth, p.in_layers) for p in by_agent}
    if len(settings) != 1:
        raise ConfigError(f"combined teams must share one network shape and normalisation, got {sorted(settings)}")
    first = by_agent[0]
    return BatchedTeamPolicy.from_network_states(
        [policy.member_state_dict(agent) for agent, policy in enumerate(by_agent)],
        in_layers=first.in_layers,
        num_actions=first.num_actions,
        view_width=first.view_width,
        view_depth=first.view_depth,
        stable_norm=first.stable_norm,
    )


# ---------------------------------------------------------------------- the role


@register_role("follower", "composed", description="per-agent policies of trained teams, switched by rules")
class ComposedFollower(AssembledFollower):
    """A follower team composed of trained teams' networks, each agent switched by rules (see the module doc);
    it does not train."""

    Config = ComposedFollowerConfig

    train_instead = "the teams its policies name (reinforce followers)"

    def composition(self) -> ComposedFollowerConfig:
        """The table and policies this follower acts by (a deprecated follower converts its own config)."""
        return self.config  # type: ignore[return-value]

    def requirements(self) -> dict[str, str]:
        """What its rules and views need from a game, each with the rule or view that needs it."""
        config = self.composition()
        needs: dict[str, str] = {}
        for name, policy in config.policies.items():
            if policy.view is not None:
                for capability in requirements_of(make_view(policy.view)):
                    needs.setdefault(capability, f"the view {policy.view.id!r} of its policy {name!r}")
        for row in config.table:
            for case in row.switch:
                for capability in requirements_of(make_rule(case.when)):
                    needs.setdefault(capability, f"its rule {case.when.id!r}")
        return dict(sorted(needs.items()))

    def networks(self) -> dict[str, BatchedTeamPolicy]:
        """Each policy's trained team (every member; the config's ``members`` are applied by the actor).

        Raises:
            ConfigError: For a policy that names a team file (only a restored team has them).
        """
        found: dict[str, BatchedTeamPolicy] = {}
        loaded: dict[tuple[str, int | None], BatchedTeamPolicy] = {}  # policies of one run share its networks
        for name, policy in self.composition().policies.items():
            if policy.run_dir is None:
                raise ConfigError(
                    f"composed follower: policy {name!r} names the team file {policy.file!r}; a "
                    "follower built from a config names each policy's run_dir"
                )
            key = (policy.run_dir, policy.checkpoint)
            if key not in loaded:
                loaded[key] = trained_policy(
                    TrainedRun(run_dir=policy.run_dir, checkpoint=policy.checkpoint), self.device
                )
            found[name] = loaded[key]
        return found

    def actor(self, *, seed: int = 0, **options: Any) -> Actor:
        """A sampling :class:`ComposedActor` of the team (one stream for the whole team, seeded ``seed``)."""
        if options:
            raise ConfigError(f"unknown follower actor options: {sorted(options)}")
        networks = self.networks()
        self.check_networks(networks)
        return ComposedActor(self.composition(), networks, seed)

    def check_networks(self, networks: Mapping[str, BatchedTeamPolicy]) -> None:
        """Hook: refuse networks the follower cannot act with, before the actor's own checks (default: none)."""

    # ------------------------------------------------------------------ a team directory (docs/teams.md)

    def export_team_part(self, exporter: TeamExporter) -> TeamExport:
        """Each policy's networks (its chosen members, as its agents act with them): the first row's default in
        ``networks.safetensors`` (its culture, zones and provenance at the top level), every other policy in
        ``policy_NAME.safetensors``; ``team.json``'s ``follower`` record holds the table (each policy by its file)
        and every policy's provenance.

        Raises:
            ConfigError: As the actor (teams of other sizes or views), or for a run or checkpoint that does not
                exist.
        """
        config = self.composition()
        main = config.main_policy()
        trained = {}
        for name, policy in config.policies.items():
            if policy.run_dir is None:
                raise ConfigError(f"composed follower: policy {name!r} names a team file; export the team it came from")
            trained[name] = exporter.trained(policy.run_dir, policy.checkpoint)
        chosen = {name: _chosen(name, policy, {name: trained[name].policy}) for name, policy in config.policies.items()}
        size = _team_size(list(chosen), list(chosen.values()), config.num_agents)
        try:
            check_table(config.table, size)
        except ValueError as error:
            raise ConfigError(f"composed follower: {error}") from None
        files = {name: TEAM_NETWORKS_FILE if name == main else f"policy_{name}.safetensors" for name in config.policies}
        composition = config.model_copy(
            update={
                "num_agents": size,
                "policies": {
                    name: ComposedPolicy(file=files[name], view=policy.view) for name, policy in config.policies.items()
                },
            }
        )
        sources = {
            name: {
                "description": team.spec.description,
                "culture": team.spec.culture.model_dump(),
                "zones": [zone.model_dump() for zone in team.spec.zones],
                "provenance": team.spec.provenance.model_dump(),
            }
            for name, team in trained.items()
        }
        spec = {
            **trained[main].spec.model_dump(),
            "name": "composed",
            "description": f"a composed team ({describe_table(config)})",
            "num_agents": size,
            "temperature": config.temperature,
        }
        return TeamExport(
            spec=spec,
            networks={files[name]: policy for name, policy in chosen.items()},
            params={COMPOSITION_KEY: composition.model_dump(mode="json"), "sources": sources},
        )

    @classmethod
    def restore_team_part(cls, spec: Any, networks: Mapping[str, Any]) -> ActorFactory:
        """:class:`ComposedActor` samplers of the team's tensor files, switched as its ``follower`` record says.

        Raises:
            ConfigError: If the record holds no composition, or names a rule, view or file that is not there.
        """
        params = dict(getattr(spec.follower, "params", None) or {})
        if COMPOSITION_KEY not in params:
            raise ConfigError(
                f"team {spec.name}: a composed follower's team.json needs follower.params.{COMPOSITION_KEY}"
            )
        config = coerce(ComposedFollowerConfig, params[COMPOSITION_KEY], what=f"team {spec.name}'s composition")
        return composed_actors(config, networks)


def composed_actors(config: ComposedFollowerConfig, files: Mapping[str, BatchedTeamPolicy]) -> ActorFactory:
    """``seed -> ComposedActor`` of a composition whose policies name tensor files (``files`` by file name).

    Raises:
        ConfigError: If a policy names no file, or a file that is not among ``files``.
    """
    networks = {}
    for name, policy in config.policies.items():
        if policy.file is None or policy.file not in files:
            raise ConfigError(
                f"composed follower: policy {name!r} names the file {policy.file!r}, which the team "
                f"does not have (its files: {', '.join(files)})"
            )
        networks[name] = files[policy.file]
    ComposedActor(config, networks)  # a bad table or mismatched teams fail here, not at the first episode

    def factory(seed: int) -> Actor:
        return ComposedActor(config, networks, seed)

    return factory


def describe_table(config: ComposedFollowerConfig) -> str:
    """The table in words: ``agents 0-4: eater; all: harvester, eater when ate-in-zone``."""
    rows = []
    for row in config.table:
        who = "every agent" if row.agents == "all" else f"agents {row.agents}"
        cases = "".join(f", {case.use} while {case.when.id}" for case in row.switch)
        rows.append(f"{who}: {row.use}{cases}" if not cases else f"{who}: {cases[2:]}, else {row.use}")
    return "; ".join(rows)


__all__ = [
    "COMPOSITION_KEY",
    "RULE_KIND",
    "VIEW_KIND",
    "Case",
    "ComposedActor",
    "ComposedFollower",
    "ComposedFollowerConfig",
    "ComposedPolicy",
    "FollowerRule",
    "FollowerView",
    "Rule",
    "RuleRef",
    "TableRow",
    "check_table",
    "clear_layers",
    "combine_members",
    "composed_actors",
    "describe_table",
    "make_rule",
    "make_view",
    "register_rule",
    "register_view",
    "requirements_of",
]
