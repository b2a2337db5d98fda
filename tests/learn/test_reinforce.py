"""REINFORCE pieces: returns, z-scores, the loss/gradient/clip/Adam step against a per-agent reference,
config."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from ctma.config import ConfigError, build
from ctma.learn.networks import BatchedTeamPolicy, PaperPolicy
from ctma.learn.reinforce import (
    ReinforceConfig,
    StackedAdam,
    clip_grad_norms_,
    discounted_returns,
    make_optimizer,
    normalize_returns,
    policy_gradient_step,
)


def test_discounted_returns_by_hand() -> None:
    rewards = np.array([1.0, 0.0, 2.0])
    np.testing.assert_allclose(discounted_returns(rewards, 0.5), [1.5, 1.0, 2.0])
    np.testing.assert_allclose(discounted_returns(rewards, 0.99), [1 + 0.99 * 1.98, 1.98, 2.0])
    # Columns are independent; gamma may differ per column.
    two = np.stack([rewards, rewards[::-1]], axis=1)
    out = discounted_returns(two, np.array([0.5, 1.0]))
    np.testing.assert_allclose(out[:, 0], [1.5, 1.0, 2.0])
    np.testing.assert_allclose(out[:, 1], [3.0, 1.0, 1.0])
    assert out.dtype == np.float64


def test_z_scores_by_hand() -> None:
    g = torch.tensor([[1.5], [1.0], [2.0]], dtype=torch.float64)  # mean 1.5, unbiased std 0.5
    z = normalize_returns(g, 1.1e-7)
    expected = torch.tensor([[0.0], [-0.5], [0.5]]) / (0.5 + 1.1e-7)
    torch.testing.assert_close(z, expected, atol=1e-7, rtol=0)
    assert z.dtype == torch.float32
    # Constant returns: (G - mean) = 0 exactly, so no NaN from the zero std.
    assert torch.equal(normalize_returns(torch.full((4, 2), 3.0)), torch.zeros(4, 2))
    # One step: the unbiased std is undefined; the result is G - mean = 0.
    assert torch.equal(normalize_returns(torch.tensor([[5.0]])), torch.zeros(1, 1))


def _reference_update(policies, optimizers, obs, actions, weights, temps, max_norm):
    norms = []
    for i, (policy, optimizer) in enumerate(zip(policies, optimizers, strict=True)):
        x = ((obs[:, i, None].numpy() >> np.arange(7)[:, None, None]) & 1).astype(np.float32)
        logp = policy.log_probs(torch.from_numpy(x), temps[i])
        loss = -(logp.gather(-1, actions[:, i : i + 1])[:, 0] * weights[:, i]).sum()
        optimizer.zero_grad()
        loss.backward()
        norms.append(float(torch.nn.utils.clip_grad_norm_(policy.parameters(), max_norm)))
        optimizer.step()
    return norms


@pytest.mark.parametrize("max_norm", [8000.0, 0.5])
def test_policy_gradient_steps_match_per_agent_adam(max_norm: float) -> None:
    """Loss, per-network clip and Adam of the stacked update equal a loop of PaperPolicy +
    torch.optim.Adam."""
    members, samples = 4, 30
    policy = BatchedTeamPolicy(members, seed=7)
    optimizer = make_optimizer(policy, lr=1e-3)
    refs = [PaperPolicy(7, i) for i in range(members)]
    ref_opts = [torch.optim.Adam(p.parameters(), lr=1e-3) for p in refs]
    temps = [1.0, 1.5, 2.0, 1.2]
    g = torch.Generator().manual_seed(0)
    for episode in range(3):
        bits = (torch.rand(samples, members, 7, 10, 20, generator=g) < 0.15).to(torch.uint8)
        bits[:, :, 4:6] = 0
        bits[: 5 + episode] = 0  # tagged steps: all-zero observations
        obs = (bits << torch.arange(7, dtype=torch.uint8).view(7, 1, 1)).sum(2).to(torch.uint8)
        actions = torch.randint(0, 8, (samples, members), generator=g)
        weights = normalize_returns(torch.randn(samples, members, generator=g, dtype=torch.float64))
        norms, losses = policy_gradient_step(
            policy, optimizer, obs, actions, weights, torch.tensor(temps), max_norm, chunk_samples=37
        )
        ref_norms = _reference_update(refs, ref_opts, obs, actions, weights, temps, max_norm)
        np.testing.assert_allclose(norms.numpy(), ref_norms, rtol=1e-4)
        assert losses.shape == (members,)
        if max_norm < 1:
            assert min(ref_norms) > max_norm  # the clip was active
        for k, ref in enumerate(refs):
            for name, value in ref.state_dict().items():
                torch.testing.assert_close(policy.network_state_dict(k)[name], value, atol=1e-5, rtol=1e-5)


def test_stacked_adam_per_network_lr_and_state_round_trip() -> None:
    torch.manual_seed(0)
    stacked = torch.randn(3, 5, requires_grad=True)
    copies = [stacked.detach()[k].clone().requires_grad_() for k in range(3)]
    lrs = [1e-3, 1e-2, 5e-4]
    opt = StackedAdam([stacked], lr=lrs)
    refs = [torch.optim.Adam([c], lr=lr) for c, lr in zip(copies, lrs, strict=True)]
    for _ in range(4):
        grad = torch.randn(3, 5)
        stacked.grad = grad.clone()
        opt.step()
        for k, (c, ref) in enumerate(zip(copies, refs, strict=True)):
            c.grad = grad[k].clone()
            ref.step()
    for k in range(3):
        torch.testing.assert_close(stacked.detach()[k], copies[k].detach(), atol=1e-7, rtol=1e-6)
    state = opt.state_dict()
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    other = StackedAdam([torch.zeros(3, 5, requires_grad=True)])
    other.load_state_dict(state)
    assert other.steps == 4 and np.allclose(other.lr, lrs)
    torch.testing.assert_close(other.exp_avg_sq[0], opt.exp_avg_sq[0])
    with pytest.raises(ValueError, match="keys"):
        other.load_state_dict({"step": state["step"]})


def test_clip_is_per_network() -> None:
    p = torch.zeros(2, 3, requires_grad=True)
    p.grad = torch.tensor([[3.0, 4.0, 0.0], [0.3, 0.4, 0.0]])  # norms 5 and 0.5
    norms = clip_grad_norms_([p], 1.0)
    torch.testing.assert_close(norms, torch.tensor([5.0, 0.5]))
    torch.testing.assert_close(p.grad[0].norm(), torch.tensor(1.0), atol=1e-5, rtol=0)
    torch.testing.assert_close(p.grad[1], torch.tensor([0.3, 0.4, 0.0]))  # untouched


def test_config_defaults_are_the_paper() -> None:
    cfg = ReinforceConfig()
    assert (cfg.gamma, cfg.lr, cfg.max_grad_norm, cfg.return_eps) == (0.99, 1e-3, 8000.0, 1.1e-7)
    assert cfg.adam_betas == (0.9, 0.999) and cfg.adam_eps == 1e-8
    assert cfg.normalize_returns and cfg.norm == "instance" and not cfg.share_parameters
    assert (cfg.t0, cfg.episodes) == (1.0, 3000)
    assert build(ReinforceConfig, {"t0": 2.0, "max_grad_norm": None}).max_grad_norm is None


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("gamma", 1.5, "[0, 1]"),
        ("gamma", -0.1, "[0, 1]"),
        ("lr", 0.0, "(0, 1]"),
        ("lr", math.nan, "(0, 1]"),
        ("max_grad_norm", -1.0, "(0, inf]"),
        ("return_eps", -1e-9, "[0, 1]"),
        ("t0", 0.5, "[1, 1000]"),
        ("episodes", 0, ">= 1"),
        ("adam_betas", (0.9, 1.0), "adam_betas[1]"),
        ("adam_eps", 0.0, "(0, 1]"),
        ("norm", "batch", "instance"),
        ("episode_aggregation", "max", "mean"),
    ],
)
def test_bad_hyperparameters_name_the_field_and_range(field: str, value: object, words: str) -> None:
    with pytest.raises(ConfigError) as info:
        build(ReinforceConfig, {field: value})
    message = str(info.value)
    assert field.split("[")[0] in message and words in message
    with pytest.raises(ValidationError):
        ReinforceConfig(**{field: value})


def test_unknown_field_lists_the_allowed_ones() -> None:
    with pytest.raises(ConfigError, match="allowed fields: .*gamma"):
        build(ReinforceConfig, {"gama": 0.9})
