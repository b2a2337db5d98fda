"""TorchRL's PettingZooWrapper on the Crossing: a full random episode with tags and respawns, every info field
stacked into a tensor, and the rollout being the same game as the plain env played with the same actions."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl", reason="TorchRL is not installed (pip install -e '.[test]')")

from torchrl.envs import PettingZooWrapper  # noqa: E402  (after the skip)

from ctma.games.crossing import parallel_env  # noqa: E402
from ctma.games.crossing.crossing_v0 import INFO_KEYS  # noqa: E402

MAX_CYCLES = 120  # long enough for tags (random lasers) and the 24-step respawns that follow them


@pytest.fixture(scope="module")
def rollout():
    torch.manual_seed(0)
    env = PettingZooWrapper(
        env=parallel_env(max_cycles=MAX_CYCLES), categorical_actions=True, return_state=True
    )
    data = env.rollout(MAX_CYCLES + 50, break_when_any_done=True)  # random actions from the action spec
    env.close()
    return data


def test_a_full_episode_with_tags_and_respawns(rollout) -> None:
    assert rollout.batch_size == torch.Size([MAX_CYCLES])
    assert (
        rollout["next", "agent", "truncated"][-1].all()
        and not rollout["next", "agent", "truncated"][:-1].any()
    )
    assert not rollout["next", "agent", "terminated"].any()
    info = rollout["next", "agent", "info"]
    assert set(info.keys()) == set(INFO_KEYS)
    assert info["position"].shape == info["ate_position"].shape == (MAX_CYCLES, 10, 2)
    assert rollout["next", "agent", "observation"].shape == (MAX_CYCLES, 10, 7, 10, 20)
    assert rollout["next", "state"].shape == (MAX_CYCLES, 7, 60, 20)
    in_play = info["in_play"].bool()
    assert info["tagged"].sum() > 0
    respawned = in_play[1:] & ~in_play[:-1]
    assert respawned.any(), "some tagged agent respawned within the episode"
    off_map = (info["position"] == -1).all(-1)
    assert torch.equal(off_map, ~in_play)


def test_the_rollout_is_the_game_the_plain_env_plays(rollout) -> None:
    par = parallel_env(max_cycles=MAX_CYCLES)
    par.reset()
    actions = rollout["agent", "action"].numpy()
    info = rollout["next", "agent", "info"]
    for t in range(MAX_CYCLES):
        observations, rewards, _, _, infos = par.step(
            {f"agent_{i}": int(a) for i, a in enumerate(actions[t])}
        )
        for i, agent in enumerate(par.possible_agents):
            np.testing.assert_array_equal(
                rollout["next", "agent", "observation"][t, i].numpy(), observations[agent]
            )
            assert float(rollout["next", "agent", "reward"][t, i]) == rewards[agent]
            for key in INFO_KEYS:
                expected = torch.as_tensor(infos[agent][key], dtype=torch.float32)
                assert torch.equal(info[key][t, i], expected), (t, agent, key)
    assert par.agents == []
