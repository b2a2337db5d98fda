"""The closed-loop, learned leader: :class:`FeedbackLeader` (``"feedback"``).

Each step it counts the followers in or near its zone (what a drone above the zone sees) and advances the zone
along its route to the goal only when enough of them are with it. Its few parameters (advance threshold, cells
per advance, minimum dwell, patience, perception radius, where it starts, the route's bend) are learned by
:func:`~ctma.roles.leaders.training.train_feedback_leader`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ctma.config import ConfigError, StrictModel, build, coerce
from ctma.eval.leader import FollowerSource, evaluate_leader, followers_with_zone, rollout_leader
from ctma.learn.cem import CEMGeneration, cross_entropy_search
from ctma.roles.base import register_role
from ctma.roles.leaders.base import LeaderBase
from ctma.roles.leaders.cem_settings import CEMConfig, FeedbackTrainConfig
from ctma.roles.leaders.feedback_config import INTEGER_PARAMS, FeedbackLeaderConfig
from ctma.roles.leaders.leader_sim import leader_sim
from ctma.roles.trainable import LeaderLesson, LeaderTraining, LearnedLeader
from ctma.seeding import derive_seed, numpy_rng
from ctma.sims.paths import Cell, plan_path
from ctma.sims.protocol import Zone

_NO_ZONE = np.zeros(4, dtype=np.int64)  # a zone row (x, y, w, h) with w = 0 means "no zone"


@dataclass
class _FeedbackState:
    """Per-env state of a batch of feedback-leader episodes."""

    paths: np.ndarray  # (E, L, 2) corners, padded with the goal
    last: np.ndarray  # (E,) index of the goal in each path
    index: np.ndarray  # (E,) current position along the path
    dwell: np.ndarray  # (E,) steps spent at the current position
    at_goal: np.ndarray  # (E,) steps spent at the goal
    arrival: np.ndarray  # (E,) frame the goal was reached, -1 before


@register_role("leader", "feedback", description="closed loop: advances toward the goal when followers keep up")
class FeedbackLeader(LeaderBase):
    """A closed-loop leader that waits for its followers.

    Each frame, from the previous step's events, it counts the followers inside its zone or within
    ``near_radius`` cells of it. After at least ``min_dwell`` steps at a position it advances
    ``cells_per_advance`` cells along its path to the goal when that count reaches ``advance_fraction`` of the
    team, or after ``max_wait`` steps in any case (a leader that waits forever for a lost follower loses the
    whole team's time). The path runs from the spawn's zone through a bend point (``via_u``, ``via_v``:
    fractions of the start-to-goal offset along x and y; 0.5/0.5 is straight, 1/0 along x first, 0/1 along y
    first) to the goal, around walls.

    A *population* leader plays a different parameter set in each block of envs (:meth:`population`); that is
    how the cross-entropy method evaluates a whole generation in one batched rollout.
    """

    Config = FeedbackLeaderConfig
    closed_loop = True
    TrainConfig = FeedbackTrainConfig  # trainable (ctma.roles.trainable): the pipeline's step 3 calls learn()

    def learn(self, lesson: LeaderLesson, settings: FeedbackTrainConfig) -> LearnedLeader:
        """Learn this leader's parameters in ``lesson.sim`` by the cross-entropy method
        (:func:`learn_feedback_leader`)."""
        return learn_feedback_leader(lesson, self._keep_configured(settings))

    def _keep_configured(self, settings: FeedbackTrainConfig) -> FeedbackTrainConfig:
        """``settings`` with this leader's configured fields that the search does not learn (its zone
        ``size``, ``start``, ``final_dwell``...) held fixed, so the learned parameters keep them.

        Without this the search builds every candidate from the model's defaults and the learned params
        would silently reset e.g. a 3x3 zone to 5x5. The goal stays the lesson's; fields the section fixes
        itself win over the leader's.
        """
        configured = self.config.model_fields_set - set(settings.bounds) - {"goal"} - set(settings.fixed)
        if not configured:
            return settings
        kept = self.config.model_dump(mode="json", include=configured)
        return settings.model_copy(update={"fixed": {**kept, **settings.fixed}})

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.members: list[FeedbackLeaderConfig] = [self.config]  # type: ignore[list-item]
        self._state: _FeedbackState | None = None

    @classmethod
    def population(cls, members: Sequence[FeedbackLeaderConfig | Mapping[str, Any]]) -> FeedbackLeader:
        """A leader whose envs are split into ``len(members)`` equal blocks, block m playing ``members[m]``.

        ``reset`` then needs a multiple of ``len(members)`` envs (the repeats of each member are consecutive).
        """
        if len(members) == 0:
            raise ConfigError("a population needs at least one member")
        configs = [coerce(FeedbackLeaderConfig, m, what="a population member") for m in members]
        leader = cls(configs[0])
        leader.members = configs
        return leader

    def _per_env(self, name: str) -> np.ndarray:
        """A parameter as an (E,) array over the envs (members repeated over their blocks)."""
        repeats = self.num_envs // len(self.members)
        values = [getattr(m, name) for m in self.members]
        return np.repeat(np.asarray(values), repeats)

    def _member_path(self, member: FeedbackLeaderConfig) -> list[Cell]:
        assert self.leader_map is not None
        size = tuple(member.size)
        goal = self.leader_map.fit_corner(member.goal if member.goal is not None else self.goal_corner(), size)
        start = (
            self.leader_map.fit_corner(member.start, size)
            if member.start is not None
            else self.leader_map.spawn_corner(size)
        )
        via = (
            int(round(start[0] + member.via_u * (goal[0] - start[0]))),
            int(round(start[1] + member.via_v * (goal[1] - start[1]))),
        )
        return plan_path(start, goal, self.leader_map, size, via=[via])

    def begin_episodes(self) -> None:
        """Plan each member's path and start every env at its ``start_cells``."""
        if self.num_envs % len(self.members):
            raise ValueError(
                f"a population of {len(self.members)} leaders needs a multiple of {len(self.members)} envs, "
                f"got {self.num_envs}"
            )
        cache: dict[str, list[Cell]] = {}
        paths = []
        for member in self.members:
            key = member.model_dump_json(include={"goal", "start", "via_u", "via_v", "size"})
            if key not in cache:
                cache[key] = self._member_path(member)
            paths.append(cache[key])
        longest = max(len(p) for p in paths)
        padded = np.array([p + [p[-1]] * (longest - len(p)) for p in paths], dtype=np.int64)
        repeats = self.num_envs // len(self.members)
        last = np.repeat([len(p) - 1 for p in paths], repeats)
        start = np.minimum(self._per_env("start_cells"), last)
        E = self.num_envs
        self._state = _FeedbackState(
            paths=np.repeat(padded, repeats, axis=0),
            last=last,
            index=start.astype(np.int64),
            dwell=np.zeros(E, dtype=np.int64),
            at_goal=np.zeros(E, dtype=np.int64),
            arrival=np.where(start == last, 0, -1).astype(np.int64),
        )
        self._params = {
            name: self._per_env(name)
            for name in ("advance_fraction", "cells_per_advance", "min_dwell", "max_wait", "near_radius")
        }
        final = [m.final_dwell if m.final_dwell is not None else -1 for m in self.members]
        self._params["final_dwell"] = np.repeat(final, repeats)
        self._sizes = np.repeat(np.array([m.size for m in self.members], dtype=np.int64), repeats, axis=0)

    def _rects(self) -> np.ndarray:
        state = self._state
        assert state is not None
        corners = state.paths[np.arange(self.num_envs), state.index]
        rects = np.concatenate([corners, self._sizes], axis=1)
        final = self._params["final_dwell"]
        lifted = (final >= 0) & (state.at_goal >= final) & (state.index == state.last)
        rects[lifted] = _NO_ZONE
        return rects

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """Advance each env's zone along its path when enough followers are with it (or patience ran out)."""
        state = self._state
        assert state is not None
        if frame == 0:
            return self._rects()
        p = self._params
        reached = state.index == state.last
        state.at_goal += reached
        state.dwell += 1
        if events is not None:
            with_zone = followers_with_zone(self._rects(), events, p["near_radius"])
            num_agents = np.asarray(getattr(events, "position", events)).shape[1]
            enough = with_zone >= p["advance_fraction"] * num_agents - 1e-9
        else:  # nothing perceived: only patience can move the zone
            enough = np.zeros(self.num_envs, dtype=bool)
        advance = ~reached & (state.dwell >= p["min_dwell"]) & (enough | (state.dwell >= p["max_wait"]))
        state.index = np.where(advance, np.minimum(state.index + p["cells_per_advance"], state.last), state.index)
        state.dwell[advance] = 0
        state.arrival = np.where((state.arrival < 0) & (state.index == state.last), frame, state.arrival)
        return self._rects()

    @property
    def arrival_frames(self) -> np.ndarray:
        """Int (E,): the frame each env's zone reached the goal, -1 where it has not (yet)."""
        return np.full(self.num_envs, -1) if self._state is None else self._state.arrival.copy()

    def path(self, member: int = 0) -> list[Cell]:
        """The path (zone corners) of a member, planned on the map known at the last :meth:`reset`.

        Raises:
            RuntimeError: Before :meth:`reset`.
        """
        if self.leader_map is None:
            raise RuntimeError(f"{type(self).__name__}.path() needs the map: call reset(...) first")
        return self._member_path(self.members[member])

    def state_dict(self) -> dict[str, Any]:
        """The base state, plus every member's config for a population."""
        data = super().state_dict()
        if len(self.members) > 1:
            data["members"] = [m.model_dump(mode="json") for m in self.members]
        return data

    @classmethod
    def from_state(cls, data: Mapping[str, Any]) -> FeedbackLeader:
        """A leader, or a population when the state lists ``members``."""
        if "members" in data:
            return cls.population(list(data["members"]))
        return cls(dict(data.get("config", {})))


