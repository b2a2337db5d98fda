"""Simulate, then pick: the game-free strategist ``"simulate"`` (:class:`SimulateStrategist`).

For every candidate (leader, follower) pair it plays episodes in the sims the scouts built (step 1's
:class:`~ctma.roles.world.SimSpec` list, handed over in the :class:`~ctma.roles.trainable.StrategistLesson`):
each sim's game is built through the registry (:func:`~ctma.sims.protocol.make_vec_sim`), the leader is reset
toward the sim's goal on the sim's map and moves the team's zone, the follower team plays. Each episode is
scored by two criteria read off the protocol's events:

* ``success`` — the game's own success metric (:func:`success_of`: :func:`ctma.sims.protocol.success_metric`
  of the sim's game; the Crossing's crossed counts the agents that ate inside the sim's goal zone);
* ``food`` — food eaten per agent (the protocol's ``ate`` events, summed over agents, over the team's size).

The pick is lexicographic in the configured ``objective`` (default ``[success, food]``: most success, then
most food among the pairs that tie on it), each criterion the mean over the episodes and the sims played;
pairs that tie on every criterion go to the first in candidate order. There is no weight to tune. The score may
instead be stated in the form every strategist shares (:mod:`ctma.roles.strategist.objective`), ``score:``
weights or a lexicographic list with caps, by the game's metric names (its success metric's, ``apples_per_agent``
or ``food``, and ``speed``: 1 - the step at which more than half the team had succeeded / the steps, else 0).

Every pair plays the same seeded episodes of a sim (common random numbers: the sim's, the leader's and the
follower's seeds derive from the strategist's seed and the sim's name only), so a difference in the table is
the pairs'. Example (a pipeline's strategist section)::

    strategist:
      id: simulate
      train: {sims: [leader], episodes: 8, steps: 300, objective: [success, food]}
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma.config import ConfigError, StrictModel
from ctma.eval.budget import budget_field
from ctma.eval.episodes import EpisodeStep, play_episodes
from ctma.eval.leader import with_episode_length
from ctma.roles.base import PolicyChoice, register_role
from ctma.roles.strategist.base import CandidateStrategist
from ctma.roles.strategist.candidates import (
    CandidateSetConfig,
    FollowerCandidate,
    LeaderCandidate,
    default_candidates,
    make_candidate_follower,
    make_candidate_leader,
    pair_name,
)
from ctma.roles.strategist.lesson import LessonCandidates
from ctma.roles.strategist.objective import FOOD, SPEED, LexicographicScore, Objective, objective_of
from ctma.roles.strategist.objective import Criterion as ObjectiveCriterion
from ctma.roles.trainable import LearnedStrategist, Progress, StrategistLesson, StrategistSummary
from ctma.roles.world import DEFAULT_WINDOW, Problem, SimSpec
from ctma.seeding import derive_seed
from ctma.sims.protocol import SuccessMetric, make_vec_sim, success_metric

Criterion = Literal["success", "food"]
"""What an episode is scored by: the game's success metric, or food eaten per agent."""

CRITERIA: dict[str, str] = {
    "success": "the game's success metric per episode (ctma.sims.protocol.success_metric of the sim's game)",
    "food": "food eaten per agent per episode (the protocol's `ate` events)",
}
"""The criteria an objective orders, each with what it measures."""

DEFAULT_OBJECTIVE: tuple[Criterion, ...] = ("success", "food")
"""Most success first, then most food."""


# ---------------------------------------------------------------------- what counts as success


def success_of(sim: SimSpec) -> SuccessMetric:
    """The success metric a sim's episodes are scored by: the one its game declares
    (:func:`ctma.sims.protocol.success_metric`), over the sim's goal zone where the game counts success inside a
    region the run names (the Crossing's crossed: the agents that ate inside the problem's zone); a game that
    declares none is scored by the protocol's food eaten."""
    return success_metric(sim.config, region=sim.goal_zone)


# ---------------------------------------------------------------------- settings


