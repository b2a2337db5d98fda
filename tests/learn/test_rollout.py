"""Batched rollouts on the real engine: stored data, per-run sampling independence, zones, cultures,
actors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ctma.games.crossing.engine import CrossingVecEnv
from ctma.learn.networks import BatchedTeamPolicy
from ctma.learn.rollout import (
    PolicyActor,
    ZeroObservationLogits,
    action_probs,
    collect_rollout,
    inverse_cdf_sample,
)
from ctma.seeding import numpy_rng
from ctma.sims.zones import StaticZone

STEPS = 12


class RecordingEnv(CrossingVecEnv):
    """The real engine, recording target-zone changes as (frame, zone, envs)."""

    def __init__(self, *args, **kwargs) -> None:
        self.calls: list[tuple[int, object, object]] = []
        super().__init__(*args, **kwargs)

    def set_target_zone(self, zone, team=0, envs=None):  # type: ignore[no-untyped-def]
        self.calls.append((self.frame, zone, None if envs is None else list(envs)))
        super().set_target_zone(zone, team=team, envs=envs)


class SwitchAt:
    """A zone schedule: ``first`` before frame ``at``, then ``second``."""

    def __init__(self, first, second, at: int) -> None:  # type: ignore[no-untyped-def]
        self.first, self.second, self.at = first, second, at

    def zone_at(self, frame: int):  # type: ignore[no-untyped-def]
        return self.first if frame < self.at else self.second


def pacifist(events, env_rewards):  # type: ignore[no-untyped-def]
    return -1.0 * events.fired.astype(np.float32)


def test_rollout_stores_what_the_env_returned() -> None:
    env = CrossingVecEnv(2, episode_length=STEPS)
    policy = BatchedTeamPolicy(2 * env.num_agents, seeds=[1, 2])
    rollout = collect_rollout(
        env, policy, [2.0, 1.0], [numpy_rng(1, "a"), numpy_rng(2, "a")], STEPS, culture=pacifist
    )
    assert rollout.observations.shape == (STEPS, 2, 10, 10, 20) and rollout.observations.dtype == np.uint8
    assert rollout.actions.shape == (STEPS, 2, 10) and rollout.actions.dtype == np.int64
    assert rollout.env_rewards.dtype == np.float32 and rollout.culture_rewards.dtype == np.float32
    fired = (
        rollout.culture_rewards == -1.0
    )  # pacifist: -1 per laser actually fired (tagged agents cannot fire)
    assert (fired | (rollout.culture_rewards == 0)).all() and fired.any()
    assert (rollout.actions[fired] == 6).all()
    # Replaying the actions in a fresh env gives the stored observations and rewards.
    replay = CrossingVecEnv(2, episode_length=STEPS)
    obs = replay.reset(packed=True)
    apples = np.zeros((2, 10), dtype=np.int64)
    for t in range(STEPS):
        np.testing.assert_array_equal(rollout.observations[t], obs)
        step = replay.step(rollout.actions[t], packed=True)
        np.testing.assert_array_equal(rollout.env_rewards[t], step.rewards)
        apples += step.events.ate
        obs = step.observations
    np.testing.assert_array_equal(rollout.apples, apples)
    assert rollout.crossed().shape == (2,) and rollout.total_apples().tolist() == apples.sum(1).tolist()


def test_run_samples_do_not_depend_on_the_other_runs() -> None:
    """Run 1 of a two-run batch plays exactly what it plays alone (own networks, own generator)."""
    steps = 20
    both = collect_rollout(
        CrossingVecEnv(4, episode_length=steps),
        BatchedTeamPolicy(20, seeds=[5, 6]),
        [1.5, 2.0],
        [numpy_rng(5, "a"), numpy_rng(6, "a")],
        steps,
    )
    alone = collect_rollout(
        CrossingVecEnv(2, episode_length=steps),
        BatchedTeamPolicy(10, seed=6),
        [2.0],
        [numpy_rng(6, "a")],
        steps,
    )
    np.testing.assert_array_equal(both.actions[:, 2:], alone.actions)
    np.testing.assert_array_equal(both.observations[:, 2:], alone.observations)


def test_zone_schedule_is_applied_before_each_step_and_only_on_change() -> None:
    env = RecordingEnv(2, episode_length=STEPS)
    env.set_target_zone(((55, 5), (5, 5)))  # left over from a "previous episode"
    env.calls.clear()
    policy = BatchedTeamPolicy(20, seeds=[1, 2])
    schedule = SwitchAt(((20, 0), (5, 5)), ((30, 2), (5, 5)), at=4)
    collect_rollout(
        env, policy, [1.0, 1.0], [numpy_rng(1, "a"), numpy_rng(2, "a")], STEPS, zone_schedules=schedule
    )
    assert env.calls == [(0, ((20, 0), (5, 5)), None), (4, ((30, 2), (5, 5)), None)]
    assert env.target_zone(0) == ((30, 2), (5, 5))

    env.calls.clear()
    per_env = [StaticZone(((20, 1), (5, 5))), None]
    collect_rollout(
        env, policy, [1.0, 1.0], [numpy_rng(1, "a"), numpy_rng(2, "a")], STEPS, zone_schedules=per_env
    )
    assert env.calls == [(0, ((20, 1), (5, 5)), [0])]
    assert env.target_zone(1) == ((30, 2), (5, 5))  # untouched
    with pytest.raises(ValueError, match="zone schedules"):
        collect_rollout(
            env, policy, [1.0, 1.0], [numpy_rng(1, "a"), numpy_rng(2, "a")], 2, zone_schedules=[None]
        )


def test_zone_shows_in_observations_from_the_next_step() -> None:
    """Zone of frame 0 is set right after reset: the reset observation does not show it, step 0's does."""
    env = CrossingVecEnv(1, episode_length=STEPS, spawn_points=[(i, 0) for i in range(10)])
    policy = BatchedTeamPolicy(10, seed=0)
    zone = StaticZone(((0, 1), (5, 5)))  # right in front of the spawn row
    rollout = collect_rollout(env, policy, [1.0], [numpy_rng(0, "a")], 3, zone_schedules=zone)
    target_bit = 1 << 6
    assert not (rollout.observations[0] & target_bit).any()
    assert (rollout.observations[1] & target_bit).any()