# ---------------------------------------------------------------------- learning by the cross-entropy method


@dataclass
class CEMResult:
    """What :func:`train_feedback_leader` learned.

    Attributes:
        config: The learned leader's parameters (the final mean of the search, rounded).
        history: One dict per generation: ``generation``, ``mean_score`` (over the population),
            ``elite_score``, ``best_score``, ``mean_candidate_score`` (the current mean's, when included),
            ``mean`` and ``std``.
        initial_score: Mean score of the first generation's population (the starting point).
        final_score: Mean score of the learned parameters over ``final_episodes`` episodes.
        final_eval: :func:`evaluate_leader`'s dict for the learned parameters.
        goal: The goal corner trained toward.
        seed: The root seed.
    """

    config: FeedbackLeaderConfig
    history: list[dict[str, Any]]
    initial_score: float
    final_score: float
    final_eval: dict[str, Any]
    goal: Cell
    seed: int
    names: list[str] = field(default_factory=list)

    def leader(self) -> FeedbackLeader:
        """The learned :class:`FeedbackLeader`."""
        return FeedbackLeader(self.config)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "config": self.config.model_dump(mode="json"),
            "history": self.history,
            "initial_score": self.initial_score,
            "final_score": self.final_score,
            "final_eval": self.final_eval,
            "goal": list(self.goal),
            "seed": self.seed,
            "names": list(self.names),
        }