class SimulationSettings(StrictModel):
    """Which sims each pair plays, how long, and how the pairs are ranked."""

    sims: list[str] = Field(
        default_factory=lambda: ["leader"],
        min_length=1,
        description="the scouts' sims to play, by kind or name (default: the leader sim, the perceived map)",
    )
    episodes: int = budget_field("episodes", 8, "episodes per (sim, pair), one batch", at_most=10_000)
    steps: int | None = budget_field("steps", None, "steps per episode (default: each sim's episode_length)")
    objective: list[Criterion] = Field(
        default_factory=lambda: list(DEFAULT_OBJECTIVE),
        min_length=1,
        description="the criteria, most important first: the pick is lexicographic in them",
    )
    score: LexicographicScore | dict[str, float] | None = Field(
        None,
        union_mode="left_to_right",
        description="the objective in the shared form instead of `objective`: weights by the game's metric names, "
        "or {lexicographic: [{metric, at_least}, ...]} (ctma.roles.strategist.objective)",
    )

    @field_validator("objective")
    @classmethod
    def _once_each(cls, objective: list[Criterion]) -> list[Criterion]:
        if len(set(objective)) != len(objective):
            raise ValueError(f"objective names a criterion twice: {objective}; criteria: {', '.join(CRITERIA)}")
        return objective

    @model_validator(mode="after")
    def _one_objective(self) -> SimulationSettings:
        if self.score is not None and "objective" in self.model_fields_set:
            raise ValueError("give either `objective` (criteria) or `score` (the shared form), not both")
        return self

    def ranked_by(self, success: str = "success") -> Objective:
        """The objective the pairs are ranked by, with ``success`` the game's success metric's name: ``score``
        where given, else ``objective``'s criteria in order (``food``: food per agent).

        Raises:
            ConfigError: If ``score`` names a metric the game lacks (naming the allowed ones), in one line.
        """
        if self.score is not None:
            return objective_of(self.score, success)
        criteria = tuple(ObjectiveCriterion(metric=success if c == "success" else FOOD) for c in self.objective)
        return Objective(criteria=criteria, success=success)


class SimulateTrainConfig(LessonCandidates, SimulationSettings):
    """The simulate strategist's ``train:`` section: the pairs (the pipeline's leaders and followers, plus
    ``scripted_followers``; ``pairs`` picks some), the sims, episodes and objective, and the seed."""

    seed: int | None = Field(None, description="root seed of every episode (default: derived from the pipeline)")

    def scored_by(self, success: str = "success") -> Objective:
        """The score it picks by, ``success`` the game's success metric's name (:meth:`ranked_by`)."""
        return self.ranked_by(success)


class SimulateStrategistConfig(StrictModel):
    """A simulate strategist: how it perceives, its candidate pairs, how it simulates and (once it has
    simulated) its pick."""

    window: tuple[int, int] = Field(DEFAULT_WINDOW, description="favourability window (w, h)")
    near_spawn: int = Field(12, ge=0, description="cells around the spawn's zone that count as near it")
    candidates: CandidateSetConfig = Field(default_factory=default_candidates)
    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    seed: int = Field(0, description="root seed of the simulated episodes")
    pick: tuple[str, str] | None = Field(
        None, description="the (leader, follower) names its simulation picked (none: not simulated yet)"
    )

    @model_validator(mode="after")
    def _pick_is_a_pair(self) -> SimulateStrategistConfig:
        if self.pick is not None:
            names = [tuple(p) for p in self.candidates.pair_list()]
            if tuple(self.pick) not in names:
                raise ValueError(f"pick {list(self.pick)} is not a candidate pair; pairs: {[list(n) for n in names]}")
        return self


# ---------------------------------------------------------------------- the table


