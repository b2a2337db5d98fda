"""How leaders learn in a leader sim with the followers frozen (CTMA step 3).

* :func:`train_feedback_leader`: the cross-entropy method (:func:`ctma.learn.cem.cross_entropy_search`) over
  :class:`~ctma.roles.leaders.feedback.FeedbackLeader` parameters; one generation is one batched rollout, one
  env per candidate and repeat.
* :func:`train_drone_leader`: REINFORCE for the :class:`~ctma.roles.leaders.drone.DroneLeader`'s network.

:func:`learn_feedback_leader` and :func:`learn_drone_leader` are the two leaders' ``learn(lesson, settings)``
(:mod:`ctma.roles.trainable`): what the pipeline's step 3 calls.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ctma.config import ConfigError, build, coerce
from ctma.eval.leader import FollowerSource, evaluate_leader, rollout_leader
from ctma.games.crossing.config import CrossingConfig
from ctma.learn.cem import CEMGeneration, cross_entropy_search
from ctma.roles.leaders.base import LeaderMap
from ctma.roles.leaders.cem_settings import CEMConfig, FeedbackTrainConfig
from ctma.roles.leaders.drone import (
    NETWORK_FIELDS,
    DroneLeader,
    DroneLeaderConfig,
    DroneLeaderTrainConfig,
    DroneTrainConfig,
)
from ctma.roles.leaders.feedback import FeedbackLeader, FeedbackLeaderConfig
from ctma.roles.trainable import LeaderLesson, LeaderTraining, LearnedLeader
from ctma.roles.world import SimSpec
from ctma.seeding import derive_seed, numpy_rng
from ctma.sims.paths import Cell
from ctma.sims.protocol import Zone
from ctma.sims.zones import ZONE_SIZE

# ---------------------------------------------------------------------- CEM training

_INTEGER_PARAMS = {"cells_per_advance", "min_dwell", "max_wait", "near_radius", "start_cells", "final_dwell"}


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


def _leader_sim(
    sim: SimSpec | CrossingConfig | Mapping[str, Any], goal: Cell | None, crossed_region: Zone | None
) -> tuple[CrossingConfig, Cell, Zone]:
    """The env config, goal corner and crossed region of a leader sim."""
    if isinstance(sim, SimSpec):
        config = sim.config
        goal = goal if goal is not None else (sim.goal_zone[0] if sim.goal_zone is not None else sim.goal)
    elif isinstance(sim, (CrossingConfig, Mapping)):
        config = coerce(CrossingConfig, sim, what="a leader sim")
    else:
        raise ConfigError(
            f"a leader sim must be a SimSpec, a CrossingConfig or a mapping, got {type(sim).__name__}"
        )
    if goal is None:
        raise ConfigError("the leader sim has no goal: pass goal=(x, y) or a SimSpec with a goal")
    leader_map = LeaderMap.from_config(config)
    corner = leader_map.fit_corner(leader_map.check_cell(goal, "goal"), ZONE_SIZE)
    region = crossed_region if crossed_region is not None else (corner, ZONE_SIZE)
    return config, corner, region


def _vector_to_config(
    vector: np.ndarray, names: Sequence[str], fixed: Mapping[str, Any], goal: Cell
) -> FeedbackLeaderConfig:
    values: dict[str, Any] = {"goal": goal, **fixed}
    for name, value in zip(names, vector, strict=True):
        values[name] = int(round(float(value))) if name in _INTEGER_PARAMS else float(value)
    return build(FeedbackLeaderConfig, values)


def train_feedback_leader(
    sim: SimSpec | CrossingConfig | Mapping[str, Any],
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
    env_config, corner, region = _leader_sim(sim, goal, crossed_region)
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
            lesson.progress(int(entry["generation"]) + 1, search.generations, "generations",
                            f"best score {entry['best_score']:.2f}")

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


# ---------------------------------------------------------------------- REINFORCE training


@dataclass
class DroneTrainResult:
    """What :func:`train_drone_leader` learned: the leader's config (with weights) and the score history."""

    config: DroneLeaderConfig
    history: list[dict[str, Any]]
    final_eval: dict[str, Any]

    def leader(self, greedy: bool = False) -> DroneLeader:
        """The trained :class:`DroneLeader` (sampling, or greedy)."""
        return DroneLeader(self.config, greedy=greedy)


