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
    pack_samples,
    pack_unique_samples,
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


# ------------------------------------------------------------------------------ tagged steps evaluated once
def _samples(
    samples: int, members: int, tagged: int, seed: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Packed observations with ``tagged`` all-zero (tagged) steps per member at varying places, actions and
    z-scored returns."""
    g = torch.Generator().manual_seed(seed)
    bits = (torch.rand(samples, members, 7, 10, 20, generator=g) < 0.15).to(torch.uint8)
    bits[:, :, 4:6] = 0
    for m in range(members):  # each member is tagged at its own steps (different counts per member)
        count = min(samples, tagged + m) if tagged else 0
        steps = torch.randperm(samples, generator=g)[:count]
        bits[steps, m] = 0
    obs = (bits << torch.arange(7, dtype=torch.uint8).view(7, 1, 1)).sum(2).to(torch.uint8)
    actions = torch.randint(0, 8, (samples, members), generator=g)
    weights = normalize_returns(torch.randn(samples, members, generator=g, dtype=torch.float64))
    return obs, actions, weights


def _one_update(
    dedup: bool, stable_norm: bool, dtype: torch.dtype, members_per_network: int, tagged: int,
    unique: bool = False, repeats: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
    members, samples = 6, 40
    policy = BatchedTeamPolicy(
        members, seeds=[3, 4], stable_norm=stable_norm, members_per_network=members_per_network
    ).to(dtype)
    optimizer = make_optimizer(policy, lr=1e-3)
    obs, actions, weights = _samples(samples, members, tagged, seed=5)
    if repeats:  # every member sees step 0's view again at steps 10..19 and step 1's at 20..24 (not all zero)
        obs[10:20] = obs[0]
        obs[20:25] = obs[1]
    temps = torch.tensor([1.0, 1.0, 1.0, 2.5, 2.5, 2.5])  # two runs of three agents
    norms, losses = policy_gradient_step(
        policy,
        optimizer,
        obs,
        actions,
        weights.to(dtype),
        temps,
        8000.0,
        chunk_samples=50,
        dedup_tagged=dedup,
        dedup_observations=unique,
        column_length=7,
    )
    params = [p.detach().clone() for _, p in policy.stacked_parameters()]
    grads = [
        torch.zeros_like(p) if p.grad is None else p.grad.clone() for _, p in policy.stacked_parameters()
    ]
    return norms, losses, grads, params


@pytest.mark.parametrize("stable_norm", [True, False])
@pytest.mark.parametrize("members_per_network", [1, 3])
@pytest.mark.parametrize("tagged", [25, 0])
def test_tagged_steps_once_equals_the_plain_update(
    stable_norm: bool, members_per_network: int, tagged: int
) -> None:
    """The deduplicated update has the plain update's loss, gradient and Adam step (float64: the maths).

    In float64 the rounding noise of near-constant normalised planes (``stable_norm=False``) is ~1e-16, so
    both computations must agree to tight tolerance whatever the numerics option.
    """
    plain = _one_update(False, stable_norm, torch.float64, members_per_network, tagged)
    dedup = _one_update(True, stable_norm, torch.float64, members_per_network, tagged)
    torch.testing.assert_close(dedup[0], plain[0], rtol=1e-9, atol=1e-9)  # gradient norms
    torch.testing.assert_close(dedup[1], plain[1], rtol=1e-9, atol=1e-9)  # losses
    for g_dedup, g_plain in zip(dedup[2], plain[2], strict=True):
        # atol: the conv biases' true gradient is 0; without stable_norm their computed one is float64 noise
        # (~1e-9, amplified by the norms), against gradient norms of order 100.
        torch.testing.assert_close(g_dedup, g_plain, rtol=1e-7, atol=1e-7)
    names = [name for name, _ in BatchedTeamPolicy(1).stacked_parameters()]
    for name, p_dedup, p_plain in zip(names, dedup[3], plain[3], strict=True):
        if not stable_norm and name.startswith("conv") and name.endswith(".bias"):
            # Their true gradient is 0 and the computed one rounding noise, which Adam (dividing by its own
            # magnitude) turns into steps of up to lr in either computation: only that bound is the maths.
            assert (p_dedup - p_plain).abs().max() <= 2e-3
            continue
        torch.testing.assert_close(p_dedup, p_plain, rtol=1e-9, atol=1e-9, msg=name)
    assert plain[0].min() > 0  # a real update


def test_tagged_steps_once_in_float32_agrees_to_rounding() -> None:
    plain = _one_update(False, True, torch.float32, 1, 25)
    dedup = _one_update(True, True, torch.float32, 1, 25)
    torch.testing.assert_close(dedup[0], plain[0], rtol=1e-5, atol=1e-5)
    for p_dedup, p_plain in zip(dedup[3], plain[3], strict=True):
        torch.testing.assert_close(p_dedup, p_plain, rtol=1e-5, atol=1e-6)


def test_pack_samples_collapses_zero_observations_by_hand() -> None:
    # 2 members, 5 steps; member 0 tagged at steps 1, 3, 4 (actions 2, 2, 5), member 1 never tagged.
    obs = torch.ones(5, 2, 10, 20, dtype=torch.uint8)
    obs[[1, 3, 4], 0] = 0
    actions = torch.tensor([[0, 1], [2, 1], [3, 1], [2, 1], [5, 1]])
    weights = torch.tensor([[0.5, 1.0], [1.0, 2.0], [-1.0, 3.0], [0.25, 4.0], [2.0, 5.0]])
    packed = pack_samples(obs, actions, weights, torch.tensor([1.0, 2.0]), 1, 8, length=2)
    assert packed.items == 3 + 5  # member 0: 2 observed steps + 1 zero item; member 1: 5 steps
    assert packed.networks.tolist() == [0, 0, 1, 1, 1]  # columns of length 2, the last ones padded
    zero_item = packed.weights[0, 1]  # member 0's third item: the zero observation
    assert torch.equal(packed.observations[0, 1], torch.zeros(10, 20, dtype=torch.uint8))
    assert zero_item.tolist() == [0, 0, 1.25, 0, 0, 2.0, 0, 0]
    assert packed.weights[1, 1].abs().sum() == 0  # padding has zero weight
    assert packed.weights[0, 0, 0] == 0.5 and packed.weights[1, 0, 3] == -1.0  # observed steps, in order
    assert packed.temperatures[:, 2:].eq(2.0).logical_or(packed.weights[:, 2:].abs().sum(-1) == 0).all()
    assert packed.weights[:, 2:].sum() == 15.0


# ------------------------------------------------------------------------ repeated observations evaluated once
@pytest.mark.parametrize("stable_norm", [True, False])
@pytest.mark.parametrize("members_per_network", [1, 3])
def test_repeated_observations_once_equals_the_plain_update(stable_norm: bool, members_per_network: int) -> None:
    """``dedup_observations``: every repeated view evaluated once gives the plain update (float64: the maths)."""
    plain = _one_update(False, stable_norm, torch.float64, members_per_network, 5, repeats=True)
    unique = _one_update(True, stable_norm, torch.float64, members_per_network, 5, unique=True, repeats=True)
    torch.testing.assert_close(unique[0], plain[0], rtol=1e-9, atol=1e-9)  # gradient norms
    torch.testing.assert_close(unique[1], plain[1], rtol=1e-9, atol=1e-9)  # losses
    for g_unique, g_plain in zip(unique[2], plain[2], strict=True):
        torch.testing.assert_close(g_unique, g_plain, rtol=1e-7, atol=1e-7)
    names = [name for name, _ in BatchedTeamPolicy(1).stacked_parameters()]
    for name, p_unique, p_plain in zip(names, unique[3], plain[3], strict=True):
        if not stable_norm and name.startswith("conv") and name.endswith(".bias"):
            assert (p_unique - p_plain).abs().max() <= 2e-3  # rounding noise through Adam (see above)
            continue
        torch.testing.assert_close(p_unique, p_plain, rtol=1e-9, atol=1e-9, msg=name)
    assert plain[0].min() > 0


def test_pack_unique_samples_collapses_every_repeated_view_by_hand() -> None:
    # 2 members, 5 steps. Member 0 sees view A at steps 0, 2 (actions 1, 1), zeros at 1, 3 (actions 2, 5) and
    # view B at 4; member 1 sees view A at every step (action 3): it shares A's bytes but not member 0's item.
    a, b = torch.full((10, 20), 3, dtype=torch.uint8), torch.full((10, 20), 9, dtype=torch.uint8)
    obs = torch.zeros(5, 2, 10, 20, dtype=torch.uint8)
    obs[[0, 2], 0], obs[4, 0], obs[:, 1] = a, b, a
    actions = torch.tensor([[1, 3], [2, 3], [1, 3], [5, 3], [0, 3]])
    weights = torch.tensor([[0.5, 1.0], [1.0, 2.0], [-1.0, 3.0], [0.25, 4.0], [2.0, 5.0]])
    packed = pack_unique_samples(obs, actions, weights, torch.tensor([1.0, 2.0]), 1, 8, length=4)
    assert packed.items == 3 + 1  # member 0: zeros, A, B; member 1: A
    assert packed.networks.tolist() == [0, 1]
    items = {bytes(packed.observations[j, 0].flatten().tolist()): packed.weights[j, 0].tolist() for j in range(3)}
    assert items[bytes(200)] == [0, 0, 1.0, 0, 0, 0.25, 0, 0]
    assert items[bytes([3] * 200)] == [0, -0.5, 0, 0, 0, 0, 0, 0]  # 0.5 - 1.0 on action 1
    assert items[bytes([9] * 200)] == [2.0, 0, 0, 0, 0, 0, 0, 0]
    assert packed.weights[0, 1].tolist() == [0, 0, 0, 15.0, 0, 0, 0, 0] and packed.temperatures[0, 1] == 2.0
    assert packed.weights[3:, :].abs().sum() == 0 and packed.weights[:, 1][1:].abs().sum() == 0  # padding
    # The same samples through pack_samples: the same total weight per member and action.
    plain = pack_samples(obs, actions, weights, torch.tensor([1.0, 2.0]), 1, 8, length=4)
    for packs in (packed, plain):
        assert packs.weights[:, packs.networks == 0].sum(dim=(0, 1)).tolist() == [2.0, -0.5, 1.0, 0, 0, 0.25, 0, 0]


def test_dedup_observations_needs_dedup_tagged() -> None:
    with pytest.raises(ConfigError, match="dedup_observations needs dedup_tagged"):
        build(ReinforceConfig, {"dedup_tagged": False, "dedup_observations": True})
    assert build(ReinforceConfig, {"dedup_observations": True}).dedup_observations


def test_a_trainer_with_dedup_observations_agrees_with_the_default_to_rounding() -> None:
    """One 8-run training episode (real rollouts: views repeat) with and without dedup_observations."""
    from ctma.learn.trainer import MultiRunTrainer

    trainers = [
        MultiRunTrainer([0, 1], {"t0": 2.0, "dedup_observations": unique}, steps=60, culture="pacifist")
        for unique in (False, True)
    ]
    metrics = [trainer.train_episode() for trainer in trainers]
    assert [m["crossed"] for m in metrics[0]] == [m["crossed"] for m in metrics[1]]  # the same rollout
    for (_, p_default), (_, p_unique) in zip(*(t.policy.stacked_parameters() for t in trainers), strict=True):
        torch.testing.assert_close(p_unique, p_default, rtol=1e-4, atol=1e-6)
    obs = trainers[1].last_rollout.observations.reshape(60, 20, -1)
    repeats = sum(60 - len({row.tobytes() for row in obs[:, m]}) for m in range(20))
    assert repeats > 60  # the saving applies: agents see views again
