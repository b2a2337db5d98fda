"""The multi-run trainer: the paper's loop, determinism, runs independent of the batch, resume, actors,
callbacks."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
import torch

import ctma.learn.trainer as trainer_module
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.learn.reinforce import ReinforceConfig
from ctma.learn.trainer import MultiRunTrainer, PaperLoopTrainer
from ctma.sims.zones import StaticZone

SMALL = {"num_agents": 4}
STEPS = 25


def params_close(a: MultiRunTrainer, b: MultiRunTrainer, runs_a, runs_b, atol: float = 1e-5) -> None:  # type: ignore[no-untyped-def]
    for ra, rb in zip(runs_a, runs_b, strict=True):
        for na, nb in zip(a.run_networks(ra), b.run_networks(rb), strict=True):
            sa, sb = a.policy.network_state_dict(na), b.policy.network_state_dict(nb)
            for name in sa:
                torch.testing.assert_close(
                    sa[name], sb[name], atol=atol, rtol=1e-5, msg=f"{name} run {ra}/{rb}"
                )


def params_equal(a: MultiRunTrainer, b: MultiRunTrainer) -> bool:
    return all(
        torch.equal(p, q)
        for (_, p), (_, q) in zip(a.policy.stacked_parameters(), b.policy.stacked_parameters(), strict=True)
    )


def test_one_run_is_the_papers_sequential_loop() -> None:
    """1 run x 1 env equals the per-agent loop (batch-1 forwards, one torch Adam per agent,
    clip_grad_norm_)."""
    config = {"t0": 2.0, "episodes": 10}
    fast = MultiRunTrainer([3], config, env=SMALL, steps=STEPS, culture="pacifist")
    slow = PaperLoopTrainer(3, config, env=SMALL, steps=STEPS, culture="pacifist")
    for _ in range(3):
        mine = fast.train_episode()[0]
        ref = slow.train_episode()
        assert mine["env_reward"] == ref["env_reward"] and mine["culture_reward"] == ref["culture_reward"]
        assert mine["temperature"] == ref["temperature"] and mine["crossed"] == ref["crossed"]
        np.testing.assert_allclose(mine["grad_norm"], ref["grad_norm"], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(mine["loss"], ref["loss"], rtol=1e-4, atol=1e-4)
    for i, policy in enumerate(slow.policies):
        for name, value in policy.state_dict().items():
            torch.testing.assert_close(fast.policy.network_state_dict(i)[name], value, atol=1e-5, rtol=1e-5)


class FirstStepsPacifist:
    """A stateful culture: -1 per laser shot, only in the first 5 steps of an episode (needs ``reset``)."""

    def __init__(self) -> None:
        self.step = 0

    def reset(self) -> None:
        self.step = 0

    def __call__(self, events, env_rewards):  # type: ignore[no-untyped-def]
        self.step += 1
        return -1.0 * events.fired.astype(np.float32) * (self.step <= 5)


def test_both_loops_tell_a_stateful_culture_that_an_episode_starts() -> None:
    config = {"t0": 2.0, "episodes": 10}
    fast = MultiRunTrainer([3], config, env=SMALL, steps=STEPS, culture=FirstStepsPacifist())
    slow = PaperLoopTrainer(3, config, env=SMALL, steps=STEPS, culture=FirstStepsPacifist())
    shaped = []
    for _ in range(3):
        mine, ref = fast.train_episode()[0], slow.train_episode()
        assert mine["culture_reward"] == ref["culture_reward"]
        shaped.append(ref["culture_reward"])
    assert fast.cultures.step == slow.culture.step == STEPS  # reset at each episode's start, then STEPS calls
    assert any(shaped)  # the culture did shape rewards


def test_same_seed_same_result_different_seed_different() -> None:
    runs = [MultiRunTrainer([s], {"t0": 1.5}, env=SMALL, steps=STEPS, culture="pacifist") for s in (1, 1, 2)]
    metrics = [[t.train_episode() for _ in range(2)] for t in runs]
    assert metrics[0] == metrics[1]
    assert params_equal(runs[0], runs[1])
    assert not params_equal(runs[0], runs[2])
    assert metrics[0] != metrics[2]


def test_run_in_a_batch_equals_run_alone() -> None:
    configs = [ReinforceConfig(t0=1.0), ReinforceConfig(t0=2.0, lr=2e-3, gamma=0.9), ReinforceConfig(t0=1.5)]
    batch = MultiRunTrainer([10, 11, 12], configs, env=SMALL, steps=STEPS, culture="pacifist")
    alone = MultiRunTrainer([11], configs[1], env=SMALL, steps=STEPS, culture="pacifist")
    for _ in range(3):
        in_batch = batch.train_episode()[1]
        single = alone.train_episode()[0]
        assert in_batch["env_reward"] == single["env_reward"] and in_batch["crossed"] == single["crossed"]
        assert in_batch["temperature"] == single["temperature"]
        np.testing.assert_allclose(in_batch["grad_norm"], single["grad_norm"], rtol=1e-4, atol=1e-4)
    params_close(batch, alone, [1], [0])


def test_resume_is_bit_identical() -> None:
    def make() -> MultiRunTrainer:
        return MultiRunTrainer([4, 5], {"t0": 2.0}, env=SMALL, steps=STEPS, culture="pacifist")

    first = make()
    for _ in range(2):
        first.train_episode()
    state = first.state_dict()
    # Tensors plus JSON-able metadata only; it survives torch.save / torch.load(weights_only=True).
    assert all(isinstance(v, torch.Tensor) for v in state["tensors"].values())
    json.dumps(state["meta"])
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    loaded = torch.load(buffer, weights_only=True)

    expected = [first.train_episode() for _ in range(2)]
    resumed = make()
    resumed.load_state_dict(loaded)
    assert resumed.episode == 2
    got = [resumed.train_episode() for _ in range(2)]
    assert got == expected
    assert params_equal(first, resumed)


def test_run_state_moves_between_trainers() -> None:
    batch = MultiRunTrainer([4, 5], {"t0": 2.0}, env=SMALL, steps=STEPS, culture="pacifist")
    batch.train_episode()
    single = MultiRunTrainer([5], {"t0": 2.0}, env=SMALL, steps=STEPS, culture="pacifist")
    single.load_state_dict(batch.run_state_dict(1))
    assert single.episode == 1 and single.crossed_ema == [batch.crossed_ema[1]]
    a, b = batch.train_episode()[1], single.train_episode()[0]
    assert a["env_reward"] == b["env_reward"]
    params_close(batch, single, [1], [0])
    # And back into a slot of the batch.
    batch.load_run_state_dict(0, single.run_state_dict(0))
    params_close(batch, single, [0], [0], atol=0)
    with pytest.raises(ValueError, match="runs"):
        single.load_state_dict(batch.state_dict())
    other = MultiRunTrainer([5], {"t0": 1.0}, env=SMALL, steps=STEPS)
    with pytest.raises(ValueError, match="config"):
        other.load_state_dict(single.state_dict())
    with pytest.raises(ValueError, match="format"):
        other.load_state_dict({"format": "something else"})


def test_policy_for_run_and_actor() -> None:
    trainer = MultiRunTrainer([1, 2], [{"t0": 2.0, "episodes": 4}, {"t0": 1.0}], env=SMALL, steps=5)
    assert trainer.last_temperature(0) == 2.0
    trainer.train_episode()
    trainer.train_episode()
    assert trainer.last_temperature(0) == pytest.approx(2.0 - 1 / 4)  # episode index 1's temperature
    policy = trainer.policy_for_run(1)
    assert policy.num_members == 4
    for name, value in policy.network_state_dict(2).items():
        assert torch.equal(value, trainer.policy.network_state_dict(6)[name])
    actor = trainer.actor(0, seed=3)
    assert actor.temperature == trainer.last_temperature(0)
    env = CrossingVecEnv(3, **SMALL)
    actions = actor(env.reset(packed=True))
    assert actions.shape == (3, 4)
    np.testing.assert_array_equal(actions, trainer.actor(0, seed=3)(env.reset(packed=True)))
    with pytest.raises(IndexError):
        trainer.policy_for_run(2)


def test_callbacks_and_metrics() -> None:
    seen: list[list[dict]] = []

    def stop_after_two(metrics: list[dict]) -> bool:
        seen.append(metrics)
        return len(seen) < 2

    trainer = MultiRunTrainer([1, 2], {"t0": 2.0}, env=SMALL, steps=8, callbacks=[stop_after_two])
    history = trainer.train(5)
    assert len(history) == 2 and len(seen) == 2 and trainer.episode == 2
    first, second = seen[0][0], seen[1][0]
    assert first["episode"] == 0 and second["episode"] == 1 and first["run"] == 0 and seen[0][1]["seed"] == 2
    assert len(first["env_reward"]) == 4 and len(first["grad_norm"]) == 4
    assert first["crossed_ema"] == first["crossed"]
    assert second["crossed_ema"] == pytest.approx(0.99 * first["crossed"] + 0.01 * second["crossed"])
    json.dumps(seen)


def test_several_envs_per_run_average_the_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    captured = {}
    real = trainer_module.policy_gradient_step

    def spy(policy, optimizer, obs, actions, weights, *args, **kwargs):  # type: ignore[no-untyped-def]
        captured["weights"] = weights.clone()
        return real(policy, optimizer, obs, actions, weights, *args, **kwargs)

    monkeypatch.setattr(trainer_module, "policy_gradient_step", spy)
    for aggregation, scale in (("mean", 0.5), ("sum", 1.0)):
        trainer = MultiRunTrainer(
            [1], {"episode_aggregation": aggregation}, env=SMALL, steps=10, envs_per_run=2, culture="pacifist"
        )
        metrics = trainer.train_episode()[0]
        rollout = trainer.last_rollout
        assert rollout is not None and rollout.actions.shape == (10, 2, 4)
        g = trainer_module.discounted_returns(rollout.rewards(), 0.99)
        z = trainer_module.normalize_returns(torch.from_numpy(g)) * scale  # (T, B, N)
        torch.testing.assert_close(captured["weights"], z.reshape(20, 4))
        expected = rollout.env_rewards.sum(0).mean(0)
        np.testing.assert_allclose(metrics["env_reward"], expected, rtol=1e-6)


def test_shared_parameters_and_zone_schedules() -> None:
    trainer = MultiRunTrainer(
        [1, 2],
        {"share_parameters": True},
        env=SMALL,
        steps=6,
        culture="pacifist_follower",
        zone_schedule=[StaticZone(((0, 1), (5, 5))), None],
    )
    assert trainer.policy.num_networks == 2 and trainer.networks_per_run == 1
    metrics = trainer.train_episode()
    assert len(metrics[0]["grad_norm"]) == 1
    assert trainer.env.target_zone(0) == ((0, 1), (5, 5)) and trainer.env.target_zone(1) is None
    assert trainer.policy_for_run(1).num_networks == 1


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="seeds"):
        MultiRunTrainer([], env=SMALL)
    with pytest.raises(ValueError, match="steps"):
        MultiRunTrainer([1], env=SMALL, steps=0)
    with pytest.raises(ValueError, match="share 'norm'"):
        MultiRunTrainer([1, 2], [{"norm": "none"}, {}], env=SMALL)
    with pytest.raises(ValueError, match="configs"):
        MultiRunTrainer([1, 2], [{}, {}, {}], env=SMALL)
    with pytest.raises(ValueError, match="envs"):
        MultiRunTrainer([1, 2], env=CrossingVecEnv(3, **SMALL))
    with pytest.raises(ValueError, match="cultures"):
        MultiRunTrainer([1, 2], env=SMALL, culture=["pacifist"])
    from ctma.config import ConfigError

    with pytest.raises(ConfigError, match="gamma"):
        MultiRunTrainer([1], {"gamma": 2.0}, env=SMALL)


@pytest.mark.slow
def test_pacifist_agents_learn_to_stop_firing() -> None:
    """A short learning check: under the pacifist culture (-1 per laser) the laser penalty shrinks."""
    trainer = MultiRunTrainer([0], {"t0": 1.0}, steps=100, culture="pacifist")
    history = trainer.train(60)
    penalty = [float(np.mean(m[0]["culture_reward"])) for m in history]
    assert np.mean(penalty[-10:]) > np.mean(penalty[:10]) + 2.0, penalty


def test_tagged_steps_once_is_the_plain_update_in_training() -> None:
    """learn.dedup_tagged (the default) trains like the plain update: 2 runs x 2 envs, same episode, same
    update to float rounding."""

    def make(dedup: bool) -> MultiRunTrainer:
        config = {"t0": 1.5, "dedup_tagged": dedup}
        return MultiRunTrainer([6, 7], config, env=SMALL, steps=STEPS, envs_per_run=2, culture="pacifist")

    assert ReinforceConfig().dedup_tagged
    fast, plain = make(True), make(False)
    mine, ref = fast.train_episode(), plain.train_episode()
    tagged = (fast.last_rollout.observations.reshape(STEPS, 4, 4, -1).max(-1) == 0).mean()
    assert tagged > 0.05  # the episode has tagged steps to deduplicate
    for a, b in zip(mine, ref, strict=True):
        assert a["env_reward"] == b["env_reward"]
        np.testing.assert_allclose(a["grad_norm"], b["grad_norm"], rtol=1e-5)
        np.testing.assert_allclose(a["loss"], b["loss"], rtol=1e-5, atol=1e-5)
    params_close(fast, plain, [0, 1], [0, 1], atol=1e-6)
    with pytest.raises(ValueError, match="dedup_tagged"):
        MultiRunTrainer([1, 2], [{"dedup_tagged": True}, {"dedup_tagged": False}], env=SMALL, steps=STEPS)
