"""The drone leader (``"drone"``): a small MLP (:class:`DroneNet`) over the normalised delta to the goal and
the fraction of followers with the zone picks N/E/S/W/stay every few steps (trained by
:func:`~ctma.roles.leaders.training.train_drone_leader`, and by the pipeline's step 3 through
:meth:`DroneLeader.learn` when its entry has a ``train:`` section, a :class:`DroneLeaderTrainConfig`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from pydantic import Field

from ctma.config import ConfigError, StrictModel, build, coerce
from ctma.eval.leader import FollowerSource, LeaderScore, evaluate_leader, followers_with_zone, rollout_leader
from ctma.roles.base import register_role
from ctma.roles.leaders.base import LeaderBase, LeaderConfig
from ctma.roles.leaders.leader_sim import leader_sim
from ctma.roles.trainable import LeaderLesson, LeaderTrainConfig, LeaderTraining, LearnedLeader
from ctma.seeding import derive_seed, torch_generator
from ctma.sims.paths import Cell
from ctma.sims.protocol import Zone

DRONE_MOVES = np.array([(0, -1), (1, 0), (0, 1), (-1, 0), (0, 0)], dtype=np.int64)
"""The drone's actions: N, E, S, W (one cell each) and stay."""
DRONE_ACTION_NAMES = ("N", "E", "S", "W", "stay")


class DroneLeaderConfig(LeaderConfig):
    """The drone leader's network and how often it acts."""

    start: tuple[int, int] | None = Field(None, description="first zone corner (default: the spawn's)")
    hidden: int = Field(32, ge=1, le=1024, description="hidden units of the MLP")
    init_seed: int = Field(0, description="seed of the initial weights (when no weights are given)")
    decision_every: int = Field(5, ge=1, description="the drone moves at most once every this many steps")
    near_radius: int = Field(1, ge=0, le=20, description="followers this close to the zone count as with it")
    temperature: float = Field(1.0, gt=0.0, description="softmax temperature")
    greedy: bool = Field(False, description="take the most probable action instead of sampling")
    weights: dict[str, list[Any]] | None = Field(None, description="trained MLP parameters (nested lists)")


class DroneTrainConfig(StrictModel):
    """REINFORCE for the :class:`DroneLeader` in a leader sim.

    Each iteration plays ``num_envs`` episodes in one batch; each episode's return is its :class:`LeaderScore`
    plus ``progress_reward`` times the goal progress made while at least ``progress_fraction`` of the team was
    with the zone (dense shaping: move toward the goal, but only with the team). The advantage is the return
    minus the batch mean, over the batch std; the loss is the summed -log pi(a) * advantage minus an entropy
    bonus.
    """

    iterations: int = Field(30, ge=1, le=100_000)
    num_envs: int = Field(16, ge=2, le=4096)
    steps: int | None = Field(None, ge=1, description="steps per episode (default: the sim's)")
    lr: float = Field(1e-2, gt=0.0)
    entropy_coef: float = Field(0.01, ge=0.0)
    progress_reward: float = Field(0.1, ge=0.0, description="per cell of goal progress made with the team")
    progress_fraction: float = Field(0.5, ge=0.0, le=1.0)
    hidden: int = Field(32, ge=1, le=1024)
    decision_every: int = Field(5, ge=1)
    temperature: float = Field(1.0, gt=0.0)
    final_episodes: int = Field(8, ge=1)
    score: LeaderScore = Field(default_factory=LeaderScore)
    seed: int = 0


NETWORK_FIELDS = ("hidden", "decision_every", "temperature")
"""The fields a drone leader's config and its training config share: the network and how often it acts."""


class DroneLeaderTrainConfig(LeaderTrainConfig, DroneTrainConfig):
    """A ``drone`` leader's ``train:`` section: REINFORCE (:class:`DroneTrainConfig`), and which followers stay
    frozen. The network trained is the leader's own: ``hidden``, ``decision_every`` and ``temperature`` default
    to its config's."""

    hidden: int | None = Field(None, ge=1, le=1024, description="hidden units (default: the leader's)")  # type: ignore[assignment]
    decision_every: int | None = Field(  # type: ignore[assignment]
        None, ge=1, description="steps between the drone's moves (default: the leader's)"
    )
    temperature: float | None = Field(  # type: ignore[assignment]
        None, gt=0.0, description="softmax temperature (default: the leader's)"
    )
    seed: int | None = Field(  # type: ignore[assignment]
        None, description="root seed of the training (default: derived from the pipeline's seed and the leader)"
    )

    def reinforce(self, seed: int, leader: DroneLeaderConfig) -> DroneTrainConfig:
        """The :class:`DroneTrainConfig` of this section for ``leader``, seeded with ``seed`` unless the section
        sets one."""
        fields = self.model_dump(exclude={"follower", "seed", *NETWORK_FIELDS}, exclude_unset=True)
        network = {n: getattr(leader, n) if getattr(self, n) is None else getattr(self, n) for n in NETWORK_FIELDS}
        return DroneTrainConfig.model_validate({**fields, **network, "seed": seed if self.seed is None else self.seed})