def train_drone_leader(
    sim: SimSpec | CrossingConfig | Mapping[str, Any],
    follower: FollowerSource,
    config: DroneTrainConfig | Mapping[str, Any] | None = None,
    *,
    goal: Cell | None = None,
    crossed_region: Zone | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
    leader: DroneLeaderConfig | Mapping[str, Any] | None = None,
) -> DroneTrainResult:
    """Train a :class:`DroneLeader` with REINFORCE in a leader sim with the followers frozen.

    Args:
        sim: The leader sim (:class:`SimSpec` or game config).
        follower: The frozen followers (actor or ``factory(num_envs, seed)``).
        config: :class:`DroneTrainConfig`.
        goal: Goal corner (default: the sim's goal zone).
        crossed_region: Where eating counts as crossing (default: the goal zone).
        callback: Called with each iteration's history entry.
        leader: The leader to start from (default: a fresh one): its other fields (start, size, perception
            radius, greedy) are kept in the result, its weights (if any) are where training starts; its goal
            is the sim's and its network fields are ``config``'s. It samples its actions while it learns.

    Raises:
        ConfigError: If the leader's weights do not fit ``config.hidden``.
    """
    config = coerce(DroneTrainConfig, config, what="the drone leader's training config")
    env_config, corner, region = _leader_sim(sim, goal, crossed_region)
    steps = config.steps or env_config.episode_length
    base = {} if leader is None else coerce(DroneLeaderConfig, leader, what="the drone leader").model_dump()
    network = {name: getattr(config, name) for name in NETWORK_FIELDS}
    try:
        learner = DroneLeader(
            {**base, "goal": corner, **network, "greedy": False},
            init_seed=derive_seed(config.seed, "drone", "init"),
        )
    except RuntimeError as error:  # load_state_dict: weights of another shape
        raise ConfigError(
            f"the drone leader's weights do not fit hidden={config.hidden}: {str(error).splitlines()[0]}"
        ) from None
    optimizer = torch.optim.Adam(learner.net.parameters(), lr=config.lr)
    history: list[dict[str, Any]] = []
    E = config.num_envs
    for iteration in range(config.iterations):
        learner.record = []
        rollout = rollout_leader(
            learner,
            follower,
            env_config,
            E,
            steps,
            region,
            seed=derive_seed(config.seed, "drone", "iteration", iteration),
        )
        returns = torch.tensor(config.score.per_env(rollout), dtype=torch.float32)
        records, learner.record = learner.record, None
        features = torch.stack([f for f, _ in records])  # (T, E, 3)
        actions = torch.stack([a for _, a in records])  # (T, E)
        if config.progress_reward > 0:
            returns = returns + config.progress_reward * _progress_with_team(
                features, config.progress_fraction, learner
            )
        advantage = (returns - returns.mean()) / (returns.std() + 1e-8)
        logits = learner.net(features) / config.temperature
        log_probs = torch.log_softmax(logits, dim=-1)
        chosen = log_probs.gather(-1, actions[..., None])[..., 0]  # (T, E)
        entropy = -(log_probs.exp() * log_probs).sum(-1).mean()
        loss = -(chosen.sum(0) * advantage).mean() - config.entropy_coef * entropy
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        entry = {
            "iteration": iteration,
            "score_mean": float(config.score.per_env(rollout).mean()),
            "crossed_mean": float(rollout.crossed.mean()),
            "entropy": float(entropy.detach()),
        }
        history.append(entry)
        if callback is not None:
            callback(entry)
    weights = {k: v.tolist() for k, v in learner.net.state_dict().items()}
    trained = build(DroneLeaderConfig, {**learner.config.model_dump(), **_kept_greedy(base), "weights": weights})
    final_eval = evaluate_leader(
        DroneLeader(trained),
        follower,
        env_config,
        config.final_episodes,
        steps,
        region,
        seed=derive_seed(config.seed, "drone", "final"),
        score=config.score,
    )
    return DroneTrainResult(config=trained, history=history, final_eval=final_eval)


def _kept_greedy(base: Mapping[str, Any]) -> dict[str, Any]:
    """The starting leader's ``greedy`` choice (it learns sampling; it plays as its config says)."""
    return {"greedy": base["greedy"]} if "greedy" in base else {}


def learn_drone_leader(
    leader: DroneLeader, lesson: LeaderLesson, settings: DroneLeaderTrainConfig
) -> LearnedLeader:
    """:meth:`DroneLeader.learn <ctma.roles.leaders.drone.DroneLeader.learn>`: REINFORCE in the lesson's sim with
    its frozen followers, starting from ``leader``'s config, seeded with the lesson's seed unless ``settings``
    sets one."""
    config = settings.reinforce(lesson.seed, leader.config)  # type: ignore[arg-type]

    def on_iteration(entry: dict[str, Any]) -> None:
        if lesson.progress is not None:
            lesson.progress(int(entry["iteration"]) + 1, config.iterations, "iterations",
                            f"score {entry['score_mean']:.2f}")

    trained = train_drone_leader(lesson.sim, lesson.followers, config, callback=on_iteration,
                                 leader=leader.config)  # type: ignore[arg-type]
    return LearnedLeader(
        params={k: v for k, v in trained.config.model_dump(mode="json").items() if k != "goal"},
        training=LeaderTraining(
            method="REINFORCE",
            initial_score=trained.history[0]["score_mean"],
            final_score=float(trained.final_eval["score_mean"]),
            generations=len(trained.history),
            history=[{k: h[k] for k in ("iteration", "score_mean", "crossed_mean")} for h in trained.history],
        ),
    )


def _progress_with_team(features: torch.Tensor, fraction: float, leader: DroneLeader) -> torch.Tensor:
    """Per env: cells of goal distance closed by decisions taken while enough of the team was with it."""
    assert leader.leader_map is not None
    scale = torch.tensor([leader.leader_map.width, leader.leader_map.height], dtype=torch.float32)
    distance = (features[..., :2] * scale).abs().sum(-1)  # (T, E) Manhattan cells to the goal
    progress = distance[:-1] - distance[1:]
    with_team = features[:-1, :, 2] >= fraction
    return (progress * with_team).sum(0)