class SimulationTable(StrictModel):
    """Every candidate pair's mean criteria in every sim played.

    Attributes:
        sims: The sims' names (rows).
        pairs: The pairs' names ``"leader+follower"`` (columns).
        success: Mean success per episode (the game's metric), ``success[s][k]``.
        food: Mean food eaten per agent per episode.
        success_label: How the games' success metric is printed (``"agents crossed"``).
        episodes: Episodes per (sim, pair).
        steps: Steps per episode of each sim.
        seed: The root seed.
        speed: Mean early-majority bonus per episode, ``speed[s][k]`` (``None`` in tables made before it was
            measured).
        success_name: The games' success metric's name (``"crossed"``), which a ``score`` names it by.
    """

    sims: list[str]
    pairs: list[str]
    success: list[list[float]]
    food: list[list[float]]
    success_label: str
    episodes: int
    steps: list[int]
    seed: int
    speed: list[list[float]] | None = None
    success_name: str = "success"

    def criterion(self, name: str) -> np.ndarray:
        """Float (K,): a criterion's mean over the sims, per pair (``success``, ``food``, or ``speed``)."""
        values = {"success": self.success, "food": self.food, SPEED: self.speed}[name]
        if values is None:
            raise ConfigError(f"this table did not measure {name!r}")
        return np.asarray(values, dtype=np.float64).reshape(len(self.sims), len(self.pairs)).mean(axis=0)

    def values(self) -> dict[str, np.ndarray]:
        """The pairs' means over the sims by metric name (the success metric's own, ``apples_per_agent``,
        ``speed`` where measured): what an :class:`~ctma.roles.strategist.objective.Objective` compares."""
        found = {self.success_name: self.criterion("success"), FOOD: self.criterion("food")}
        if self.speed is not None:
            found[SPEED] = self.criterion(SPEED)
        return found

    def _objective(self, objective: Sequence[Criterion] | Objective) -> Objective:
        if isinstance(objective, Objective):
            return objective
        return SimulationSettings(objective=list(objective)).ranked_by(self.success_name)

    def ranking(self, objective: Sequence[Criterion] | Objective) -> list[int]:
        """Pair indices, best first: lexicographic in ``objective`` (criteria, or an
        :class:`~ctma.roles.strategist.objective.Objective`), ties kept in candidate order."""
        return self._objective(objective).ranking(self.values())

    def best(self, objective: Sequence[Criterion] | Objective) -> int:
        """The index of the pair the objective ranks first."""
        return self.ranking(objective)[0]

    def to_markdown(self, objective: Sequence[Criterion] | Objective, digits: int = 2) -> str:
        """The pairs ranked by ``objective``, their criteria over the sims, the pick in bold."""
        f = f"{{:.{digits}f}}"
        success, food = self.criterion("success"), self.criterion("food")
        ranked = self._objective(objective)
        order = self.ranking(ranked)
        lines = [
            "# Simulate-and-pick strategist",
            "",
            f"Every pair played {self.episodes} episodes in each of the sims {', '.join(self.sims)} "
            f"({', '.join(map(str, self.steps))} steps), seed {self.seed}. Success: {self.success_label}, "
            f"per episode; food: food eaten per agent per episode; both the mean over the sims. "
            f"Ranked by {ranked.describe({self.success_name: 'success', FOOD: 'food'})}.",
            "",
            "| rank | pair | success | food |",
            "|---:|---|---:|---:|",
        ]
        for rank, k in enumerate(order, start=1):
            name = f"**{self.pairs[k]}**" if rank == 1 else self.pairs[k]
            lines.append(f"| {rank} | {name} | {f.format(success[k])} | {f.format(food[k])} |")
        lines += ["", f"Picked: `{self.pairs[order[0]]}`."]
        return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- playing


def select_sims(sims: Sequence[SimSpec], wanted: Sequence[str]) -> list[SimSpec]:
    """The sims whose kind or name is in ``wanted``, in the scouts' order.

    Raises:
        ConfigError: If none is given, or none matches (naming the kinds and names there are), in one line.
    """
    if not sims:
        raise ConfigError("the simulate strategist has no sims to play: step 1 (the scouts) builds them")
    chosen = [s for s in sims if s.kind in wanted or s.name in wanted]
    if not chosen:
        kinds = sorted({s.kind for s in sims})
        raise ConfigError(
            f"sims {list(wanted)} match none of the scouts' sims; their kinds: {', '.join(kinds)}; "
            f"names: {', '.join(s.name for s in sims)}"
        )
    return chosen


def play_pair(
    sim: SimSpec,
    leader: LeaderCandidate,
    follower: FollowerCandidate,
    episodes: int,
    steps: int,
    seed: int,
    success: SuccessMetric | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Play ``episodes`` episodes of ``sim``'s game side by side, ``leader`` moving the zone toward the sim's
    goal, ``follower``'s team acting.

    Returns:
        Per episode: the success metric's value (float (E,); a latched metric's: the agents it held for) and
        the food eaten per agent (float (E,)). :func:`play_pair_speed` gives the speed too.
    """
    hits, food, _ = play_pair_speed(sim, leader, follower, episodes, steps, seed, success)
    return hits, food


def play_pair_speed(
    sim: SimSpec,
    leader: LeaderCandidate,
    follower: FollowerCandidate,
    episodes: int,
    steps: int,
    seed: int,
    success: SuccessMetric | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`play_pair`'s episodes, with each episode's speed: 1 - (the step at which more than half the team
    had succeeded at least once) / ``steps``, 0 if it never did."""
    success = success or success_of(sim)
    config = with_episode_length(sim.config, steps)
    grid = config.grid
    problem = Problem(goal=sim.goal, goal_zone=sim.goal_zone, map_size=(int(grid.width), int(grid.height)))
    made = make_candidate_leader(leader)
    made.reset(problem, num_envs=episodes, seed=derive_seed(seed, "leader"), env_config=config)
    actor = make_candidate_follower(follower, config, derive_seed(seed, "follower"))
    env = make_vec_sim(config, episodes)
    shape = (episodes, int(config.num_agents))
    hit = np.zeros(shape)
    ate = np.zeros(shape, dtype=np.int64)
    ever = np.zeros(shape, dtype=bool)
    majority = np.full(episodes, np.nan)
    taken = 0

    def watch(step: EpisodeStep) -> None:
        nonlocal hit, taken
        events = step.result.events
        hits = np.asarray(success.hits(events), dtype=np.float64).reshape(shape)
        hit = np.maximum(hit, hits != 0) if success.latch else hit + hits
        ate[:] += np.asarray(events.ate, dtype=bool).reshape(shape)
        taken += 1
        ever[:] |= hits != 0
        reached = np.isnan(majority) & (ever.sum(axis=1) * 2 > shape[1])
        majority[reached] = taken

    play_episodes(
        env,
        actor,
        steps,
        zones=made.zone_array,
        seed=derive_seed(seed, "sim"),
        on_step=watch,
        actor_name=f"follower {follower.name!r}",
    )
    speed = np.where(np.isnan(majority), 0.0, 1.0 - majority / steps)
    return hit.sum(axis=1), ate.sum(axis=1) / shape[1], speed


