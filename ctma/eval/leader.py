"""Leader evaluation: one batch of leader episodes (:func:`rollout_leader`), the score of an episode
(:class:`LeaderScore`) and the game's success metric (the Crossing's: agents crossed) and food per agent with
confidence intervals (:func:`evaluate_leader`).

A leader (a :class:`~ctma.roles.base.Leader`: ``reset(problem, num_envs=, seed=, env_config=)`` and
``zone_array(frame, events)``) moves each env's target zone; a follower actor moves the team; the episodes run
in the one loop, :func:`ctma.eval.episodes.play_episodes`. The zone rows a leader returns are int (E, 4)
arrays ``(x, y, w, h)``, ``w = 0`` meaning no zone (:func:`~ctma.sims.protocol.zone_of_row`). This module
imports nothing of the roles at run time, so that every leader module can build on it.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from pydantic import Field

from ctma.config import StrictModel
from ctma.eval.episodes import EpisodeStep, ZoneLeader, play_episodes
from ctma.eval.metrics import GAME_REGION, EpisodeMetrics, RegionChoice, game_metric, mean_ci
from ctma.eval.protocol import game_config
from ctma.seeding import derive_seed
from ctma.sims.protocol import Actor, GameConfig, make_vec_sim, zone_of_row

FollowerFactory = Callable[[int, int], Actor]
"""``factory(num_envs, seed) -> actor``: a fresh follower actor for one batch of episodes."""
FollowerSource = Actor | FollowerFactory
"""An actor (its ``reset()`` is called, when it has one, before each batch) or a :data:`FollowerFactory`."""
StepHook = Callable[[Any, EpisodeStep], None]
"""``on_step(sim, step)``: watches a rollout's sim after each step (what the leader's metrics do not measure)."""


# ---------------------------------------------------------------------- zone rows and what a leader sees


def with_episode_length(config: Any, steps: int) -> Any:
    """A copy of a game config (a pydantic model) with ``episode_length = steps``, validated again."""
    return type(config)(**{**config.model_dump(), "episode_length": int(steps)})


def followers_with_zone(rects: np.ndarray, events: Any, radius: int | np.ndarray = 0) -> np.ndarray:
    """How many followers each env's leader sees with its zone: inside it or within ``radius`` cells of it.

    Args:
        rects: Int (E, 4) zones (x, y, w, h); w = 0 means no zone (then nobody counts).
        events: The last step's events (:class:`~ctma.sims.protocol.SimEvents`: ``position`` (E, N, 2), (-1, -1)
            while out), or an (E, N, 2) array of positions.
        radius: Chebyshev distance from the zone rectangle that still counts (one value or one per env).

    Returns:
        Int (E,) counts.
    """
    positions = np.asarray(getattr(events, "position", events))
    in_zone = getattr(events, "in_target_zone", None)
    if positions.ndim != 3 or positions.shape[-1] != 2 or positions.shape[0] != len(rects):
        raise ValueError(f"expected follower positions (E={len(rects)}, N, 2), got shape {positions.shape}")
    x, y = positions[..., 0], positions[..., 1]
    alive = (x >= 0) & (y >= 0)
    x0, y0, w, h = (rects[:, k, None] for k in range(4))
    dx = np.maximum(np.maximum(x0 - x, x - (x0 + w - 1)), 0)
    dy = np.maximum(np.maximum(y0 - y, y - (y0 + h - 1)), 0)
    radius = np.broadcast_to(np.asarray(radius), (len(rects),))[:, None]
    near = alive & (np.maximum(dx, dy) <= radius) & (w > 0)
    if in_zone is not None:
        near |= np.asarray(in_zone, dtype=bool) & (w > 0)
    return near.sum(axis=1)


# ---------------------------------------------------------------------- rollouts and scores


@dataclass
class LeaderRollout:
    """Per-env results of one batch of leader episodes.

    Attributes:
        crossed: (E,) the game's success metric per episode (the Crossing's: agents that ate inside the crossed
            region; a summed metric: its sum over steps and agents).
        apples_per_agent: Float (E,) apples eaten per agent.
        first_crossing: Float (E,) the step at which the first agent crossed (NaN if none did).
        majority_crossing: Float (E,) the step at which more than half the team had crossed (NaN if never).
        with_zone: Float (E,) mean fraction of the team in or within one cell of the zone over the episode.
        steps: Steps per episode.
        num_agents: Agents per env.
    """

    crossed: np.ndarray
    apples_per_agent: np.ndarray
    first_crossing: np.ndarray
    majority_crossing: np.ndarray
    with_zone: np.ndarray
    steps: int
    num_agents: int


class LeaderScore(StrictModel):
    """One number per episode: ``crossed * agents crossed + apples_per_agent * apples per agent + speed * s``.

    ``s`` = 1 - (step at which the majority had crossed) / steps, 0 if the majority never crossed: a small
    reward for getting the team over early.
    """

    crossed: float = Field(1.0, description="weight of the agents crossed")
    apples_per_agent: float = Field(0.05, description="weight of the apples per agent")
    speed: float = Field(1.0, description="weight of the early-majority bonus (in [0, 1])")

    def per_env(self, rollout: LeaderRollout) -> np.ndarray:
        """Float (E,) scores."""
        speed = np.where(np.isnan(rollout.majority_crossing), 0.0, 1.0 - rollout.majority_crossing / rollout.steps)
        return self.crossed * rollout.crossed + self.apples_per_agent * rollout.apples_per_agent + self.speed * speed


def _is_factory(source: Any) -> bool:
    """True for a ``factory(num_envs, seed)``: two or more required positional parameters."""
    try:
        signature = inspect.signature(source)
    except (TypeError, ValueError):
        return False
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = [p for p in signature.parameters.values() if p.kind in positional and p.default is p.empty]
    return len(required) >= 2


def follower_for(source: FollowerSource, num_envs: int, seed: int) -> Actor:
    """The follower actor for one batch: ``source(num_envs, seed)`` for a factory, else the actor (reset)."""
    if _is_factory(source):
        factory = cast(FollowerFactory, source)
        return factory(num_envs, seed)
    reset = getattr(source, "reset", None)
    if callable(reset):
        reset()
    return source  # type: ignore[return-value]


def rollout_leader(
    leader: ZoneLeader,
    follower: FollowerSource,
    env_config: GameConfig,
    num_envs: int,
    steps: int | None = None,
    crossed_region: RegionChoice = GAME_REGION,
    seed: int = 0,
    problem: Any = None,
    on_step: StepHook | None = None,
) -> LeaderRollout:
    """Play ``num_envs`` episodes of ``steps`` steps in one batch: the leader moves each env's zone.

    Args:
        leader: The leader (reset here with ``num_envs``, ``env_config`` and ``problem``).
        follower: The follower actor or factory (:data:`FollowerSource`).
        env_config: The game (its ``episode_length`` is replaced by ``steps``).
        num_envs: Episodes played side by side.
        steps: Steps per episode (default ``env_config.episode_length``).
        crossed_region: The region of the game's success metric, when it counts inside one (the Crossing's:
            eating inside it counts as crossing); unset (:data:`~ctma.eval.metrics.GAME_REGION`): the game's own
            (the Crossing's: the paper's); ``None``: no rich region, nobody can cross.
        seed: Seeds the follower factory and the leader's own randomness.
        problem: Handed to the leader's reset (its goal), if given.
        on_step: Called after every step with the sim and the step (e.g.
            :meth:`ctma.games.crossing.harvest.HarvestMetrics.observe`).

    Returns:
        The :class:`LeaderRollout`.
    """
    steps = int(steps or env_config.episode_length)
    config = with_episode_length(env_config, steps)
    env = make_vec_sim(config, num_envs)
    leader.reset(problem, num_envs=num_envs, seed=derive_seed(seed, "leader"), env_config=config)
    actor = follower_for(follower, num_envs, derive_seed(seed, "follower"))
    N = config.num_agents
    # "crossed" is the game's success metric (the Crossing's: agents crossed in the region); None: none counts.
    metric = game_metric(config, crossed_region)
    region = ((0, 0), (1, 1)) if crossed_region is None else None if crossed_region is GAME_REGION else crossed_region
    metrics = EpisodeMetrics(num_envs, N, region, metric=metric)
    first = np.full(num_envs, np.nan)
    majority = np.full(num_envs, np.nan)
    with_zone = np.zeros(num_envs)

    def watch(step: EpisodeStep) -> None:
        nonlocal first, majority, with_zone
        events = step.result.events
        metrics.update(step.result.rewards, events)
        assert step.zones is not None  # the leader set them
        with_zone += followers_with_zone(step.zones, events, 1) / N
        if metric is not None:
            crossed = metrics.success()
            first = np.where(np.isnan(first) & (crossed > 0), step.frame + 1, first)
            if metric.latch:  # a majority of agents: a count of agents only
                majority = np.where(np.isnan(majority) & (crossed > N / 2), step.frame + 1, majority)
        if on_step is not None:
            on_step(env, step)

    play_episodes(env, actor, steps, zones=leader.zone_array, on_step=watch, actor_name="follower actor")
    crossed = metrics.success() if metric is not None else np.zeros(num_envs, dtype=np.int64)
    return LeaderRollout(
        crossed=crossed,
        apples_per_agent=metrics.apples_per_agent(),
        first_crossing=first,
        majority_crossing=majority,
        with_zone=with_zone / steps,
        steps=steps,
        num_agents=N,
    )


def evaluate_leader(
    leader: ZoneLeader,
    follower_actor: FollowerSource,
    env_config: GameConfig | Mapping[str, Any] | None = None,
    episodes: int = 30,
    steps: int | None = None,
    crossed_region: RegionChoice = GAME_REGION,
    seed: int = 0,
    *,
    problem: Any = None,
    score: LeaderScore | None = None,
    confidence: float = 0.95,
    on_step: StepHook | None = None,
) -> dict[str, Any]:
    """Evaluate a leader with a follower actor: all episodes as one batch.

    Args:
        leader: The leader; its goal comes from its config, an earlier ``reset(problem)``, or ``problem``.
        follower_actor: The follower actor, or a factory ``factory(num_envs, seed) -> actor``.
        env_config: The game: any game's config, a mapping of its fields (``sim: ID`` for another game than
            the default) or None (the default game's, the paper's).
        episodes: Episodes, played side by side.
        steps: Steps per episode (default: the env config's ``episode_length``).
        crossed_region: The region of the game's success metric, when it counts inside one (the Crossing's:
            eating inside it counts as crossing); unset: the game's own (the Crossing's: the paper's, map
            x >= 31); ``None`` when the game has no rich region (nobody crosses).
        seed: Seeds the follower factory and the leader's randomness.
        problem: The problem handed to the leader's reset.
        score: How to score an episode (default :class:`LeaderScore`).
        confidence: Level of the t confidence intervals.
        on_step: Called after every step with the sim and the step (:func:`rollout_leader`).

    Returns:
        ``crossed_mean``, ``crossed_ci``, ``apples_per_agent_mean``, ``apples_per_agent_ci``, ``score_mean``,
        ``score_ci``, ``first_crossing_mean`` (mean step of the first crossing over the episodes that had one,
        ``None`` if none), ``majority_crossing_mean`` (likewise for the majority), ``episodes_with_crossing``,
        ``with_zone_mean``, ``episodes``, ``steps``, and the per-episode lists ``crossed`` and
        ``apples_per_agent``. Intervals are half-widths (``None`` for a single episode).
    """
    game: GameConfig = game_config(env_config)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    rollout = rollout_leader(leader, follower_actor, game, episodes, steps, crossed_region, seed, problem, on_step)
    scores = (score or LeaderScore()).per_env(rollout)

    def ci(values: np.ndarray) -> tuple[float, float | None]:
        mean, half = mean_ci(values, confidence)
        return mean, None if math.isnan(half) else half

    def mean_or_none(values: np.ndarray) -> float | None:
        finite = values[~np.isnan(values)]
        return float(finite.mean()) if finite.size else None

    crossed_mean, crossed_ci = ci(rollout.crossed)
    apples_mean, apples_ci = ci(rollout.apples_per_agent)
    score_mean, score_ci = ci(scores)
    return {
        "crossed_mean": crossed_mean,
        "crossed_ci": crossed_ci,
        "apples_per_agent_mean": apples_mean,
        "apples_per_agent_ci": apples_ci,
        "score_mean": score_mean,
        "score_ci": score_ci,
        "first_crossing_mean": mean_or_none(rollout.first_crossing),
        "majority_crossing_mean": mean_or_none(rollout.majority_crossing),
        "episodes_with_crossing": int(np.sum(~np.isnan(rollout.first_crossing))),
        "with_zone_mean": float(rollout.with_zone.mean()),
        "episodes": int(episodes),
        "steps": int(rollout.steps),
        "crossed": rollout.crossed.tolist(),
        "apples_per_agent": rollout.apples_per_agent.tolist(),
    }


__all__ = [
    "FollowerFactory",
    "FollowerSource",
    "LeaderRollout",
    "LeaderScore",
    "StepHook",
    "evaluate_leader",
    "follower_for",
    "followers_with_zone",
    "rollout_leader",
    "with_episode_length",
    "zone_of_row",
]
