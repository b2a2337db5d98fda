"""Training the Crossing's master-policy strategist: payoff tables on training and held-out Crossing variants,
the master policy's fit, and the report of its choices against every fixed choice and the best choice per
variant (:class:`StrategistReport`; the headline is the ratio of the strategist's mean score to the
per-variant best's).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np
from pydantic import Field, ValidationError, field_validator

from ctma.config import ConfigError, StrictModel, coerce
from ctma.eval.budget import budget_field
from ctma.games.crossing.config import CROSSED
from ctma.games.crossing.strategist.payoffs import EvaluationSettings, PayoffTable, payoff_table
from ctma.games.crossing.variants import Variant, VariantSpec, variant_family
from ctma.roles.base import make_role
from ctma.roles.composed import RuleRef
from ctma.roles.handoff import HandoffFollowerConfig
from ctma.roles.members import CloneMetric
from ctma.roles.split import SplitFollowerConfig
from ctma.roles.strategist.candidates import (
    CandidateSetConfig,
    FollowerCandidate,
    default_candidates,
)
from ctma.roles.strategist.master_policy import MasterPolicy, MasterPolicyConfig
from ctma.roles.strategist.objective import Objective
from ctma.roles.trainable import LearnedStrategist, StrategistLesson, StrategistSummary
from ctma.seeding import derive_seed


class FittedStrategist(Protocol):
    """What the report reads of a master-policy strategist
    (:class:`~ctma.games.crossing.strategist.MasterPolicyStrategist`; this module builds it through the registry,
    by id, so that the strategist may import its training)."""

    policy: MasterPolicy | None


# ---------------------------------------------------------------------- training and report


class StrategistTrainConfig(StrictModel):
    """Training and evaluating a master-policy strategist on variant families."""

    evaluation: EvaluationSettings = Field(default_factory=EvaluationSettings)
    policy: MasterPolicyConfig = Field(default_factory=MasterPolicyConfig)
    seed: int = Field(0, description="root seed of every episode")
    held_out_episodes: int | None = Field(
        None, ge=1, description="episodes per (held-out variant, pair) (default: the evaluation's)"
    )


class VariantOutcome(StrictModel):
    """One held-out variant: what the strategist chose and what was best."""

    variant: str
    chosen: str
    chosen_score: float
    best: str
    best_score: float


class StrategistReport(StrictModel):
    """Held-out results of a trained strategist.

    Attributes:
        pairs: Candidate pair names.
        train: The training payoff table.
        test: The held-out payoff table.
        outcomes: Per held-out variant: chosen and best pair with scores.
        strategist_score: Mean score of the strategist's choices over the held-out variants.
        oracle_score: Mean of the best score per held-out variant.
        fixed_scores: Mean held-out score of always choosing each pair.
        ratio: ``strategist_score / oracle_score`` (the target is >= 0.95).
        best_fixed: The fixed pair with the best held-out mean; ``best_fixed_ratio`` its ratio to the oracle.
        train_fit: The policy fit's statistics on the training variants (loss, accuracy, regret).
        test_accuracy: Share of held-out variants where the strategist picked a best pair.
        seed: The root seed.
        settings: The training config.
        chooser: How the strategist chose on the held-out variants (``master policy``, or ``rehearsal``: each
            pair played in a sim of the perceived map first).
        master_policy_ratio: A rehearsing strategist's report: its master policy's ratio on the same variants.
    """

    pairs: list[str]
    train: PayoffTable
    test: PayoffTable
    outcomes: list[VariantOutcome]
    strategist_score: float
    oracle_score: float
    fixed_scores: dict[str, float]
    ratio: float
    best_fixed: str
    best_fixed_ratio: float
    train_fit: dict[str, float]
    test_accuracy: float
    seed: int
    settings: dict[str, Any] = Field(default_factory=dict)
    chooser: str = "master policy"
    master_policy_ratio: float | None = None
    objective: str | None = Field(None, description="the score in words, where it is not a weighted sum")

    def to_json(self, indent: int | None = 2) -> str:
        """The report as JSON."""
        return json.dumps(self.model_dump(mode="json"), indent=indent)

    def to_markdown(self, digits: int = 2) -> str:
        """Summary and per-variant tables in markdown."""
        f = f"{{:.{digits}f}}"
        lines = [
            "### Strategist on held-out variants",
            "",
            f"{len(self.train.variants)} training variants, {len(self.test.variants)} held-out, "
            f"{len(self.pairs)} candidate pairs, seed {self.seed}. "
            + (
                "Score = mean episode score (higher is better)."
                if self.objective is None
                else f"Pairs ranked by {self.objective}; score = its first criterion's mean (a share of the best's "
                "is of it)."
            ),
            "",
            *(
                [
                    f"The strategist chooses by {self.chooser}; its master policy alone reaches "
                    f"{f.format(self.master_policy_ratio)} of the best per variant.",
                    "",
                ]
                if self.master_policy_ratio is not None
                else []
            ),
            "| choice | mean score | ratio to best per variant |",
            "|---|---:|---:|",
            f"| **strategist** | {f.format(self.strategist_score)} | {f.format(self.ratio)} |",
            f"| best per variant (oracle) | {f.format(self.oracle_score)} | 1.00 |",
        ]
        for name, score in sorted(self.fixed_scores.items(), key=lambda kv: -kv[1]):
            ratio = score / self.oracle_score if self.oracle_score else math.nan
            lines.append(f"| fixed {name} | {f.format(score)} | {f.format(ratio)} |")
        lines += [
            "",
            f"Held-out accuracy (a best pair picked): {f.format(self.test_accuracy)}; "
            f"training fit: accuracy {f.format(self.train_fit.get('accuracy', math.nan))}, "
            f"regret {f.format(self.train_fit.get('regret', math.nan))}.",
            "",
            "| held-out variant | chosen | score | best | best score |",
            "|---|---|---:|---|---:|",
        ]
        for o in self.outcomes:
            lines.append(
                f"| {o.variant} | {o.chosen} | {f.format(o.chosen_score)} | {o.best} | {f.format(o.best_score)} |"
            )
        return "\n".join(lines) + "\n"


def report_on(
    strategist: FittedStrategist,
    train: PayoffTable,
    test: PayoffTable,
    train_fit: dict[str, float],
    seed: int = 0,
    settings: dict[str, Any] | None = None,
    objective: Objective | None = None,
) -> StrategistReport:
    """Compare a fitted strategist's held-out choices with every fixed choice and the per-variant best (by
    ``objective``, default the tables' scores)."""
    if strategist.policy is None:
        raise ConfigError("the strategist has no master policy: fit it first")
    chosen = strategist.policy.choose(test.feature_array())
    return report_choices(np.asarray(chosen), train, test, train_fit, seed, settings, objective=objective)


