"""ctma.learn.diagnostics: per-layer gradient norms before the clip, Adam's second moments, the tagged and laser
fractions, read without changing the trainer."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ctma.games.crossing.config import LASER
from ctma.learn.diagnostics import clip_coefficients, parameter_diagnostics, rollout_diagnostics, update_diagnostics
from ctma.learn.trainer import MultiRunTrainer


def _trainer(max_grad_norm: float | None) -> MultiRunTrainer:
    config = {"max_grad_norm": max_grad_norm, "stable_norm": False}
    return MultiRunTrainer([3, 4], config, env={"rules": "paper"}, steps=25, culture="pacifist")


def test_per_layer_norms_recombine_to_each_networks_norm_before_the_clip() -> None:
    trainer = _trainer(max_grad_norm=1.0)  # below the first update's norms: the clip acts where a gradient is
    metrics = trainer.train_episode()
    norms = torch.tensor([g for m in metrics for g in m["grad_norm"]], dtype=torch.float64)
    groups = [range(k, k + 1) for k in range(len(norms))]
    rows = parameter_diagnostics(
        trainer.policy.stacked_parameters(), trainer.optimizer, norms, trainer._max_grad_norms(), groups
    )
    for k, row in enumerate(rows):
        layers = [v for key, v in row.items() if key.startswith("grad_norm.")]
        assert math.sqrt(sum(v * v for v in layers)) == pytest.approx(float(norms[k]), rel=1e-5)
        assert row["clipped"] == float(norms[k] > 1.0)
    assert sum(row["clipped"] for row in rows) >= 5


def test_adam_second_moment_after_the_first_step_is_its_squared_clipped_gradient() -> None:
    trainer = _trainer(max_grad_norm=None)
    metrics = trainer.train_episode()
    rows = update_diagnostics(trainer, metrics, LASER)
    beta2 = trainer.optimizer.betas[1]
    for r, row in enumerate(rows):
        assert row["clipped"] == 0.0
        for name, param in trainer.policy.stacked_parameters():
            nets = list(trainer.run_networks(r))
            expected = (1 - beta2) * param.grad[nets].double().pow(2).reshape(len(nets), -1).mean(dim=1).mean()
            assert row[f"adam_v.{name}"] == pytest.approx(float(expected), rel=1e-5, abs=1e-30)
        assert row["crossed"] == metrics[r]["crossed"]
        assert 0.0 < row["tagged_fraction"] < 1.0


def test_reading_diagnostics_changes_no_parameter_gradient_or_optimizer_state() -> None:
    trainer = _trainer(max_grad_norm=8000.0)
    metrics = trainer.train_episode()
    before = {n: (p.detach().clone(), p.grad.clone()) for n, p in trainer.policy.stacked_parameters()}
    adam = {k: v.clone() for k, v in trainer.optimizer.state_dict().items()}
    update_diagnostics(trainer, metrics, LASER)
    for name, param in trainer.policy.stacked_parameters():
        assert torch.equal(param.detach(), before[name][0]) and torch.equal(param.grad, before[name][1])
    assert all(torch.equal(v, adam[k]) for k, v in trainer.optimizer.state_dict().items())


def test_rollout_fractions_count_tagged_steps_and_lasers_of_agents_that_see() -> None:
    obs = np.zeros((2, 1, 2, 3, 4), dtype=np.uint8)  # (T, E, N, W, D)
    obs[0, 0, 0, 1, 1] = 1  # agent 0 sees something at step 0
    obs[1, 0, 1, 2, 3] = 4  # agent 1 at step 1
    actions = np.array([[[LASER, LASER]], [[0, LASER]]])  # agent 1's step-0 laser was sampled while tagged
    fractions = rollout_diagnostics(obs, actions, LASER)
    assert fractions["tagged_fraction"] == 0.5
    assert fractions["laser_fraction"] == 1.0  # both seeing steps fired; the tagged one is not counted
    actions[1, 0, 1] = 0
    assert rollout_diagnostics(obs, actions, LASER)["laser_fraction"] == 0.5


def test_clip_coefficients_are_one_where_the_clip_does_not_act() -> None:
    coef = clip_coefficients(torch.tensor([10.0, 1000.0]), 100.0)
    assert coef[0] == 1.0 and coef[1] == pytest.approx(0.1)
    assert torch.equal(clip_coefficients(torch.tensor([5.0]), None), torch.ones(1, dtype=torch.float64))
