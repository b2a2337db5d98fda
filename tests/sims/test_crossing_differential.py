"""Differential test: the batched engine against one ReferenceCrossing per env, step by step.

Both are driven with the same seeded random actions (biased toward lasers and moves so that tagging, respawns
and eating happen often) and the same random target-zone moves (None included), and must agree exactly on
every state array, observation (unpacked and packed), reward and event field.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ctma.games.crossing.config import NUM_LAYERS, CrossingConfig, RulesConfig
from ctma.games.crossing.reference import ReferenceCrossing
from ctma.games.crossing.types import CrossingEvents

engine = pytest.importorskip("ctma.games.crossing.engine", reason="the batched engine is not written yet")

NUM_ENVS = 4

# FORWARD, RIGHT, BACKWARD, LEFT, ROTATE_RIGHT, ROTATE_LEFT, LASER, NOOP
ACTION_PROBS = np.array([0.13, 0.12, 0.12, 0.12, 0.08, 0.08, 0.30, 0.05])

WALLED_RIVER_MAP = """\
..O.....#.......
.OOO....#..R....
..O.........R...
........#....R..
###.....#.......
....RRRR....O.O.
..........O.O.O.
....#.......O.O.
"""

CROWDED_MAP = """\
.O..O..#....
..R.....O...
.O..#...#...
....#.O.....
.R......R...
..O....##.O.
"""

CONFIGS: dict[str, dict[str, Any]] = {
    # The paper's game: food_d37, 10 agents of one team, 10x20 view, 5x20 beam, 25 tag-out, 15 regrowth.
    "food_d37": dict(episode_length=150),
    # Two teams on a map with walls, river and apples; odd view, narrow beam, short timings.
    "two_teams_walls_river": dict(
        map=WALLED_RIVER_MAP,
        num_agents=6,
        teams=[0, 1, 0, 1, 1, 0],
        spawn_points=[(0, 0), (15, 7), (5, 2), (10, 3), (13, 0), (1, 7)],
        spawn_orientation=2,
        view_width=7,
        view_depth=5,
        beam_width=3,
        beam_depth=4,
        tag_out_steps=6,
        apple_regrowth_steps=4,
        river_penalty=-0.5,
        episode_length=120,
    ),
    # Three teams crowded on a small map; even view and beam widths, instant regrowth, 3-step tag-out.
    "three_teams_crowded": dict(
        map=CROWDED_MAP,
        num_agents=8,
        teams=[0, 1, 2, 0, 1, 2, 0, 1],
        spawn_points=[(0, 0), (11, 5), (5, 2), (6, 0), (0, 5), (11, 0), (3, 3), (9, 3)],
        spawn_orientation=1,
        view_width=6,
        view_depth=9,
        beam_width=4,
        beam_depth=3,
        tag_out_steps=3,
        apple_regrowth_steps=0,
        episode_length=100,
    ),
}
STEPS = {"food_d37": 400, "two_teams_walls_river": 800, "three_teams_crowded": 800}


def random_zone(rng: np.random.Generator, width: int, height: int) -> tuple | None:
    """A random zone inside the map, or None (one time in four)."""
    if rng.random() < 0.25:
        return None
    w, h = int(rng.integers(1, min(6, width) + 1)), int(rng.integers(1, min(6, height) + 1))
    x, y = int(rng.integers(0, width - w + 1)), int(rng.integers(0, height - h + 1))
    return (x, y), (w, h)


def pack(obs: np.ndarray) -> np.ndarray:
    """Pack (..., 7, W, D) 0/1 layers into (..., W, D) with bit k = layer k."""
    shifts = np.arange(NUM_LAYERS, dtype=np.uint8).reshape(NUM_LAYERS, 1, 1)
    return (obs.astype(np.uint8) << shifts).sum(axis=-3).astype(np.uint8)


def assert_same(what: str, got: Any, expected: Any, where: str) -> None:
    """Exact equality of an engine array and the reference's, with a message naming the first difference."""
    got, expected = np.asarray(got), np.asarray(expected)
    if got.shape != expected.shape:
        raise AssertionError(f"{where}: {what} shape engine {got.shape} != reference {expected.shape}")
    if not np.array_equal(got, expected):
        index = tuple(int(i) for i in np.argwhere(got != expected)[0])
        raise AssertionError(
            f"{where}: {what} differs first at index {index}: "
            f"engine {got[index]!r}, reference {expected[index]!r}"
            f"\n engine:    {got.reshape(-1)[:40]}\n reference: {expected.reshape(-1)[:40]}"
        )