class DroneNet(torch.nn.Module):
    """Linear(3 -> hidden) + ReLU + Linear(hidden -> 5): inputs (dx / width, dy / height, fraction with zone).

    Weights start as PyTorch's default U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn from ``seed`` (not the global
    RNG).
    """

    def __init__(self, hidden: int = 32, seed: int = 0) -> None:
        super().__init__()
        self.body = torch.nn.Sequential(torch.nn.Linear(3, hidden), torch.nn.ReLU(), torch.nn.Linear(hidden, 5))
        generator = torch_generator(seed, "drone-net")
        layers: tuple[torch.nn.Linear, ...] = (self.body[0], self.body[2])  # type: ignore[assignment]
        with torch.no_grad():
            for layer in layers:
                bound = 1.0 / math.sqrt(layer.in_features)
                for tensor in (layer.weight, layer.bias):
                    tensor.copy_((torch.rand(tensor.shape, generator=generator) * 2 - 1) * bound)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Action logits (B, 5)."""
        return self.body(features)


@register_role("leader", "drone", description="an MLP drone (delta to goal + follower fraction -> N/E/S/W/stay)")
class DroneLeader(LeaderBase):
    """The original's drone-leader idea: an MLP moves the zone one cell N/E/S/W or keeps it, every few steps.

    Inputs per env: the normalised delta from the zone to the goal ((gx - x) / width, (gy - y) / height) and
    the fraction of the team in or near the zone. Train it with :func:`train_drone_leader` (or :meth:`learn`).
    """

    Config = DroneLeaderConfig
    config: DroneLeaderConfig
    closed_loop = True
    TrainConfig = DroneLeaderTrainConfig  # trainable (ctma.roles.trainable): the pipeline's step 3 calls learn()

    def learn(self, lesson: LeaderLesson, settings: DroneLeaderTrainConfig) -> LearnedLeader:
        """Train this leader's network in ``lesson.sim`` by REINFORCE, starting from its config
        (:func:`learn_drone_leader`)."""
        return learn_drone_leader(self, lesson, settings)

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.net = DroneNet(self.config.hidden, self.config.init_seed)
        if self.config.weights is not None:
            self.net.load_state_dict({k: torch.tensor(v, dtype=torch.float32) for k, v in self.config.weights.items()})
        self._corner = np.zeros((1, 2), dtype=np.int64)
        self._generator: torch.Generator | None = None
        self.record: list[tuple[torch.Tensor, torch.Tensor]] | None = None
        """When a list, every decision's (features, actions) is appended (used by training)."""

    def begin_episodes(self) -> None:
        """Put every env's zone on the start corner; seed the action sampling from :attr:`seed`."""
        assert self.leader_map is not None
        size = self.zone_size
        self.goal_corner()  # fail early without a goal
        start = (
            self.leader_map.fit_corner(self.config.start, size)
            if self.config.start
            else self.leader_map.spawn_corner(size)
        )
        self._corner = np.tile(np.array(start, dtype=np.int64), (self.num_envs, 1))
        self._generator = torch_generator(self.seed if self.seed is not None else 0, "drone-leader")

    def _rects(self) -> np.ndarray:
        sizes = np.tile(np.array(self.zone_size, dtype=np.int64), (self.num_envs, 1))
        return np.concatenate([self._corner, sizes], axis=1)

    def features(self, events: Any) -> torch.Tensor:
        """Float (E, 3): the network's inputs for the current zones and the last step's events."""
        assert self.leader_map is not None
        goal = np.array(self.goal_corner(), dtype=np.float64)
        delta = (goal[None, :] - self._corner) / np.array([self.leader_map.width, self.leader_map.height])
        if events is None:
            fraction = np.zeros(self.num_envs)
        else:
            count = followers_with_zone(self._rects(), events, self.config.near_radius)
            fraction = count / np.asarray(getattr(events, "position", events)).shape[1]
        return torch.tensor(np.column_stack([delta, fraction]), dtype=torch.float32)

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """Every ``decision_every`` frames the network moves each env's zone one cell (or keeps it)."""
        if frame > 0 and frame % self.config.decision_every == 0:
            features = self.features(events)
            with torch.no_grad():
                logits = self.net(features) / self.config.temperature
            if self.config.greedy:
                actions = logits.argmax(dim=1)
            else:
                actions = torch.multinomial(torch.softmax(logits, dim=1), 1, generator=self._generator)[:, 0]
            if self.record is not None:
                self.record.append((features, actions))
            assert self.leader_map is not None
            moved = self._corner + DRONE_MOVES[actions.numpy()]
            w, h = self.zone_size
            moved[:, 0] = np.clip(moved[:, 0], 0, self.leader_map.width - w)
            moved[:, 1] = np.clip(moved[:, 1], 0, self.leader_map.height - h)
            self._corner = moved
        return self._rects()

    def state_dict(self) -> dict[str, Any]:
        """The base state with the network's current weights in the config."""
        data = super().state_dict()
        data["config"]["weights"] = {k: v.tolist() for k, v in self.net.state_dict().items()}
        return data


# ---------------------------------------------------------------------- learning by REINFORCE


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
    sim: Any,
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
    env_config, corner, region = leader_sim(sim, goal, crossed_region)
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


def learn_drone_leader(leader: DroneLeader, lesson: LeaderLesson, settings: DroneLeaderTrainConfig) -> LearnedLeader:
    """:meth:`DroneLeader.learn <ctma.roles.leaders.drone.DroneLeader.learn>`: REINFORCE in the lesson's sim with
    its frozen followers, starting from ``leader``'s config, seeded with the lesson's seed unless ``settings``
    sets one."""
    config = settings.reinforce(lesson.seed, leader.config)

    def on_iteration(entry: dict[str, Any]) -> None:
        if lesson.progress is not None:
            lesson.progress(
                int(entry["iteration"]) + 1, config.iterations, "iterations", f"score {entry['score_mean']:.2f}"
            )

    trained = train_drone_leader(lesson.sim, lesson.followers, config, callback=on_iteration, leader=leader.config)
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