def test_per_run_cultures() -> None:
    env = CrossingVecEnv(4, episode_length=STEPS)
    policy = BatchedTeamPolicy(20, seeds=[1, 2])

    def const(v):  # type: ignore[no-untyped-def]
        return lambda events, rewards: np.full(rewards.shape, v, dtype=np.float32)

    rollout = collect_rollout(
        env, policy, [1.0, 1.0], [numpy_rng(1, "a"), numpy_rng(2, "a")], 5, culture=[const(1.0), const(-2.0)]
    )
    assert (rollout.culture_rewards[:, :2] == 1.0).all() and (rollout.culture_rewards[:, 2:] == -2.0).all()


def test_inverse_cdf_by_hand() -> None:
    probs = np.array([0.2, 0.3, 0.0, 0.5])
    u = np.array([0.0, 0.1, 0.2, 0.49, 0.5, 0.99, 0.999999])
    assert inverse_cdf_sample(np.broadcast_to(probs, (7, 4)), u).tolist() == [0, 0, 1, 1, 3, 3, 3]
    # An action with zero probability is never chosen; rounding slack at the top goes to the last action.
    assert inverse_cdf_sample(np.array([0.5, 0.4999999]), np.array(0.9999999)).item() == 1


def test_rollout_argument_checks() -> None:
    env = CrossingVecEnv(3, episode_length=STEPS)
    policy = BatchedTeamPolicy(20)
    with pytest.raises(ValueError, match="split evenly"):
        collect_rollout(env, policy, [1.0, 1.0], [numpy_rng(0), numpy_rng(1)], 2)
    env = CrossingVecEnv(2, episode_length=STEPS)
    with pytest.raises(ValueError, match="temperatures"):
        collect_rollout(env, policy, [1.0], [numpy_rng(0), numpy_rng(1)], 2)
    with pytest.raises(ValueError, match="members"):
        collect_rollout(env, BatchedTeamPolicy(10), [1.0, 1.0], [numpy_rng(0), numpy_rng(1)], 2)


