"""Networks shared by groups of agents (``network_groups``: one per team or per role): the gradient maths, and
that one network per agent stays today's computation bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ctma.learn.networks import BatchedTeamPolicy
from ctma.learn.reinforce import ReinforceConfig, make_optimizer, policy_gradient_step
from ctma.learn.trainer import MultiRunTrainer, agent_networks

SIZES = {"in_layers": 3, "num_actions": 4, "view_width": 5, "view_depth": 5}
TEAMS = [0, 1, 0, 1, 1]  # interleaved teams of different sizes: the free mapping
GAME = {"num_agents": 5, "teams": TEAMS}  # a Crossing with two teams
STEPS = 12


def samples(members: int, count: int = 9, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Random unpacked observations (some all zero, as tagged agents see), actions and weights."""
    rng = np.random.default_rng(seed)
    obs = rng.integers(0, 2, size=(count, members, SIZES["in_layers"], 5, 5)).astype(np.float32)
    obs[::3, 1] = 0.0
    actions = rng.integers(0, SIZES["num_actions"], size=(count, members))
    weights = rng.normal(size=(count, members)).astype(np.float32)
    return torch.from_numpy(obs), torch.from_numpy(actions), torch.from_numpy(weights)


def gradients(policy: BatchedTeamPolicy, batch: tuple[torch.Tensor, ...], **options: bool) -> dict[str, torch.Tensor]:
    """Each stacked parameter's gradient (num_networks, ...) of one update's loss (no clipping); the conv biases
    that ``stable_norm`` leaves out of the computation have none."""
    optimizer = make_optimizer(policy, lr=1e-3)
    policy_gradient_step(policy, optimizer, *batch, temperatures=1.5, max_grad_norm=None, **options)
    return {name: p.grad.clone() for name, p in policy.stacked_parameters() if p.grad is not None}


@pytest.mark.parametrize("options", [{}, {"dedup_tagged": True}, {"dedup_tagged": True, "dedup_observations": True}])
def test_a_shared_networks_gradient_is_the_sum_of_its_members(options: dict[str, bool]) -> None:
    grouped = BatchedTeamPolicy(len(TEAMS), seed=4, member_networks=TEAMS, **SIZES)
    assert grouped.num_networks == 2 and grouped.members_per_network == 0
    # One network per member, each a copy of its group's network: the same forward, one gradient per member.
    alone = BatchedTeamPolicy.from_network_states(
        [grouped.network_state_dict(team) for team in TEAMS], view_width=5, view_depth=5
    )
    batch = samples(len(TEAMS))
    shared, single = gradients(grouped, batch, **options), gradients(alone, batch, **options)
    assert set(shared) == set(single) and {"conv1.weight", "head.weight", "norm3.bias"} <= set(shared)
    for name, grad in shared.items():
        assert grad.abs().sum() > 0, name
        for team in (0, 1):
            members = [m for m, t in enumerate(TEAMS) if t == team]
            torch.testing.assert_close(grad[team], single[name][members].sum(dim=0), rtol=1e-5, atol=1e-6)


def test_a_shared_networks_loss_is_the_sum_of_its_members() -> None:
    grouped = BatchedTeamPolicy(len(TEAMS), seed=1, member_networks=TEAMS, **SIZES)
    alone = BatchedTeamPolicy.from_network_states(
        [grouped.network_state_dict(team) for team in TEAMS], view_width=5, view_depth=5
    )
    batch = samples(len(TEAMS), seed=3)
    _, loss = policy_gradient_step(grouped, make_optimizer(grouped, 1e-3), *batch, temperatures=1.0)
    _, member_loss = policy_gradient_step(alone, make_optimizer(alone, 1e-3), *batch, temperatures=1.0)
    expected = torch.stack([member_loss[[m for m, t in enumerate(TEAMS) if t == k]].sum() for k in (0, 1)])
    torch.testing.assert_close(loss, expected, rtol=1e-5, atol=1e-5)


def test_a_free_mapping_acts_with_each_members_group_network() -> None:
    grouped = BatchedTeamPolicy(len(TEAMS), seed=2, member_networks=TEAMS, **SIZES)
    obs = samples(len(TEAMS))[0]
    logits = grouped.forward_batch_major(obs)
    for member, team in enumerate(TEAMS):
        own = grouped.to_paper_policy(team)(obs[:, member])
        torch.testing.assert_close(logits[:, member], own, rtol=1e-5, atol=1e-5)
    assert [grouped.network_of(m) for m in range(len(TEAMS))] == TEAMS


