"""The drone leader (``"drone"``): a small MLP (:class:`DroneNet`) over the normalised delta to the goal and
the fraction of followers with the zone picks N/E/S/W/stay every few steps (trained by
:func:`~ctma.roles.leaders.training.train_drone_leader`, and by the pipeline's step 3 through
:meth:`DroneLeader.learn` when its entry has a ``train:`` section, a :class:`DroneLeaderTrainConfig`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from pydantic import Field

from ctma.config import StrictModel
from ctma.eval.leader import LeaderScore, followers_with_zone
from ctma.roles.base import register_role
from ctma.roles.leaders.base import LeaderBase, LeaderConfig
from ctma.roles.trainable import LeaderLesson, LeaderTrainConfig, LearnedLeader
from ctma.seeding import torch_generator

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
        return DroneTrainConfig.model_validate(
            {**fields, **network, "seed": seed if self.seed is None else self.seed}
        )


class DroneNet(torch.nn.Module):
    """Linear(3 -> hidden) + ReLU + Linear(hidden -> 5): inputs (dx / width, dy / height, fraction with zone).

    Weights start as PyTorch's default U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn from ``seed`` (not the global
    RNG).
    """

    def __init__(self, hidden: int = 32, seed: int = 0) -> None:
        super().__init__()
        self.body = torch.nn.Sequential(
            torch.nn.Linear(3, hidden), torch.nn.ReLU(), torch.nn.Linear(hidden, 5)
        )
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


@register_role(
    "leader", "drone", description="an MLP drone (delta to goal + follower fraction -> N/E/S/W/stay)"
)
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
        (:func:`~ctma.roles.leaders.training.learn_drone_leader`)."""
        from ctma.roles.leaders.training import learn_drone_leader  # the loop imports this module

        return learn_drone_leader(self, lesson, settings)

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.net = DroneNet(self.config.hidden, self.config.init_seed)
        if self.config.weights is not None:
            self.net.load_state_dict(
                {k: torch.tensor(v, dtype=torch.float32) for k, v in self.config.weights.items()}
            )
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
