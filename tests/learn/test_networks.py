"""The paper's CNN: initialisation, the batched module against per-agent PaperPolicy modules, parameter
handling."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from ctma.learn.networks import (
    BatchedTeamPolicy,
    PaperPolicy,
    ShiftedInstanceNorm2d,
    active_layers,
    feature_shape,
    init_parameters,
    parameter_shapes,
    policy_generator,
)

LAYER_DENSITY = torch.tensor([0.1, 0.05, 0.02, 0.3, 0.0, 0.0, 0.05]).view(7, 1, 1)


def random_obs(
    members: int, batch: int, seed: int = 0, zero_samples: int = 1
) -> tuple[torch.Tensor, torch.Tensor]:
    """Binary observations (float (M, B, 7, 10, 20)) and their packed form; some samples all zero (tagged)."""
    g = torch.Generator().manual_seed(seed)
    bits = (torch.rand(members, batch, 7, 10, 20, generator=g) < LAYER_DENSITY).to(torch.uint8)
    bits[:, :zero_samples] = 0
    packed = (bits << torch.arange(7, dtype=torch.uint8).view(7, 1, 1)).sum(2).to(torch.uint8)
    return bits.float(), packed


def test_feature_shape_and_parameter_count() -> None:
    assert feature_shape() == (3, 8)
    shapes = parameter_shapes()
    assert shapes["head.weight"] == (8, 384)
    total = sum(math.prod(s) for s in shapes.values())
    assert total == (16 * 7 * 9 + 16) + (16 * 16 * 16 + 16) + (16 * 16 * 9 + 16) + 3 * 32 + (384 * 8 + 8)
    assert "norm1.weight" not in parameter_shapes(norm="none")


def test_initialisation_follows_pytorch_04_defaults() -> None:
    params = init_parameters(policy_generator(0, 0))
    for name, fan_in in (("conv1", 63), ("conv2", 256), ("conv3", 144), ("head", 384)):
        bound = 1 / math.sqrt(fan_in)
        for kind in ("weight", "bias"):
            value = params[f"{name}.{kind}"]
            assert value.abs().max() <= bound + 1e-7
            assert value.abs().max() > 0.8 * bound  # really spread over the interval
    for i in (1, 2, 3):
        gamma, beta = params[f"norm{i}.weight"], params[f"norm{i}.bias"]
        assert (gamma >= 0).all() and (gamma < 1).all() and gamma.std() > 0.1
        assert (beta == 0).all()


def test_member_init_equals_paper_policy_and_does_not_depend_on_m() -> None:
    small = BatchedTeamPolicy(3, seed=11)
    large = BatchedTeamPolicy(10, seed=11)
    for k in range(3):
        reference = PaperPolicy(11, k).state_dict()
        for name, value in reference.items():
            assert torch.equal(small.network_state_dict(k)[name], value)
            assert torch.equal(large.network_state_dict(k)[name], value)
    assert not torch.equal(
        small.network_state_dict(0)["conv1.weight"], small.network_state_dict(1)["conv1.weight"]
    )
    other = BatchedTeamPolicy(3, seed=12)
    assert not torch.equal(
        other.network_state_dict(0)["conv1.weight"], small.network_state_dict(0)["conv1.weight"]
    )


def test_block_seeds_map_to_runs() -> None:
    policy = BatchedTeamPolicy(6, seeds=[4, 9])  # two blocks (runs) of three networks
    for k in range(6):
        seed, index = (4, 9)[k // 3], k % 3
        assert torch.equal(
            policy.network_state_dict(k)["head.weight"], PaperPolicy(seed, index).head.weight.detach()
        )
    with pytest.raises(ValueError, match="divide"):
        BatchedTeamPolicy(5, seeds=[1, 2])


def test_batchnorm_train_mode_batch_one_is_instance_norm() -> None:
    """The original's BatchNorm2d in train mode on one sample equals (shifted) instance normalisation."""
    torch.manual_seed(0)
    x = torch.randn(1, 16, 10, 20) * 3 + 1
    bn = nn.BatchNorm2d(16).train()
    nn.init.uniform_(bn.weight, 0, 1)
    nn.init.uniform_(bn.bias, -1, 1)
    inorm = nn.InstanceNorm2d(16, affine=True)
    shifted = ShiftedInstanceNorm2d(16, affine=True)
    inorm.load_state_dict(bn.state_dict(), strict=False)
    shifted.load_state_dict(bn.state_dict(), strict=False)
    torch.testing.assert_close(inorm(x), bn(x), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(shifted(x), bn(x), atol=1e-5, rtol=1e-5)


def test_shifted_norm_maps_constant_channels_to_exactly_beta() -> None:
    norm = ShiftedInstanceNorm2d(4, affine=True)
    with torch.no_grad():
        norm.weight.uniform_(0, 1)
        norm.bias.copy_(torch.tensor([0.0, 0.5, -0.25, 2.0]))
    x = torch.full((1, 4, 10, 20), 0.1234567)
    assert torch.equal(norm(x), norm.bias.view(1, 4, 1, 1).expand_as(x))


@pytest.mark.parametrize("norm", ["instance", "none"])
@pytest.mark.parametrize("stable", [True, False])
@pytest.mark.parametrize("per_network", [1, 5])
def test_batched_forward_and_gradients_equal_separate_modules(
    norm: str, stable: bool, per_network: int
) -> None:
    members, batch = 10, 6
    policy = BatchedTeamPolicy(
        members, seed=3, norm=norm, stable_norm=stable, members_per_network=per_network
    )
    refs = [PaperPolicy(3, k, norm=norm, stable_norm=stable) for k in range(policy.num_networks)]
    # stable_norm=False keeps rounding noise on constant channels (see the module doc): no all-zero samples
    # there.
    x, packed = random_obs(members, batch, zero_samples=1 if stable else 0)
    expected = torch.stack([refs[m // per_network](x[m]) for m in range(members)])
    torch.testing.assert_close(policy(packed), expected, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(policy(x), expected, atol=1e-5, rtol=1e-5)

    temps = torch.linspace(1.0, 2.0, members)
    actions = torch.randint(0, 8, (members, batch), generator=torch.Generator().manual_seed(1))
    weights = torch.randn(members, batch, generator=torch.Generator().manual_seed(2))
    taken = policy.log_probs(packed, temps).gather(-1, actions[..., None])[..., 0]
    (taken * weights).sum().backward()
    total = sum(
        (
            refs[m // per_network].log_probs(x[m], float(temps[m])).gather(-1, actions[m][:, None])[:, 0]
            * weights[m]
        ).sum()
        for m in range(members)
    )
    total.backward()
    for k, ref in enumerate(refs):
        for name, p in ref.named_parameters():
            mine = policy.stacked(name).grad
            ref_grad = p.grad if p.grad is not None else torch.zeros_like(p)
            mine_k = mine[k] if mine is not None else torch.zeros_like(p)
            torch.testing.assert_close(mine_k, ref_grad, atol=1e-5, rtol=1e-4, msg=f"network {k} {name}")


def test_skipping_empty_layers_is_exact() -> None:
    x, packed = random_obs(4, 5)
    full = BatchedTeamPolicy(4, seed=1, skip_empty_layers=False)
    skip = BatchedTeamPolicy(4, seed=1, skip_empty_layers=True)
    assert active_layers(packed, packed=True) == [0, 1, 2, 3, 6]
    assert active_layers(x.transpose(0, 1), packed=False) == [0, 1, 2, 3, 6]
    torch.testing.assert_close(skip(packed), full(packed), atol=1e-6, rtol=1e-6)
    zeros = torch.zeros(4, 2, 10, 20, dtype=torch.uint8)
    assert active_layers(zeros, packed=True) == [0]
    torch.testing.assert_close(skip(zeros), full(zeros), atol=1e-6, rtol=1e-6)


def test_members_do_not_see_each_other() -> None:
    policy = BatchedTeamPolicy(6, seed=2)
    _, packed = random_obs(6, 3)
    base = policy(packed)
    changed = packed.clone()
    changed[1:] = torch.randint(0, 128, changed[1:].shape, dtype=torch.uint8)
    torch.testing.assert_close(policy(changed)[0], base[0], atol=1e-6, rtol=1e-6)


def test_all_zero_observation_gives_head_of_beta() -> None:
    """A tagged agent's all-zero view: every norm outputs its shift beta (= 0 at init), so logits = head
    bias."""
    policy = BatchedTeamPolicy(3, seed=0)
    logits = policy(torch.zeros(3, 2, 10, 20, dtype=torch.uint8))
    for k in range(3):
        expected = policy.stacked("head.bias")[k].detach()
        torch.testing.assert_close(logits[k], expected.expand(2, -1), atol=0, rtol=0)


def test_state_extraction_and_loading() -> None:
    policy = BatchedTeamPolicy(4, seed=5)
    state = policy.member_state_dict(2)
    assert set(state) == set(PaperPolicy().state_dict())
    paper = policy.to_paper_policy(2)
    _, packed = random_obs(4, 3)
    x = torch.from_numpy(((packed[2].numpy()[:, None] >> np.arange(7)[:, None, None]) & 1).astype(np.float32))
    torch.testing.assert_close(paper(x), policy(packed)[2], atol=1e-5, rtol=1e-5)

    sub = policy.select_networks([3, 1])
    assert sub.num_members == 2
    torch.testing.assert_close(sub(packed[[3, 1]]), policy(packed)[[3, 1]], atol=1e-6, rtol=1e-6)
    rebuilt = BatchedTeamPolicy.from_network_states([policy.network_state_dict(k) for k in range(4)])
    torch.testing.assert_close(rebuilt(packed), policy(packed), atol=0, rtol=0)

    other = BatchedTeamPolicy(4, seed=6)
    other.load_network_state_dict(0, state)
    assert torch.equal(other.network_state_dict(0)["conv2.weight"], state["conv2.weight"])
    with pytest.raises(ValueError, match="missing"):
        other.load_network_state_dict(0, {k: v for k, v in state.items() if k != "head.bias"})
    bad = dict(state, **{"head.bias": torch.zeros(3)})
    with pytest.raises(ValueError, match="shape"):
        other.load_network_state_dict(0, bad)
    with pytest.raises(IndexError):
        other.network_state_dict(4)


def test_shared_parameters() -> None:
    policy = BatchedTeamPolicy(10, seed=1, share_parameters=True)
    assert policy.num_networks == 1 and policy.network_of(7) == 0
    _, packed = random_obs(10, 2)
    same = packed[:1].expand(10, -1, -1, -1).contiguous()
    out = policy(same)
    torch.testing.assert_close(out, out[:1].expand_as(out), atol=1e-6, rtol=1e-6)
    with pytest.raises(ValueError, match="divide"):
        BatchedTeamPolicy(10, members_per_network=3)


def test_input_validation() -> None:
    policy = BatchedTeamPolicy(3)
    with pytest.raises(ValueError, match="members"):
        policy(torch.zeros(4, 2, 10, 20, dtype=torch.uint8))
    with pytest.raises(ValueError, match="view"):
        policy(torch.zeros(3, 2, 10, 21, dtype=torch.uint8))
    with pytest.raises(ValueError, match="observations must be"):
        policy(torch.zeros(3, 2, 10))
    with pytest.raises(ValueError, match="norm"):
        BatchedTeamPolicy(3, norm="batch")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="num_members"):
        BatchedTeamPolicy(0)