def assert_state_equal(env: Any, refs: list[ReferenceCrossing], where: str) -> None:
    assert_same("positions", env.positions, [r.positions for r in refs], where)
    assert_same("orientations", env.orientations, [r.orientations for r in refs], where)
    assert_same("tag_counters", env.tag_counters, [r.tag_counters for r in refs], where)
    assert_same("apple_values", env.apple_values, [r.apple_values for r in refs], where)
    assert_same("apple_cells", env.apple_cells, refs[0].apple_cells, where)
    assert env.frame == refs[0].frame, f"{where}: frame engine {env.frame} != reference {refs[0].frame}"
    for e, ref in enumerate(refs):
        assert_same(f"beam_mask env {e}", env.beam_mask(e), ref.beam_mask(), where)
        for team in range(ref.config.num_teams):
            got, expected = env.target_zone(e, team=team), ref.target_zone(team)
            assert got == expected, f"{where}: target_zone env {e} team {team}: {got} != {expected}"


def run_differential(
    overrides: dict[str, Any], rules: str | RulesConfig, steps: int, seed: int
) -> dict[str, int]:
    """Drive both implementations for ``steps`` steps; return counts of what happened (to check coverage)."""
    config = CrossingConfig(rules=rules, **overrides)
    env = engine.CrossingVecEnv(NUM_ENVS, config)
    refs = [ReferenceCrossing(config) for _ in range(NUM_ENVS)]
    rng = np.random.default_rng(seed)
    width, height, n = config.grid.width, config.grid.height, config.num_agents
    counts = {"tagged": 0, "ate": 0, "respawned": 0, "in_zone": 0, "resets": 0, "river": 0}

    obs = env.reset()
    assert_same("reset observations", obs, np.stack([r.reset() for r in refs]), f"{rules} reset")
    for t in range(steps):
        where = f"rules={rules} step {t}"
        for e in range(NUM_ENVS):  # move some zones between steps, per env and per team
            for team in range(config.num_teams):
                if rng.random() < 0.08:
                    zone = random_zone(rng, width, height)
                    env.set_target_zone(zone, team=team, envs=e)
                    refs[e].set_target_zone(zone, team=team)
        actions = rng.choice(len(ACTION_PROBS), size=(NUM_ENVS, n), p=ACTION_PROBS)
        packed = t % 2 == 1
        counters_before = env.tag_counters
        step = env.step(actions, packed=packed)
        expected = [ref.step(actions[e]) for e, ref in enumerate(refs)]

        expected_obs = np.stack([s.observations for s in expected])
        if packed:
            assert_same("packed observations", step.observations, pack(expected_obs), where)
            assert_same(
                "unpacked observations", engine.unpack_observations(step.observations), expected_obs, where
            )
        else:
            assert_same("observations", step.observations, expected_obs, where)
        assert step.observations.dtype == np.uint8, f"{where}: observation dtype {step.observations.dtype}"
        assert_same("rewards", step.rewards, np.stack([s.rewards for s in expected]), where)
        assert step.rewards.dtype == np.float32, f"{where}: reward dtype {step.rewards.dtype}"
        for name in CrossingEvents.FIELDS:
            got = getattr(step.events, name)
            assert_same(f"events.{name}", got, np.stack([getattr(s.events, name) for s in expected]), where)
        assert bool(step.truncated) == expected[0].truncated, f"{where}: truncated"
        assert_state_equal(env, refs, where)

        counts["tagged"] += int(step.events.tagged.sum())
        counts["ate"] += int(step.events.ate.sum())
        counts["in_zone"] += int(step.events.in_target_zone.sum())
        counts["respawned"] += int(((counters_before > 0) & (env.tag_counters == 0)).sum())
        counts["river"] += int((step.rewards < 0).sum())
        if step.truncated:
            counts["resets"] += 1
            obs = env.reset()
            assert_same("reset observations", obs, np.stack([r.reset() for r in refs]), f"{where} reset")
    return counts


@pytest.mark.parametrize("rules", ["paper", "clean"])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_engine_matches_reference(name: str, rules: str) -> None:
    counts = run_differential(CONFIGS[name], rules, STEPS[name], seed=sum(map(ord, name + rules)))
    # The random play must actually exercise the rules being compared.
    assert counts["tagged"] > 20 and counts["respawned"] > 10 and counts["in_zone"] > 0, counts
    assert counts["resets"] >= 1, counts
    if name != "food_d37":  # on food_d37 random agents rarely leave the top rows to reach an apple
        assert counts["ate"] > 10, counts
    if name == "two_teams_walls_river":
        assert counts["river"] > 0, counts


@pytest.mark.parametrize("rules", ["paper", "clean"])
def test_engine_matches_reference_with_one_step_tag_out(rules: str) -> None:
    """tag_out_steps = 1: paper rules respawn in the tag step itself (no forced NOOP), clean after one."""
    overrides = dict(CONFIGS["three_teams_crowded"], tag_out_steps=1)
    run_differential(overrides, rules, 150, seed=7)


def test_mixed_rule_flags() -> None:
    """The flags are independent: each combination away from the presets also agrees."""
    for flags in (
        dict(empty_beam_at_edge=True, tag_out_off_by_one=False, stale_observations=True),
        dict(empty_beam_at_edge=False, tag_out_off_by_one=True, stale_observations=False),
    ):
        run_differential(CONFIGS["two_teams_walls_river"], RulesConfig(**flags), steps=150, seed=11)