def test_block_mappings_are_the_members_per_network_policy_bit_for_bit() -> None:
    obs = samples(6)[0]
    for mapping, per in (([0, 1, 2, 3, 4, 5], 1), ([0, 0, 0, 1, 1, 1], 3), ([0] * 6, 6)):
        mapped = BatchedTeamPolicy(6, seed=5, member_networks=mapping, **SIZES)
        blocks = BatchedTeamPolicy(6, seed=5, members_per_network=per, **SIZES)
        assert mapped.member_networks is None and mapped.members_per_network == per
        assert torch.equal(mapped.forward_batch_major(obs), blocks.forward_batch_major(obs))


def test_one_network_per_agent_trains_bit_identically_to_the_default() -> None:
    explicit = MultiRunTrainer([7, 8], {"network_groups": list(range(5))}, env=GAME, steps=STEPS, culture="pacifist")
    default = MultiRunTrainer([7, 8], {}, env=GAME, steps=STEPS, culture="pacifist")
    for _ in range(2):
        assert explicit.train_episode()[1]["loss"] == default.train_episode()[1]["loss"]
    for (_, p), (_, q) in zip(explicit.policy.stacked_parameters(), default.policy.stacked_parameters(), strict=True):
        assert torch.equal(p, q)


def test_one_network_per_team_in_training() -> None:
    trainer = MultiRunTrainer([3, 4], {"network_groups": "team"}, env=GAME, steps=STEPS, culture="pacifist")
    assert trainer.networks_per_run == 2 and trainer.agent_networks == TEAMS
    before = [trainer.policy.network_state_dict(k)["head.weight"] for k in range(4)]
    metrics = trainer.train_episode()
    assert [len(m["loss"]) for m in metrics] == [2, 2]
    for k in range(4):  # every team's network learned
        assert not torch.equal(before[k], trainer.policy.network_state_dict(k)["head.weight"])
    # Run 1's policy alone: its agents act with their team's network of run 1 (networks 2 and 3).
    team_policy = trainer.policy_for_run(1)
    assert team_policy.num_networks == 2
    for member, team in enumerate(TEAMS):
        mine = team_policy.member_state_dict(member)["head.weight"]
        torch.testing.assert_close(mine, trainer.policy.network_state_dict(2 + team)["head.weight"])
    # A checkpoint restores it exactly.
    resumed = MultiRunTrainer([3, 4], {"network_groups": "team"}, env=GAME, steps=STEPS, culture="pacifist")
    resumed.load_state_dict(trainer.state_dict())
    assert trainer.train_episode()[0]["loss"] == resumed.train_episode()[0]["loss"]


def test_network_groups_by_role() -> None:
    roles = [0, 0, 0, 1, 1, 1]  # e.g. three scouts and three gatherers of one team
    trainer = MultiRunTrainer([0, 1], {"network_groups": roles}, env={"num_agents": 6}, steps=STEPS)
    # Blocks of one size over both runs: the members_per_network policy's batched forward.
    assert trainer.policy.num_networks == 4 and trainer.policy.member_networks is None
    assert trainer.policy.members_per_network == 3
    assert [len(m["grad_norm"]) for m in trainer.train_episode()] == [2, 2]
    assert trainer.agent_networks == roles


def test_bad_network_groups_are_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match="share_parameters .* or network_groups, not both"):
        ReinforceConfig(share_parameters=True, network_groups="team")
    with pytest.raises(ValueError, match=r"must use every group 0..2; unused: \[1\]"):
        ReinforceConfig(network_groups=[0, 2, 2])
    with pytest.raises(ValueError, match="holds 3 group indices, the game has 5 agents"):
        MultiRunTrainer([0], {"network_groups": [0, 1, 1]}, env=GAME, steps=STEPS)
    with pytest.raises(ValueError, match="network_groups='team' needs the game's team_of"):
        agent_networks("team", type("Bare", (), {"num_agents": 2})())
    with pytest.raises(ValueError, match=r"member_networks must use every network 0..2; unused: \[1\]"):
        BatchedTeamPolicy(3, member_networks=[0, 2, 2], **SIZES)
    with pytest.raises(ValueError, match="one network per member"):
        BatchedTeamPolicy(3, member_networks=[0, 1], **SIZES)