def report_choices(
    chosen: np.ndarray,
    train: PayoffTable,
    test: PayoffTable,
    train_fit: dict[str, float],
    seed: int = 0,
    settings: dict[str, Any] | None = None,
    chooser: str = "master policy",
    objective: Objective | None = None,
) -> StrategistReport:
    """The report of held-out choices ``chosen`` (a pair index per held-out variant) against every fixed
    choice and the per-variant best of the held-out table.

    The best pair of a variant is the one ``objective`` ranks first (default: the highest score); shares are
    of the table's scores (a lexicographic objective's: its first criterion, capped), and a choice counts as
    a best one where it ties the best on every criterion.
    """
    S = test.score_array()
    if objective is not None and objective.lexicographic:  # its scalar: the first criterion, capped
        S = np.stack([objective.scalar(test.values(v)) for v in range(len(test.variants))])
    chosen = np.asarray(chosen, dtype=np.int64)
    if chosen.shape != (len(S),):
        raise ValueError(f"chosen must hold one pair index per held-out variant ({len(S)}), got {chosen.shape}")
    rows = np.arange(len(S))
    best = S.argmax(axis=1) if objective is None else test.best_pairs(objective)
    if objective is None or not objective.lexicographic:
        hit = S[rows, chosen] >= S[rows, best] - 1e-12
    else:
        hit = np.asarray([objective.compare(*_pair_means(test, v, chosen[v], best[v])) >= 0 for v in rows])
    strategist_score = float(S[rows, chosen].mean())
    oracle = float(S[rows, best].mean())
    fixed = {name: float(S[:, k].mean()) for k, name in enumerate(test.pairs)}
    best_fixed = max(fixed, key=lambda name: fixed[name])
    outcomes = [
        VariantOutcome(
            variant=test.variants[v],
            chosen=test.pairs[chosen[v]],
            chosen_score=float(S[v, chosen[v]]),
            best=test.pairs[best[v]],
            best_score=float(S[v, best[v]]),
        )
        for v in rows
    ]
    return StrategistReport(
        pairs=list(test.pairs),
        train=train,
        test=test,
        outcomes=outcomes,
        strategist_score=strategist_score,
        oracle_score=oracle,
        fixed_scores=fixed,
        ratio=strategist_score / oracle if oracle else math.nan,
        best_fixed=best_fixed,
        best_fixed_ratio=fixed[best_fixed] / oracle if oracle else math.nan,
        train_fit=dict(train_fit),
        test_accuracy=float(np.mean(hit)),
        seed=seed,
        settings=dict(settings or {}),
        chooser=chooser,
    )


def _pair_means(table: PayoffTable, variant: int, a: int, b: int) -> tuple[dict[str, float], dict[str, float]]:
    """Two pairs' means on one variant, by metric name."""
    values = table.values(variant)
    return {k: float(v[a]) for k, v in values.items()}, {k: float(v[b]) for k, v in values.items()}