def simulate_pairs(
    sims: Sequence[SimSpec],
    candidates: CandidateSetConfig,
    settings: SimulationSettings | None = None,
    seed: int = 0,
    progress: Progress | None = None,
) -> SimulationTable:
    """Every candidate pair played in every sim (:func:`play_pair`), the criteria's means in a table.

    Args:
        sims: The sims to play (all of them: see :func:`select_sims` to choose some).
        candidates: The pairs.
        settings: Episodes and steps (default :class:`SimulationSettings`).
        seed: Root seed: each sim's episodes derive from it and the sim's name, the same for every pair.
        progress: Called with (games done, games, unit, status) after each (sim, pair).

    Raises:
        ConfigError: Without sims.
    """
    if not sims:
        raise ConfigError("simulate_pairs needs at least one sim")
    settings = settings or SimulationSettings()
    pairs = candidates.pair_list()
    success: list[list[float]] = []
    food: list[list[float]] = []
    speed: list[list[float]] = []
    steps: list[int] = []
    labels, names = set(), set()
    games, done = len(sims) * len(pairs), 0
    for sim in sims:
        length = settings.steps or sim.episode_length
        count = success_of(sim)
        labels.add(count.label)
        names.add(count.name)
        sim_seed = derive_seed(seed, "simulate", sim.name)
        row_success, row_food, row_speed = [], [], []
        for choice in pairs:
            hits, apples, fast = play_pair_speed(
                sim,
                candidates.leader(choice.leader_id),
                candidates.follower(choice.follower_id),
                settings.episodes,
                length,
                sim_seed,
                count,
            )
            row_success.append(float(hits.mean()))
            row_food.append(float(apples.mean()))
            row_speed.append(float(fast.mean()))
            done += 1
            if progress is not None:
                progress(done, games, "sim x pair games", f"{sim.name}: {pair_name(choice)}")
        success.append(row_success)
        food.append(row_food)
        speed.append(row_speed)
        steps.append(int(length))
    return SimulationTable(
        sims=[s.name for s in sims],
        pairs=[pair_name(c) for c in pairs],
        success=success,
        food=food,
        success_label="; ".join(sorted(labels)),
        episodes=settings.episodes,
        steps=steps,
        seed=seed,
        speed=speed,
        success_name=names.pop() if len(names) == 1 else "success",
    )


# ---------------------------------------------------------------------- the strategist


class SimulateReport(StrictModel):
    """What step 4 keeps of a simulation: the table, the objective and the pick."""

    table: SimulationTable
    objective: list[Criterion]
    picked: str
    ranking: list[str]
    score: str | None = Field(None, description="the objective in words, where `score` stated it")