def _vector_to_config(
    vector: np.ndarray, names: Sequence[str], fixed: Mapping[str, Any], goal: Cell
) -> FeedbackLeaderConfig:
    values: dict[str, Any] = {"goal": goal, **fixed}
    for name, value in zip(names, vector, strict=True):
        values[name] = int(round(float(value))) if name in INTEGER_PARAMS else float(value)
    return build(FeedbackLeaderConfig, values)


def train_feedback_leader(
    sim: Any,
    follower: FollowerSource,
    config: CEMConfig | Mapping[str, Any] | None = None,
    *,
    goal: Cell | None = None,
    crossed_region: Zone | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
) -> CEMResult:
    """Learn a :class:`FeedbackLeader` in a leader sim with the followers frozen, by the cross-entropy method.

    Args:
        sim: The leader sim: a :class:`SimSpec` (its config and goal) or a game config.
        follower: The frozen followers: an actor or a factory ``factory(num_envs, seed)`` (preferred: a fresh,
            seeded actor per generation makes the result independent of anything run before).
        config: The search (:class:`CEMConfig`).
        goal: The goal corner (default: the sim's goal zone).
        crossed_region: Where eating counts as crossing (default: the goal zone).
        callback: Called with each generation's history entry.

    Returns:
        The :class:`CEMResult`; the same inputs and seed give the same result.
    """
    config = coerce(CEMConfig, config, what="the leader's search config")
    env_config, corner, region = leader_sim(sim, goal, crossed_region)
    steps = config.steps or env_config.episode_length
    names = list(config.bounds)
    low = np.array([config.bounds[n][0] for n in names], dtype=np.float64)
    high = np.array([config.bounds[n][1] for n in names], dtype=np.float64)
    initial_mean = np.array(
        [config.initial.get(n, (lo + hi) / 2) for n, lo, hi in zip(names, low, high, strict=True)],
        dtype=np.float64,
    )
    repeats = config.episodes_per_candidate
    history: list[dict[str, Any]] = []
    starting: list[float] = []

    def score(generation: int, samples: np.ndarray) -> np.ndarray:
        members = [_vector_to_config(v, names, config.fixed, corner) for v in samples]
        rollout = rollout_leader(
            FeedbackLeader.population(members),
            follower,
            env_config,
            config.population * repeats,
            steps,
            region,
            seed=derive_seed(config.seed, "cem", "generation", generation),
        )
        return config.score.per_env(rollout).reshape(config.population, repeats).mean(axis=1)

    def record(step: CEMGeneration) -> None:
        scores = step.scores
        if step.generation == 0:
            # The starting point: the population drawn around the initial mean (the mean itself excluded).
            starting.append(
                float(scores[1:].mean() if config.include_mean and config.population > 1 else scores.mean())
            )
        entry = {
            "generation": step.generation,
            "mean_score": float(scores.mean()),
            "elite_score": float(step.elite_scores.mean()),
            "best_score": float(scores[step.order[0]]),
            "mean_candidate_score": float(scores[0]) if config.include_mean else None,
            "mean": dict(zip(names, step.mean.round(4).tolist(), strict=True)),
            "std": dict(zip(names, step.std.round(4).tolist(), strict=True)),
        }
        history.append(entry)
        if callback is not None:
            callback(entry)

    mean = cross_entropy_search(
        score,
        low,
        high,
        initial_mean,
        numpy_rng(config.seed, "cem", "sampling"),
        generations=config.generations,
        population=config.population,
        elite_fraction=config.elite_fraction,
        smoothing=config.smoothing,
        init_std=config.init_std,
        min_std=config.min_std,
        include_mean=config.include_mean,
        on_generation=record,
    )
    initial_score = starting[0] if starting else math.nan
    learned = _vector_to_config(mean, names, config.fixed, corner)
    final_eval = evaluate_leader(
        FeedbackLeader(learned),
        follower,
        env_config,
        config.final_episodes,
        steps,
        region,
        seed=derive_seed(config.seed, "cem", "final"),
        score=config.score,
    )
    return CEMResult(
        config=learned,
        history=history,
        initial_score=initial_score,
        final_score=float(final_eval["score_mean"]),
        final_eval=final_eval,
        goal=corner,
        seed=config.seed,
        names=names,
    )


def learn_feedback_leader(lesson: LeaderLesson, settings: FeedbackTrainConfig) -> LearnedLeader:
    """:meth:`FeedbackLeader.learn <ctma.roles.leaders.feedback.FeedbackLeader.learn>`: the cross-entropy
    method in the lesson's sim with its frozen followers, seeded with the lesson's seed unless ``settings``
    sets one."""
    search = settings.search(lesson.seed)

    def on_generation(entry: dict[str, Any]) -> None:
        if lesson.progress is not None:
            lesson.progress(
                int(entry["generation"]) + 1, search.generations, "generations", f"best score {entry['best_score']:.2f}"
            )

    learned = train_feedback_leader(lesson.sim, lesson.followers, search, callback=on_generation)
    return LearnedLeader(
        params={k: v for k, v in learned.config.model_dump(mode="json").items() if k != "goal"},
        training=LeaderTraining(
            method="CEM",
            initial_score=learned.initial_score,
            final_score=learned.final_score,
            generations=len(learned.history),
            history=[{k: h[k] for k in ("generation", "mean_score", "best_score")} for h in learned.history],
        ),
    )