def train_strategist(
    train_variants: Sequence[Variant],
    test_variants: Sequence[Variant],
    candidates: CandidateSetConfig | None = None,
    config: StrategistTrainConfig | Mapping[str, Any] | None = None,
    progress: Callable[[str, str, dict[str, Any]], None] | None = None,
) -> tuple[Any, StrategistReport]:
    """Learn a master policy on training variants and report on held-out ones.

    Args:
        train_variants: Variants the payoff table for fitting is played on.
        test_variants: Held-out variants (names should not repeat the training ones).
        candidates: The pairs (default :func:`default_candidates`).
        config: Episodes, steps, score, policy fitting, seed.
        progress: Called after each (variant, pair) evaluation.

    Returns:
        The trained :class:`MasterPolicyStrategist` and its :class:`StrategistReport`.

    Raises:
        ConfigError: For empty variant lists or candidate sets.
    """
    config = coerce(StrategistTrainConfig, config, what="the strategist's training config")
    if not train_variants or not test_variants:
        raise ConfigError("train_strategist needs at least one training and one held-out variant")
    candidates = candidates or default_candidates()
    settings = config.evaluation
    # By id: the registered master-policy strategist (it imports this module for its training).
    strategist: Any = make_role(
        "strategist", "master-policy", candidates=candidates, window=settings.window, near_spawn=settings.near_spawn
    )
    train = payoff_table(train_variants, candidates, settings, derive_seed(config.seed, "train"), progress)
    held_out = (
        settings
        if config.held_out_episodes is None
        else settings.model_copy(update={"episodes": config.held_out_episodes})
    )
    test = payoff_table(test_variants, candidates, held_out, derive_seed(config.seed, "test"), progress)
    objective = settings.objective()
    fit = strategist.fit(train, config.policy, objective)
    report = report_on(strategist, train, test, fit, config.seed, config.model_dump(mode="json"), objective)
    if objective.lexicographic:
        report = report.model_copy(update={"objective": objective.describe()})
    return strategist, report


# ---------------------------------------------------------------------- the pipeline's step 4

HELD_OUT_VARIANTS: tuple[str, ...] = ("south_east", "north_east", "no_rich", "walled_east")
"""Four shipped variants that are not the paper's map (food_d37), for a config that names its held-out family
(``held_out: [south_east, ...]``). Not the default, which is a fresh draw (:data:`DEFAULT_HELD_OUT`); the shipped
list was the default once and then held food_d37 too, the paper's evaluation map, which a named family may no
longer hold on that map (:func:`check_held_out`)."""

VariantChoice = int | list[str | VariantSpec]
"""A variant family: a count of variants drawn from the seed, or named presets and specs."""


class HeldOutDraw(StrictModel):
    """``held_out: {draw: N, seed: S}``: N held-out variants drawn from the variant generator with a seed of
    their own, none of them the actual game's map or a training variant's (those draws are skipped and the
    next ones taken), so that nothing was designed on them.

    ``episodes`` plays every candidate pair that many episodes on each of them (default: the ``evaluation``'s),
    the variant's own evaluation episodes the best per-variant choice is measured on.
    """

    draw: int = Field(..., ge=1, le=256, description="how many held-out variants to draw")
    seed: int = Field(..., ge=0, description="the draws' seed: one used nowhere else (not the training variants')")
    episodes: int | None = budget_field(
        "episodes", None, "episodes per (held-out variant, pair) (default: the evaluation's)", at_most=10_000
    )


HELD_OUT_SEED = 7411
"""The seed of the default held-out draw (:data:`DEFAULT_HELD_OUT`): used for nothing else in ctma, so no
training family, episode or candidate is drawn from it (a pipeline whose training variants are drawn from this
seed is refused, :func:`check_held_out`)."""

DEFAULT_HELD_OUT = HeldOutDraw(draw=5, seed=HELD_OUT_SEED)
"""The held-out family of a strategist whose ``train.held_out`` is not set: 5 variants drawn from the variant
generator with :data:`HELD_OUT_SEED`, the actual game's map and the training variants' skipped."""

HeldOutChoice = HeldOutDraw | VariantChoice
"""The held-out family: a fresh draw (:class:`HeldOutDraw`), a count drawn from the pipeline's seed, or names."""

DRAW_SKIPS = 64
"""How many draws a held-out family may skip (the actual game's map, a training map) before it is refused."""