def test_policy_actor() -> None:
    policy = BatchedTeamPolicy(10, seed=3)
    env = CrossingVecEnv(3)
    obs = env.reset(packed=True)
    a1 = PolicyActor(policy, 1.5, seed=9)(obs)
    a2 = PolicyActor(policy, 1.5, seed=9)(obs)
    assert a1.shape == (3, 10) and a1.dtype == np.int64 and ((0 <= a1) & (a1 < 8)).all()
    np.testing.assert_array_equal(a1, a2)
    probs = PolicyActor(policy, 1.5).probs(obs)
    np.testing.assert_allclose(probs.sum(-1), 1.0, rtol=1e-5)
    with torch.no_grad():
        logits = policy(torch.from_numpy(obs).transpose(0, 1)).transpose(0, 1)
    np.testing.assert_allclose(probs, torch.softmax(logits / 1.5, -1).numpy(), rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="packed_obs"):
        PolicyActor(policy)(obs[:, :5])
    with pytest.raises(ValueError, match="temperature"):
        PolicyActor(policy, 0.0)


@pytest.mark.parametrize("share", [False, True], ids=["own-networks", "shared-network"])
@pytest.mark.parametrize("stable_norm", [True, False], ids=["stable-norm", "plain-norm"])
def test_skipping_tagged_members_gives_the_full_forward_probabilities(share: bool, stable_norm: bool) -> None:
    runs, steps = 3, 120
    env = CrossingVecEnv(runs, episode_length=steps)
    members = runs * env.num_agents
    if share:  # one network per run, its agents as extra samples
        policy = BatchedTeamPolicy(
            members, seeds=list(range(runs)), members_per_network=env.num_agents, stable_norm=stable_norm
        )
    else:
        policy = BatchedTeamPolicy(members, seeds=list(range(members)), stable_norm=stable_norm)
    rngs = [numpy_rng(r, "skip") for r in range(runs)]
    rollout = collect_rollout(env, policy, [1.0] * runs, rngs, steps, skip_tagged=True)
    tagged = ~rollout.observations.reshape(steps, runs, env.num_agents, -1).any(axis=-1)
    assert tagged.any() and not tagged.all()  # the random team tags each other: both kinds of member occur
    temps = torch.ones(policy.num_members)
    zero_logits = ZeroObservationLogits(policy)
    for t in range(steps):
        full = action_probs(policy, rollout.observations[t], temps, runs)
        skipped = action_probs(policy, rollout.observations[t], temps, runs, zero_logits)
        np.testing.assert_allclose(skipped, full, rtol=0, atol=2e-6)
        # A tagged member's probabilities are its network's probabilities of the all-zero observation.
        alone = torch.softmax(zero_logits.logits, dim=-1).numpy()
        for r, i in zip(*np.nonzero(tagged[t]), strict=True):
            network = policy.network_of(r * env.num_agents + i)
            np.testing.assert_array_equal(skipped[r, 0, i], alone[network])


def test_rollout_with_skipped_tagged_members_matches_the_full_rollout_in_distribution() -> None:
    """Same seeds, both forwards: the sampled actions agree wherever the probabilities' rounding does not
    move a uniform across a CDF boundary, i.e. (nearly) everywhere."""
    steps = 60
    results = []
    for skip in (False, True):
        env = CrossingVecEnv(2, episode_length=steps)
        policy = BatchedTeamPolicy(2 * env.num_agents, seeds=[3, 4])
        rngs = [numpy_rng(1, "b"), numpy_rng(2, "b")]
        results.append(collect_rollout(env, policy, [1.0, 1.0], rngs, steps, skip_tagged=skip))
    same = (results[0].actions == results[1].actions).mean()
    assert same > 0.99, same
