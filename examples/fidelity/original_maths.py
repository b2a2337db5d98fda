"""The original implementation's training maths, per agent, on ctma's `paper`-rules engine.

This is the "original's side" of the learning-dynamics differential (examples/fidelity/README.md). It does
what the original's baseline notebook did each episode, with the modules and calls of its era and no
shortcut of ctma's batched trainer:

* ten ``nn.Sequential`` networks laid out as the original's (``Conv2d`` with its bias -> ``BatchNorm2d`` in
  train mode on a batch of one -> ``ReLU``, three times, then ``Linear(384, 8)``), initialised with the same
  draws as :class:`ctma.learn.networks.PaperPolicy` (PyTorch 0.4's defaults: the BatchNorm scale from U(0, 1));
* every step, one batch-1 forward per agent whose autograd graph is kept until the episode's update, the
  action's log-probability taken from ``torch.distributions.Categorical(probs)`` (which clamps the
  probabilities to [eps, 1 - eps] before the log);
* after the episode, per agent in order: discounted returns in Python floats, z-scored with the unbiased std
  plus 1.1e-7, loss = sum of -log pi * G, ``backward``, ``clip_grad_norm_(8000)``, one ``torch.optim.Adam``
  step (lr 1e-3).

Actions are sampled by inverse CDF from the run's ``numpy_rng(seed, "actions")`` stream (the original drew
them from torch's global generator; the distribution is the same). Only the game is ctma's: the batched
engine with rule set ``paper``, tested step for step against the original's game.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from ctma.cultures import make_culture
from ctma.eval.metrics import EpisodeMetrics
from ctma.games.crossing.config import LASER, PAPER_CROSSED_REGION, CrossingConfig
from ctma.games.crossing.engine import unpack_observations
from ctma.learn.diagnostics import WATCHED_PARAMETERS, rollout_diagnostics
from ctma.learn.networks import init_parameters, parameter_shapes, policy_generator
from ctma.learn.trainer import make_env
from ctma.seeding import numpy_rng

#: ``PaperPolicy`` parameter name -> index in the original's ``features`` Sequential (conv, norm, ReLU x 3).
_FEATURE_INDEX = {"conv1": 0, "norm1": 1, "conv2": 3, "norm2": 4, "conv3": 6, "norm3": 7}


class OriginalPolicy(nn.Module):
    """One agent's network as the original built it (``features`` Sequential + ``action_head``)."""

    def __init__(self, seed: int, network: int) -> None:
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(7, 16, kernel_size=3, stride=1, padding=1),
            nn.BatchNorm2d(16),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 16, kernel_size=4, stride=2, padding=1),
            nn.BatchNorm2d(16),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 16, kernel_size=3, stride=1, padding=0),
            nn.BatchNorm2d(16),
            nn.ReLU(inplace=True),
        )
        self.action_head = nn.Linear(384, 8)
        initial = init_parameters(policy_generator(seed, network))
        with torch.no_grad():
            for name, value in initial.items():
                self.parameter(name).copy_(value)

    def parameter(self, name: str) -> nn.Parameter:
        """The parameter called ``name`` in :class:`~ctma.learn.networks.PaperPolicy` (e.g. ``norm1.bias``)."""
        module, kind = name.split(".")
        owner = self.action_head if module == "head" else self.features[_FEATURE_INDEX[module]]
        return getattr(owner, kind)

    def forward(self, obs: Tensor, temperature: float) -> Tensor:
        """Action probabilities (1, 8) of one float observation (1, 7, 10, 20)."""
        x = self.features(obs)
        return torch.softmax(self.action_head(x.reshape(x.size(0), -1)) / temperature, dim=-1)