def draw_held_out(draw: HeldOutDraw, excluded: Sequence[str] = ()) -> list[Variant]:
    """``draw.draw`` variants drawn from ``draw.seed`` (:func:`variant_family`), skipping any whose map text is
    in ``excluded`` (the actual game's and the training variants' maps): the draws after them are taken instead.

    Raises:
        ConfigError: If more than :data:`DRAW_SKIPS` draws had to be skipped.
    """
    banned = set(excluded)
    count = draw.draw
    while True:
        kept = [v for v in variant_family(count, seed=draw.seed) if v.map_text not in banned]
        if len(kept) >= draw.draw:
            return kept[: draw.draw]
        if count - draw.draw > DRAW_SKIPS:
            raise ConfigError(
                f"held_out: {count - len(kept)} of {count} draws from seed {draw.seed} are the actual game's or a "
                "training variant's map; draw from another seed"
            )
        count += draw.draw - len(kept)


class SplitCandidate(StrictModel):
    """A split follower team built from the pipeline's trained followers
    (:class:`~ctma.roles.split.SplitFollower`): which agents act with which trained team's networks."""

    name: str = Field(..., min_length=1, description="its name among the candidates")
    parts: dict[str, list[int]] = Field(
        ..., min_length=1, description="trained follower name -> the agents acting with its networks"
    )
    temperature: float = Field(1.0, gt=0, description="sampling temperature of every agent")

    def follower_candidate(self, trained: Sequence[FollowerCandidate]) -> FollowerCandidate:
        """The candidate, its parts' run directories taken from the trained followers.

        Raises:
            ConfigError: If a part names no trained follower (naming the trained ones), or the agents do not
                cover the team once each.
        """
        runs = _trained_runs(trained)
        unknown = [name for name in self.parts if name not in runs]
        if unknown:
            raise ConfigError(
                f"split follower {self.name!r}: {unknown} are not trained followers of this pipeline; "
                f"trained: {sorted(runs)}"
            )
        params = {
            "parts": [{"run_dir": runs[name], "agents": agents} for name, agents in self.parts.items()],
            "temperature": self.temperature,
        }
        try:
            SplitFollowerConfig.model_validate(params)
        except ValidationError as error:
            problems = "; ".join(e["msg"].removeprefix("Value error, ") for e in error.errors())
            raise ConfigError(f"split follower {self.name!r}: {problems}") from None
        return FollowerCandidate(name=self.name, id="split", params=params)


def _trained_runs(trained: Sequence[FollowerCandidate]) -> dict[str, str]:
    """Trained follower name -> its run directory (a planned lesson, checked before anything trains, has none
    yet: a placeholder)."""
    return {f.name: f.params.get("run_dir") or f"(the run of {f.name})" for f in trained if f.id == "reinforce"}


@dataclass(frozen=True)
class HandoffTrials:
    """A ``clone_best`` handoff candidate's member trials (:func:`member_trials`).

    Attributes:
        follow: Per member of ``first``: the agents its clone team carries across.
        harvest: Per member of ``then``: the apples per agent once handed off to its clones, behind the best
            follower's clones.
    """

    follow: list[float]
    harvest: list[float]


@dataclass(frozen=True)
class CloneTrials:
    """A clone candidate's member trials (:func:`member_trials`): per member, its clone team's score."""

    scores: list[float]


_Trials = TypeVar("_Trials", HandoffTrials, CloneTrials)

MemberTrials = dict[str, HandoffTrials | CloneTrials]
"""Member trials by candidate name (:func:`member_trials`), handed to :meth:`MasterPolicyTrainConfig.candidates`."""

TrialCache = dict[tuple[Any, ...], HandoffTrials | CloneTrials]
"""Trials already played, by what they depend on (a candidate's ``trial_key``): a caller that builds candidates
more than once keeps one and passes it to :func:`member_trials`, so each trial plays once."""