@register_role("strategist", "simulate", description="plays every candidate pair in the scouts' sims, picks the best")
class SimulateStrategist(CandidateStrategist):
    """Picks the candidate pair that does best in the scouts' sims, by a lexicographic objective (see the
    module doc).

    In a pipeline, step 4 hands it the lesson (the pipeline's leaders and followers, the sims) and
    :meth:`learn` simulates and stores the pick; outside one, :meth:`simulate` and :meth:`picked` do the same
    on any sims. Before it has simulated it picks the first candidate pair.
    """

    Config = SimulateStrategistConfig  # type: ignore[assignment]  # its own fields, not the master policy's
    TrainConfig = SimulateTrainConfig
    config: SimulateStrategistConfig  # type: ignore[assignment]  # its own config, not the master policy's
    requires: ClassVar[frozenset[str]] = frozenset()  # the sim protocol only: its candidates declare their own
    report_name: ClassVar[str] = "the simulate-and-pick strategist"

    def simulate(self, sims: Sequence[SimSpec], progress: Progress | None = None) -> SimulationTable:
        """Every candidate pair played in the configured ones of ``sims`` (:func:`select_sims`).

        Raises:
            ConfigError: If no sim is configured to play.
        """
        chosen = select_sims(sims, self.config.simulation.sims)
        return simulate_pairs(chosen, self.config.candidates, self.config.simulation, self.config.seed, progress)

    def picked(self, table: SimulationTable) -> SimulateStrategist:
        """This strategist with the pair ``table`` ranks first by its objective as its pick.

        Raises:
            ConfigError: If the table's pairs are not this strategist's candidates.
        """
        expected = [pair_name(c) for c in self.pairs()]
        if table.pairs != expected:
            raise ConfigError(f"the table's pairs {table.pairs} differ from the candidates' {expected}")
        best = self.pairs()[table.best(self.config.simulation.ranked_by(table.success_name))]
        return type(self)(self.config.model_copy(update={"pick": (best.leader_id, best.follower_id)}))

    def choose(self, problem: Problem) -> PolicyChoice:
        """The pair its simulation picked (before it has simulated: the first candidate pair)."""
        if self.config.pick is None:
            return self.pairs()[0]
        return PolicyChoice(*self.config.pick)

    def check_lesson(self, lesson: StrategistLesson, settings: SimulateTrainConfig) -> None:
        """Raise :class:`ConfigError` if ``settings`` name pairs the lesson's candidates lack, or sims the
        lesson's scouts did not build (a lesson planned before step 1 has no sims to check yet)."""
        settings.candidates(lesson)
        if lesson.sims:
            select_sims(lesson.sims, settings.sims)
        if lesson.game is not None:
            settings.ranked_by(success_metric(lesson.game).name)  # a metric the game lacks, before step 1

    def learn(self, lesson: StrategistLesson, settings: SimulateTrainConfig) -> LearnedStrategist:
        """Play every pair of the lesson's candidates in the lesson's sims and keep the objective's best."""
        fields: dict[str, Any] = {
            **self.config.model_dump(exclude={"candidates", "simulation", "seed", "pick"}),
            "candidates": settings.candidates(lesson).model_dump(),
            "simulation": SimulationSettings.model_validate(
                settings.model_dump(include=set(SimulationSettings.model_fields))
            ).model_dump(),
            "seed": lesson.seed if settings.seed is None else settings.seed,
        }
        strategist = type(self)(fields)
        if lesson.message is not None:
            played = select_sims(lesson.sims, settings.sims)
            lesson.message(
                f"strategist: simulating {len(strategist.pairs())} pairs in {len(played)} sims "
                f"({', '.join(s.name for s in played)}), {settings.episodes} episodes each"
            )
        table = strategist.simulate(lesson.sims, lesson.progress)
        learned = strategist.picked(table)
        return learned_by_simulation(learned, table)

    def state_dict(self) -> dict[str, Any]:
        """JSON-able config, the pick included."""
        return {"id": self.id, "config": self.config.model_dump(mode="json")}


def learned_by_simulation(strategist: SimulateStrategist, table: SimulationTable) -> LearnedStrategist:
    """What step 4 keeps of a simulate strategist: the role with its pick, the summary and the report."""
    simulation = strategist.config.simulation
    objective = simulation.ranked_by(table.success_name)
    order = table.ranking(objective)
    report = SimulateReport(
        table=table,
        objective=list(simulation.objective),
        picked=table.pairs[order[0]],
        ranking=[table.pairs[k] for k in order],
        score=objective.describe() if simulation.score is not None else None,
    )
    return LearnedStrategist(
        strategist=strategist,
        summary=StrategistSummary(),  # not scored on held-out variants: its pick is step 4's choice
        report_json=json.dumps(report.model_dump(mode="json"), indent=2),
        report_markdown=table.to_markdown(objective),
    )


__all__ = [
    "CRITERIA",
    "Criterion",
    "SimulateReport",
    "SimulateStrategist",
    "SimulateStrategistConfig",
    "SimulateTrainConfig",
    "SimulationSettings",
    "SimulationTable",
    "learned_by_simulation",
    "play_pair",
    "play_pair_speed",
    "select_sims",
    "simulate_pairs",
    "success_of",
]