class OriginalMathsTrainer:
    """One baseline run trained with the original's per-agent maths (see the module doc).

    Args:
        seed: The run's root seed (agent i's network is drawn from ``policy_generator(seed, i)``).
        steps: Steps per episode (the baseline preset: 300).
        culture: The culture config (the baseline preset: pacifist, laser penalty -1).
        lr: Adam's learning rate.
        max_grad_norm: The gradient-norm clip.
        gamma: The discount.
    """

    def __init__(
        self,
        seed: int,
        *,
        steps: int = 300,
        culture: Any = None,
        lr: float = 1e-3,
        max_grad_norm: float = 8000.0,
        gamma: float = 0.99,
    ) -> None:
        self.seed, self.steps, self.gamma, self.max_grad_norm = seed, steps, gamma, max_grad_norm
        self.env = make_env(CrossingConfig(rules="paper"), 1, steps)
        self.num_agents = int(self.env.num_agents)
        self.policies = [OriginalPolicy(seed, i) for i in range(self.num_agents)]
        self.optimizers = [torch.optim.Adam(p.parameters(), lr=lr) for p in self.policies]
        self.culture = make_culture(culture or {"id": "pacifist", "params": {"laser_penalty": -1.0}})
        self.rng = numpy_rng(seed, "actions")
        self.episode = 0

    def train_episode(self) -> dict[str, float]:
        """Play one episode at temperature 1, update every agent; return its diagnostics row."""
        n = self.num_agents
        metrics = EpisodeMetrics(1, n, PAPER_CROSSED_REGION)
        log_probs: list[list[Tensor]] = [[] for _ in range(n)]
        rewards: list[list[float]] = [[] for _ in range(n)]
        packed_obs, actions_taken = [], []
        obs = self.env.reset(packed=True)
        for _ in range(self.steps):
            layers = torch.from_numpy(unpack_observations(obs[0]).astype(np.float32))
            uniforms = self.rng.random(n)
            actions = np.zeros((1, n), dtype=np.int64)
            for i, policy in enumerate(self.policies):
                probs = policy(layers[i : i + 1], 1.0)
                cdf = np.cumsum(probs.detach()[0].numpy(), dtype=np.float64)
                action = int((cdf[:-1] <= uniforms[i]).sum())
                actions[0, i] = action
                log_probs[i].append(torch.distributions.Categorical(probs).log_prob(torch.tensor([action]))[0])
            packed_obs.append(obs[0])
            actions_taken.append(actions[0])
            result = self.env.step(actions, packed=True)
            shaped = np.asarray(self.culture(result.events, result.rewards), dtype=np.float32)
            for i in range(n):
                rewards[i].append(float(result.rewards[0, i]) + float(shaped[0, i]))
            metrics.update(result.rewards, result.events)
            obs = result.observations
        row = self._update(log_probs, rewards)
        row.update(
            rollout_diagnostics(np.stack(packed_obs)[:, None], np.stack(actions_taken)[:, None], LASER)
        )
        row["episode"] = float(self.episode)
        row["crossed"] = float(metrics.crossed()[0])
        row["apples_per_agent"] = float(metrics.apples_per_agent()[0])
        self.episode += 1
        return row

    def _update(self, log_probs: list[list[Tensor]], rewards: list[list[float]]) -> dict[str, float]:
        per_agent: list[dict[str, float]] = []
        for i, (policy, optimizer) in enumerate(zip(self.policies, self.optimizers, strict=True)):
            running, returns = 0.0, []
            for r in reversed(rewards[i]):
                running = r + self.gamma * running
                returns.insert(0, running)
            g = torch.tensor(returns, dtype=torch.float32)
            g = (g - g.mean()) / (1.1e-7 + g.std())
            optimizer.zero_grad()
            torch.stack([-lp * gi for lp, gi in zip(log_probs[i], g, strict=True)]).sum().backward()
            layer_norms = {
                name: float(policy.parameter(name).grad.double().norm()) for name in _parameter_names()
            }
            total = float(torch.nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm))
            optimizer.step()
            row = {"grad_norm": total, "clipped": float(total > self.max_grad_norm)}
            for name in _parameter_names():
                param = policy.parameter(name)
                row[f"grad_norm.{name}"] = layer_norms[name]
                row[f"adam_v.{name}"] = float(optimizer.state[param]["exp_avg_sq"].double().mean())
                if name in WATCHED_PARAMETERS:
                    row[f"abs.{name}"] = float(param.detach().double().abs().mean())
            per_agent.append(row)
        return {key: math.fsum(r[key] for r in per_agent) / len(per_agent) for key in per_agent[0]}


def _parameter_names() -> list[str]:
    """``PaperPolicy``'s parameter names, in its order."""
    return list(parameter_shapes())