class HandoffCandidate(StrictModel):
    """A handoff follower team built from two of the pipeline's trained followers
    (:class:`~ctma.roles.handoff.HandoffFollower`): each agent follows the zone with ``first``'s network until
    it has eaten inside the zone, then acts with ``then``'s."""

    name: str = Field(..., min_length=1, description="its name among the candidates")
    first: str = Field(..., min_length=1, description="the trained follower acting until an agent eats in the zone")
    then: str = Field(..., min_length=1, description="the trained follower acting afterwards")
    then_sees_zone: bool = Field(False, description="whether `then`'s networks see the target zone")
    follow_from: int = Field(
        0, ge=0, description="the step from which agents that have not eaten in the zone follow it (before: `then`)"
    )
    keepers_until: int | None = Field(
        None,
        ge=0,
        description="with follow_from: agents that ate outside the zone in the last keeper_window steps keep "
        "eating with `then` until this step (none: they follow at follow_from)",
    )
    keeper_window: int = Field(32, ge=1, description="steps since an agent last ate outside the zone, for a keeper")
    follow_when: RuleRef | None = Field(
        None, description="a follower rule: an agent not yet handed off follows only while it holds (else `then`)"
    )
    temperature: float = Field(1.0, gt=0, description="sampling temperature of every agent")
    clone_best: bool = Field(
        False,
        description="every agent follows with the clone of `first`'s member whose clones cross most, and once "
        "handed off eats with the clone of `then`'s member whose clones harvest most, both measured in trials in "
        "`first`'s training sim (ctma.roles.members); agents not handed off act with their own `then` networks",
    )
    member_trials: int = Field(8, ge=1, description="with clone_best: episodes of each member's trial")

    def follower_candidate(
        self,
        trained: Sequence[FollowerCandidate],
        trials: HandoffTrials | None = None,
        message: Callable[[str], None] | None = None,
    ) -> FollowerCandidate:
        """The candidate, its two teams' run directories taken from the trained followers; with ``clone_best``
        and ``trials`` (what :func:`member_trials` played), its members chosen by them, each choice told to
        ``message``. Plays nothing: without ``trials`` (a lesson being checked, or planned before its followers
        trained) every agent acts as itself.

        Raises:
            ConfigError: If ``first`` or ``then`` names no trained follower (naming the trained ones).
        """
        runs = _trained_runs(trained)
        unknown = [name for name in (self.first, self.then) if name not in runs]
        if unknown:
            raise ConfigError(
                f"handoff follower {self.name!r}: {unknown} are not trained followers of this pipeline; "
                f"trained: {sorted(runs)}"
            )
        settings = self.model_dump(exclude={"name", "first", "then", "clone_best", "member_trials"})
        first, then = {"run_dir": runs[self.first]}, {"run_dir": runs[self.then]}
        after = None
        if self.clone_best and trials is not None:
            first, after = self._best_members(first, then, trials, message)
        params = HandoffFollowerConfig.model_validate(
            {"first": first, "then": then, "after_handoff": after, **settings}
        ).model_dump(mode="json", exclude_defaults=True)
        return FollowerCandidate(name=self.name, id="handoff", params=params)

    def trial_key(self, runs: Mapping[str, str], seed: int) -> tuple[str, str, int, int, float]:
        """What its member trials depend on: (first run, then run, episodes, trial seed, temperature); the trial
        seed is derived from the strategist's ``seed``, never the evaluation's."""
        trial_seed = derive_seed(seed, "members", self.first, self.then)
        return runs[self.first], runs[self.then], self.member_trials, trial_seed, self.temperature

    def _best_members(
        self, first: dict[str, Any], then: dict[str, Any], trials: HandoffTrials, message: Callable[[str], None] | None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """``first`` following with its best follower's clones, and the ``after_handoff`` team of ``then``'s best
        harvester's clones (:mod:`ctma.roles.members`)."""
        from ctma.roles.members import best_member

        follow, harvest = trials.follow, trials.harvest
        leading, harvesting, size = best_member(follow), best_member(harvest), len(follow)
        first = {**first, "members": [leading] * size}
        if message is not None:
            message(
                f"{self.name}: every agent follows as {self.first} member {leading} ({follow[leading]:.2f} of "
                f"{size} crossed in its clones' trial) and harvests as {self.then} member {harvesting} "
                f"({harvest[harvesting]:.2f} apples per agent)"
            )
        return first, {**then, "members": [harvesting] * size}


class CloneCandidate(StrictModel):
    """A team of one trained follower's best member's clones: every agent acts with the network of the member of
    ``of`` whose clone team scores most ``by`` in ``of``'s own training sim (trials of ``trials`` episodes,
    :func:`ctma.roles.members.clone_scores`), built as a one-part split team (:class:`~ctma.roles.split.SplitFollower`).

    A team trains one network per agent, and its members learn different trades: in the hand-set moonshot's
    eaters some members harvest the rich pile all episode while others stay home; a team of the best
    harvester's clones takes that trade to every agent.
    """

    name: str = Field(..., min_length=1, description="its name among the candidates")
    of: str = Field(..., min_length=1, description="the trained follower whose best member is cloned")
    by: CloneMetric = Field("apples_per_agent", description="what the members' clone trials score")
    trials: int = Field(8, ge=1, description="episodes of each member's trial")
    temperature: float = Field(1.0, gt=0, description="sampling temperature of every agent")

    def follower_candidate(
        self,
        trained: Sequence[FollowerCandidate],
        num_agents: int = 10,
        trials: CloneTrials | None = None,
        message: Callable[[str], None] | None = None,
    ) -> FollowerCandidate:
        """The candidate: ``of``'s run directory and, with ``trials`` (what :func:`member_trials` played), its best
        member (the choice told to ``message``). Plays nothing: without ``trials`` (a lesson being checked, or
        planned before its followers trained) a team of ``num_agents`` agents acting as themselves.

        Raises:
            ConfigError: If ``of`` names no trained follower (naming the trained ones).
        """
        runs = _trained_runs(trained)
        if self.of not in runs:
            raise ConfigError(
                f"clone follower {self.name!r}: {self.of!r} is not a trained follower of this pipeline; "
                f"trained: {sorted(runs)}"
            )
        part: dict[str, Any] = {"run_dir": runs[self.of], "agents": list(range(num_agents))}
        if trials is not None:
            from ctma.roles.members import best_member

            scores = trials.scores
            best = best_member(scores)
            part = {**part, "agents": list(range(len(scores))), "members": [best] * len(scores)}
            if message is not None:
                message(
                    f"{self.name}: every agent acts as {self.of} member {best} ({scores[best]:.2f} "
                    f"{self.by.replace('_', ' ')} in its clones' trial)"
                )
        params = {"parts": [part], "temperature": self.temperature}
        SplitFollowerConfig.model_validate(params)
        return FollowerCandidate(name=self.name, id="split", params=params)

    def trial_key(self, runs: Mapping[str, str], seed: int) -> tuple[str, CloneMetric, int, int, float]:
        """What its member trials depend on: (run, metric, episodes, trial seed, temperature); the trial seed is
        derived from the strategist's ``seed``, never the evaluation's."""
        return runs[self.of], self.by, self.trials, derive_seed(seed, "clones", self.of), self.temperature


class MasterPolicyTrainConfig(StrictModel):
    """A master-policy strategist's ``train:`` section in a pipeline (its ``TrainConfig``).

    The candidate pairs are the pipeline's leaders and followers (trained ones as trained), plus
    ``scripted_followers``, ``split_followers`` (teams split between trained followers' networks),
    ``handoff_followers`` (teams handing over from one trained follower's networks to another's) and
    ``clone_followers`` (teams of a trained follower's best member's clones); ``pairs`` picks some of them
    (default: every leader with every follower).
    """

    variants: VariantChoice = Field(8, description="training variants: a count (drawn) or names")
    held_out: HeldOutChoice = Field(
        default_factory=DEFAULT_HELD_OUT.model_copy,
        description="the held-out variants it is reported on: {draw: N, seed: S} (a fresh draw, the actual game's "
        f"map and the training variants' skipped; default {{draw: {DEFAULT_HELD_OUT.draw}, seed: {HELD_OUT_SEED}}}), "
        "a count or names (neither the actual game's map nor a training variant's)",
    )
    variant_seed: int | None = Field(None, description="seed of drawn variants (default: the pipeline's)")
    scripted_followers: list[str] = Field(
        default_factory=list, description="scripted follower ids to add (e.g. zone-seeking, food-seeking)"
    )
    split_followers: list[SplitCandidate] = Field(
        default_factory=list,
        description="split teams to add: agents acting with the networks of the trained followers named",
    )
    handoff_followers: list[HandoffCandidate] = Field(
        default_factory=list,
        description="handoff teams to add: agents that follow the zone with one trained follower, then eat "
        "with another",
    )
    clone_followers: list[CloneCandidate] = Field(
        default_factory=list,
        description="clone teams to add: every agent acting with the network of a trained follower's best member",
    )
    pairs: list[tuple[str, str]] | None = Field(None, description="(leader, follower) name pairs to play")
    evaluation: EvaluationSettings = Field(default_factory=EvaluationSettings)
    policy: MasterPolicyConfig = Field(default_factory=MasterPolicyConfig)
    seed: int | None = Field(None, description="root seed of every game (default: derived from the pipeline)")

    @field_validator("variants", "held_out")
    @classmethod
    def _known_variants(cls, family: HeldOutChoice) -> HeldOutChoice:
        if not isinstance(family, HeldOutDraw):
            variant_family(family)  # unknown names and bad counts fail here, naming the known ones
        return family

    @field_validator("scripted_followers")
    @classmethod
    def _known_followers(cls, names: list[str]) -> list[str]:
        from ctma.roles.scripted import scripted_follower_ids

        known = scripted_follower_ids()
        unknown = [name for name in names if name not in known]
        if unknown:
            raise ValueError(f"unknown scripted followers {unknown}; known: {', '.join(known)}")
        return names

    def scored_by(self, success: str = CROSSED) -> Objective:
        """The score it optimises: ``evaluation.score`` (the payoff tables' and the master policy's targets);
        ``success`` is the Crossing's metric name either way."""
        return self.evaluation.objective()

    def candidates(self, lesson: StrategistLesson, trials: MemberTrials | None = None) -> CandidateSetConfig:
        """The candidate set: the lesson's leaders and followers, the scripted followers and the pairs; the
        candidates that choose members by trials take them from ``trials`` (:func:`member_trials`; without,
        every agent acts as itself). Plays nothing.

        Raises:
            ConfigError: If a pair names no candidate (naming the known ones).
        """
        trials = trials or {}
        scripted = [FollowerCandidate(name=name, id=name) for name in self.scripted_followers]
        split = [candidate.follower_candidate(lesson.followers) for candidate in self.split_followers]
        handoff = [
            candidate.follower_candidate(
                lesson.followers, _trials_of(trials, candidate.name, HandoffTrials), lesson.message
            )
            for candidate in self.handoff_followers
        ]
        cloned = [
            candidate.follower_candidate(
                lesson.followers, lesson.num_agents, _trials_of(trials, candidate.name, CloneTrials), lesson.message
            )
            for candidate in self.clone_followers
        ]
        try:
            return CandidateSetConfig(
                leaders=list(lesson.leaders),
                followers=[*lesson.followers, *scripted, *split, *handoff, *cloned],
                pairs=self.pairs,
            )
        except ValidationError as error:
            problems = (e["msg"].removeprefix("Value error, ") for e in error.errors())
            raise ConfigError("; ".join(problems)) from None


def member_trials(
    settings: MasterPolicyTrainConfig, lesson: StrategistLesson, cache: TrialCache | None = None
) -> MemberTrials:
    """Play the member trials of ``settings``' candidates that choose members by trials (``clone_best`` handoff
    teams, clone teams) in their followers' own training sims (:mod:`ctma.roles.members`), on seeds derived from
    the lesson's (the strategist's) seed.

    The strategist's training step calls this once, before it builds its candidates; checking a lesson plays
    nothing. A candidate whose followers have not trained yet (a planned lesson) has no trials.

    Args:
        settings: The strategist's ``train:`` section.
        lesson: The strategist's lesson (its trained followers and seed).
        cache: Trials already played, kept by the caller (filled with the new ones); default: none kept.

    Returns:
        The trials by candidate name.
    """
    cache = {} if cache is None else cache
    runs = _trained_runs(lesson.followers)
    trained = {f.name for f in lesson.followers if f.params.get("run_dir")}
    played: MemberTrials = {}
    for handoff in settings.handoff_followers:
        if handoff.clone_best and {handoff.first, handoff.then} <= trained:
            key = handoff.trial_key(runs, lesson.seed)
            if key not in cache:
                cache[key] = _handoff_trials(*key)
            played[handoff.name] = cache[key]
    for clone in settings.clone_followers:
        if clone.of in trained:
            key = clone.trial_key(runs, lesson.seed)
            if key not in cache:
                cache[key] = _clone_trials(*key)
            played[clone.name] = cache[key]
    return played


def _handoff_trials(first_dir: str, then_dir: str, episodes: int, seed: int, temperature: float) -> HandoffTrials:
    """The follow scores of ``first``'s members, then the harvest scores of ``then``'s behind the best follower's
    clones (:mod:`ctma.roles.members`)."""
    from ctma.roles.assembled import TrainedRun
    from ctma.roles.members import best_member, follow_scores, harvest_scores

    follow = follow_scores(TrainedRun(run_dir=first_dir), episodes, seed, temperature)
    leading = TrainedRun(run_dir=first_dir, members=[best_member(follow)] * len(follow))
    return HandoffTrials(follow, harvest_scores(leading, TrainedRun(run_dir=then_dir), episodes, seed, temperature))


def _clone_trials(run_dir: str, metric: CloneMetric, episodes: int, seed: int, temperature: float) -> CloneTrials:
    """Each member's clone-team score in its team's training sim (:func:`ctma.roles.members.clone_scores`)."""
    from ctma.roles.assembled import TrainedRun
    from ctma.roles.members import clone_scores

    return CloneTrials(clone_scores(TrainedRun(run_dir=run_dir), metric, episodes, seed, temperature))


def _trials_of(trials: MemberTrials, name: str, kind: type[_Trials]) -> _Trials | None:
    """Candidate ``name``'s trials of ``kind`` (none if it has none, or trials of another kind)."""
    found = trials.get(name)
    return found if isinstance(found, kind) else None


def learn_master_policy(lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> LearnedStrategist:
    """:meth:`MasterPolicyStrategist.learn <ctma.games.crossing.strategist.strategists.MasterPolicyStrategist.learn>`:
    play every candidate pair on the training and held-out variants, fit the master policy, report."""
    return learned_strategist(*fit_master_policy(lesson, settings))


def fit_master_policy(lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> tuple[Any, StrategistReport]:
    """The fitted master-policy strategist of a pipeline's lesson and its held-out report: the candidates'
    member trials (:func:`member_trials`) played first, once."""
    candidates = settings.candidates(lesson, member_trials(settings, lesson))
    train_variants = _training_variants(lesson, settings)
    test_variants = held_out_variants(lesson, settings)
    pairs = len(candidates.pair_list())
    if lesson.message is not None:
        lesson.message(
            f"strategist: {pairs} pairs x {len(train_variants)} training + {len(test_variants)} held-out variants"
        )
    games = (len(train_variants) + len(test_variants)) * pairs
    played = iter(range(1, games + 1))

    def on_game(variant: str, pair: str, result: dict[str, Any]) -> None:
        if lesson.progress is not None:
            lesson.progress(next(played), games, "variant x pair games", f"{variant}: {pair}")

    config = StrategistTrainConfig(
        evaluation=settings.evaluation,
        policy=settings.policy,
        seed=lesson.seed if settings.seed is None else settings.seed,
        held_out_episodes=settings.held_out.episodes if isinstance(settings.held_out, HeldOutDraw) else None,
    )
    return train_strategist(train_variants, test_variants, candidates, config, on_game)


def held_out_variants(lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> list[Variant]:
    """The held-out variants of ``settings``, as the training uses them: a fresh draw (:func:`draw_held_out`,
    skipping the actual game's map and the training variants'), or a count drawn from the lesson's seed, or
    the named ones.

    Raises:
        ConfigError: If the family is not held out (:func:`check_held_out`).
    """
    check_held_out(lesson, settings)
    held_out = settings.held_out
    if isinstance(held_out, HeldOutDraw):
        train = _training_variants(lesson, settings)
        return draw_held_out(held_out, [*_game_maps(lesson), *(v.map_text for v in train)])
    return _counted_or_named(lesson, settings, held_out)


def check_held_out(lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> None:
    """Refuse, in one line, a held-out family that is not held out: a fresh draw (:class:`HeldOutDraw`) whose
    seed the training variants are drawn from, or a count or list of names holding the actual game's map or a
    training variant's map (the line names each such variant, why, and what is allowed). A draw is not drawn
    here (:func:`draw_held_out` skips those maps); a count or names are built, which draws no episode.

    Raises:
        ConfigError: For a family that is not held out.
    """
    held_out = settings.held_out
    if isinstance(held_out, HeldOutDraw):
        if isinstance(settings.variants, int) and held_out.seed == _variant_seed(lesson, settings):
            whose = "" if "held_out" in settings.model_fields_set else " (the default held-out draw's)"
            raise ConfigError(
                f"held_out.seed {held_out.seed}{whose} is the seed the training variants are drawn from; draw the "
                "held-out ones from a seed used nowhere else (held_out: {draw: N, seed: S})"
            )
        return
    seen = _seen_before(lesson, settings, _counted_or_named(lesson, settings, held_out))
    if seen:
        family = "a held-out family drawn by count" if isinstance(held_out, int) else "a named held-out family"
        raise ConfigError(
            f"held_out: {'; '.join(seen)}; {family} may hold neither the actual game's map nor a "
            "training variant's: name other variants, or draw fresh ones with {draw: N, seed: S} (those maps "
            "skipped)"
        )


def _seen_before(lesson: StrategistLesson, settings: MasterPolicyTrainConfig, held: Sequence[Variant]) -> list[str]:
    """Each variant of ``held`` whose map is the actual game's or a training variant's, with why, in words."""
    game = set(_game_maps(lesson))
    train: dict[str, list[str]] = {}
    for variant in _training_variants(lesson, settings):
        train.setdefault(variant.map_text, []).append(variant.name)
    seen = []
    for variant in held:
        why = ["the actual game's map"] if variant.map_text in game else []
        same = train.get(variant.map_text, [])
        if variant.name in same:
            why.append("a training variant")
        elif same:
            why.append(f"the map of training variant {', '.join(same)}")
        if why:
            seen.append(f"{variant.name} is {' and '.join(why)}")
    return seen


def _counted_or_named(
    lesson: StrategistLesson, settings: MasterPolicyTrainConfig, family: VariantChoice
) -> list[Variant]:
    """A held-out family given as a count (drawn from the lesson's held-out seed) or as names."""
    return variant_family(family, seed=derive_seed(_variant_seed(lesson, settings), "held-out"))


def _training_variants(lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> list[Variant]:
    """The training variants of ``settings``, as the training draws or names them."""
    return variant_family(settings.variants, seed=_variant_seed(lesson, settings))


def _game_maps(lesson: StrategistLesson) -> list[str]:
    """The actual game's map text (none for a game without a grid map)."""
    grid = getattr(lesson.game, "grid", None)
    return [grid.to_text()] if grid is not None else []


def _variant_seed(lesson: StrategistLesson, settings: MasterPolicyTrainConfig) -> int:
    """The seed drawn variants come from: ``settings.variant_seed``, else the pipeline's root seed."""
    return lesson.root_seed if settings.variant_seed is None else settings.variant_seed


def learned_strategist(strategist: Any, report: StrategistReport) -> LearnedStrategist:
    """What a pipeline's step 4 keeps of a trained strategist: the role, the summary and its report."""
    return LearnedStrategist(
        strategist=strategist,
        summary=StrategistSummary(
            held_out_ratio=report.ratio,
            best_fixed=report.best_fixed,
            best_fixed_ratio=report.best_fixed_ratio,
            master_policy_ratio=report.master_policy_ratio,
        ),
        report_json=report.to_json(),
        report_markdown=report.to_markdown(),
    )
