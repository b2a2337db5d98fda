"""The rules of the Crossing, one test per fact of docs/crossing.md (sections 1-9), with exact cells.

Every test runs against the plain reference implementation and against the batched engine (one env, index 0),
through the small adapter below, so both are held to the same facts.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import pytest

from ctma.games.crossing.config import (
    BACKWARD,
    DOWN,
    FORWARD,
    LASER,
    LEFT,
    NOOP,
    RIGHT,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    STEP_RIGHT,
    UP,
    CrossingConfig,
)
from ctma.games.crossing.reference import ReferenceCrossing
from ctma.games.crossing.types import CrossingEvents, CrossingStep

FOOD, US, THEM, WALLS, RIVERS, BANNED, TARGET = range(7)
OUT = (-1, -1)
RULE_SETS = ("paper", "clean")


# ------------------------------------------------------------------------------------------ adapters


class EngineAdapter:
    """The batched engine with one env, seen through the reference's per-agent (N,) interface."""

    def __init__(self, module: Any, **overrides: Any) -> None:
        self.env = module.CrossingVecEnv(1, **overrides)
        self.config = self.env.config if hasattr(self.env, "config") else None

    def reset(self, seed: int | None = None) -> np.ndarray:
        return self.env.reset(seed=seed)[0]

    def step(self, actions: Any) -> CrossingStep:
        step = self.env.step(np.asarray(actions)[None])
        events = CrossingEvents(**{name: getattr(step.events, name)[0] for name in CrossingEvents.FIELDS})
        truncated = bool(np.asarray(step.truncated).reshape(-1)[0])
        return CrossingStep(step.observations[0], step.rewards[0], events, truncated)

    def set_target_zone(self, zone: Any, team: int = 0) -> None:
        self.env.set_target_zone(zone, team=team)

    def target_zone(self, team: int = 0) -> Any:
        return self.env.target_zone(0, team=team)

    def beam_mask(self) -> np.ndarray:
        return self.env.beam_mask(0)

    positions = property(lambda self: self.env.positions[0])
    orientations = property(lambda self: self.env.orientations[0])
    tag_counters = property(lambda self: self.env.tag_counters[0])
    apple_cells = property(lambda self: self.env.apple_cells)
    apple_values = property(lambda self: self.env.apple_values[0])
    frame = property(lambda self: self.env.frame)


Game = Any
MakeGame = Callable[..., Game]


@pytest.fixture(params=["reference", "engine"])
def make_game(request: pytest.FixtureRequest) -> MakeGame:
    """A factory ``make_game(**config_overrides)`` for the implementation under test."""
    if request.param == "engine":
        module = pytest.importorskip(
            "ctma.games.crossing.engine", reason="the batched engine is not written yet"
        )
        return lambda **overrides: EngineAdapter(module, **overrides)
    return lambda **overrides: ReferenceCrossing(**overrides)


# ------------------------------------------------------------------------------------------ helpers


def text_map(
    width: int,
    height: int,
    apples: Iterable[tuple[int, int]] = (),
    walls: Iterable[tuple[int, int]] = (),
    rivers: Iterable[tuple[int, int]] = (),
) -> str:
    """ASCII map text of an empty width x height field with the given cells (map coordinates)."""
    rows = [["."] * width for _ in range(height)]
    for char, cells in (("O", apples), ("#", walls), ("R", rivers)):
        for x, y in cells:
            rows[y][x] = char
    return "\n".join("".join(row) for row in rows) + "\n"


def acts(n: int, **by_agent: int) -> np.ndarray:
    """Actions for n agents: NOOP except ``a<i>=ACTION`` entries, e.g. ``acts(3, a0=LASER)``."""
    actions = np.full(n, NOOP, dtype=np.int64)
    for key, action in by_agent.items():
        actions[int(key[1:])] = action
    return actions


def ones(layer: np.ndarray) -> set[tuple[int, int]]:
    """The (lateral, depth) cells where a (W, D) observation layer is 1."""
    return {(int(lateral), int(depth)) for lateral, depth in np.argwhere(layer)}


def pos(game: Game, agent: int) -> tuple[int, int]:
    x, y = game.positions[agent]
    return int(x), int(y)


def single_agent(
    make_game: MakeGame, spawn: tuple[int, int], orientation: int = UP, **overrides: Any
) -> Game:
    overrides.setdefault("map", text_map(9, 9))
    game = make_game(num_agents=1, spawn_points=[spawn], spawn_orientation=orientation, **overrides)
    game.reset()
    return game


# --------------------------------------------------------------------------------------- map and food_d37


FOOD_D37_APPLES = [
    (14, 5), (15, 5), (16, 5),
    (54, 6), (55, 5), (55, 6), (55, 7), (56, 4), (56, 5), (56, 6), (56, 7), (56, 8),
    (57, 5), (57, 6), (57, 7), (58, 6),
]  # fmt: skip


def test_food_d37_map_and_spawn(make_game: MakeGame) -> None:
    game = make_game()
    obs = game.reset()
    grid = CrossingConfig().grid
    assert (grid.width, grid.height) == (60, 20)
    assert [
        tuple(c) for c in np.asarray(game.apple_cells).tolist()
    ] == FOOD_D37_APPLES  # 3 + 13 = 16, x-major
    assert np.array_equal(game.apple_values, np.ones(16))
    assert [tuple(p) for p in np.asarray(game.positions).tolist()] == [(i, 0) for i in range(10)]
    assert np.array_equal(game.orientations, np.full(10, UP))
    assert np.array_equal(game.tag_counters, np.zeros(10))
    assert game.frame == 0
    assert obs.shape == (10, 7, 10, 20) and obs.dtype == np.uint8


def test_food_d37_view_at_spawn(make_game: MakeGame) -> None:
    """Facing UP on row 0: only the own row (neighbours in US) and the wall row above; no food, no zone."""
    game = make_game()
    game.set_target_zone(((20, 0), (5, 5)))
    obs = game.reset()
    for i in range(10):
        # Agent j sits at lateral 5 + (j - i), depth 0; the wall ring is row y = -1 (depth 1) and x = -1.
        assert ones(obs[i, US]) == {(5 + j - i, 0) for j in range(10) if 0 <= 5 + j - i < 10}
        walls = {(lat, 1) for lat in range(10) if i - 5 + lat >= -1}
        if i <= 4:
            walls.add((4 - i, 0))
        assert ones(obs[i, WALLS]) == walls
        for layer in (FOOD, THEM, RIVERS, BANNED, TARGET):
            assert not obs[i, layer].any(), f"agent {i} layer {layer}"
        assert not obs[i, :, :, 2:].any()  # nothing beyond the ring
    assert ones(obs[0, US]) == {(5, 0), (6, 0), (7, 0), (8, 0), (9, 0)}
    assert ones(obs[9, US]) == {(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0)}


# --------------------------------------------------------------------------------------------- observation


@pytest.mark.parametrize(
    ("orientation", "expected_food"),
    [(UP, {(7, 2)}), (RIGHT, {(3, 2)}), (DOWN, {(7, 2)}), (LEFT, {(3, 2)})],
)
def test_view_per_orientation(make_game: MakeGame, orientation: int, expected_food: set) -> None:
    """From (4, 4): UP sees (6, 2) at (l=7, d=2), RIGHT at (3, 2); DOWN sees (2, 6) at (7, 2), LEFT (3, 2)."""
    game = single_agent(make_game, (4, 4), orientation, map=text_map(9, 9, apples=[(6, 2), (2, 6)]))
    obs = game.reset()[0]
    assert obs.shape == (7, 10, 20)
    assert ones(obs[FOOD]) == expected_food
    assert ones(obs[US]) == {(5, 0)}  # the agent itself
    # On a 9x9 map the ring is 5 cells ahead (depth 5) and one column on the agent's far left (lateral 0).
    assert ones(obs[WALLS]) == {(lat, 5) for lat in range(10)} | {(0, d) for d in range(6)}
    assert not obs[:, :, 6:].any()


@pytest.mark.parametrize(
    ("orientation", "apples"),
    [
        (UP, [(2, 2), (5, 4), (6, 4), (4, 1), (3, 5)]),
        (DOWN, [(6, 6), (3, 4), (2, 4), (4, 7), (5, 3)]),
    ],
)
def test_view_size_is_configurable(make_game: MakeGame, orientation: int, apples: list) -> None:
    """view_width 4: 2 cells on the left, 1 on the right; view_depth 3: own row + 2 ahead."""
    game = single_agent(
        make_game, (4, 4), orientation, map=text_map(9, 9, apples=apples), view_width=4, view_depth=3
    )
    obs = game.reset()[0]
    assert obs.shape == (7, 4, 3)
    # UP sees x 2..5, y 4..2 (x 2 = far left); DOWN sees x 6..3, y 4..6 (x 6 = its far left, east).
    assert ones(obs[FOOD]) == {(0, 2), (3, 0)}
    assert ones(obs[US]) == {(2, 0)}


def test_observation_sees_post_move_and_post_rotation_state(make_game: MakeGame) -> None:
    for rules in RULE_SETS:
        game = single_agent(make_game, (4, 4), UP, map=text_map(9, 9, apples=[(7, 4)]), rules=rules)
        obs = game.step([ROTATE_RIGHT]).observations[0]  # now facing RIGHT: (7, 4) is 3 ahead
        assert ones(obs[FOOD]) == {(5, 3)}
        obs = game.step([FORWARD]).observations[0]  # at (5, 4): 2 ahead
        assert ones(obs[FOOD]) == {(5, 2)}


def test_us_and_them_layers(make_game: MakeGame) -> None:
    game = make_game(map=text_map(5, 5), num_agents=3, teams=[0, 1, 0], spawn_points=[(1, 2), (2, 2), (3, 2)])
    obs = game.reset()
    assert ones(obs[0, US]) == {(5, 0), (7, 0)} and ones(obs[0, THEM]) == {(6, 0)}
    assert ones(obs[1, US]) == {(5, 0)} and ones(obs[1, THEM]) == {(4, 0), (6, 0)}
    assert ones(obs[2, US]) == {(5, 0), (3, 0)} and ones(obs[2, THEM]) == {(4, 0)}


def test_walls_rivers_and_river_penalty(make_game: MakeGame) -> None:
    game = single_agent(
        make_game, (1, 1), LEFT, map=text_map(5, 3, walls=[(1, 0)], rivers=[(0, 1)]), river_penalty=-0.5
    )
    step = game.step([FORWARD])  # onto the river at (0, 1)
    assert pos(game, 0) == (0, 1) and step.rewards[0] == pytest.approx(-0.5)
    obs = step.observations[0]  # facing LEFT from (0, 1): cell (x - d, y + 5 - l)
    assert ones(obs[RIVERS]) == {(5, 0)}
    # Ring column x = -1 at depth 1 (laterals for y = -1..3 = l 7..3), ring row y = -1 (l 7, depth 0..1),
    # ring row y = 3 (l 3, depth 0..1) and the '#' at (1, 0)? It is behind the agent: not visible.
    assert ones(obs[WALLS]) == {(lat, 1) for lat in range(3, 8)} | {(7, 0), (3, 0)}
    assert game.step([NOOP]).rewards[0] == pytest.approx(-0.5)  # the penalty is paid every step on the river
    assert game.step([BACKWARD]).rewards[0] == 0.0  # back to (1, 1)
    assert pos(game, 0) == (1, 1)
    assert game.step([STEP_RIGHT]).rewards[0] == 0.0  # facing LEFT, its right is north: (1, 0) is a wall
    assert pos(game, 0) == (1, 1)


def test_wall_ring_blocks_moves(make_game: MakeGame) -> None:
    game = single_agent(make_game, (0, 0), UP, map=text_map(5, 3, walls=[(1, 0)]))
    for action in (FORWARD, STEP_LEFT, STEP_RIGHT):  # the ring north and west, the '#' east
        game.step([action])
        assert pos(game, 0) == (0, 0)
    obs = game.step([BACKWARD]).observations[0]
    assert pos(game, 0) == (0, 1)
    # From (0, 1) facing UP: '#' (1, 0) at (l=6, d=1); ring x = -1 at l 4, y = -1 at depth 2.
    assert ones(obs[WALLS]) == {(4, 0), (4, 1), (4, 2), (5, 2), (6, 2), (7, 2), (8, 2), (9, 2), (6, 1)}


# --------------------------------------------------------------------------------------------- moves


WORLD_STEP = {UP: (0, -1), RIGHT: (1, 0), DOWN: (0, 1), LEFT: (-1, 0)}


@pytest.mark.parametrize("orientation", [UP, RIGHT, DOWN, LEFT])
@pytest.mark.parametrize("action", [FORWARD, STEP_RIGHT, BACKWARD, STEP_LEFT])
def test_moves_are_relative_to_facing(make_game: MakeGame, orientation: int, action: int) -> None:
    game = single_agent(make_game, (4, 4), orientation)
    step = game.step([action])
    dx, dy = WORLD_STEP[(action + orientation) % 4]
    assert pos(game, 0) == (4 + dx, 4 + dy)
    assert tuple(step.events.position[0]) == (4 + dx, 4 + dy)
    assert int(game.orientations[0]) == orientation  # moving never turns


def test_moves_facing_right_example(make_game: MakeGame) -> None:
    expected = {FORWARD: (5, 4), STEP_RIGHT: (4, 5), BACKWARD: (3, 4), STEP_LEFT: (4, 3)}
    for action, cell in expected.items():
        game = single_agent(make_game, (4, 4), RIGHT)
        game.step([action])
        assert pos(game, 0) == cell


def test_rotations(make_game: MakeGame) -> None:
    game = single_agent(make_game, (4, 4), UP)
    seen = []
    for _ in range(4):
        seen.append(int(game.step([ROTATE_RIGHT]).events.orientation[0]))
    assert seen == [RIGHT, DOWN, LEFT, UP]
    seen = []
    for _ in range(4):
        game.step([ROTATE_LEFT])
        seen.append(int(game.orientations[0]))
    assert seen == [LEFT, DOWN, RIGHT, UP]
    assert pos(game, 0) == (4, 4)


def _row_game(make_game: MakeGame, spawns: list[tuple[int, int]]) -> Game:
    game = make_game(map=text_map(8, 1), num_agents=len(spawns), spawn_points=spawns, spawn_orientation=RIGHT)
    game.reset()
    return game


def test_moves_resolve_in_index_order(make_game: MakeGame) -> None:
    # Agent 0 cannot enter the cell agent 1 is about to vacate ...
    game = _row_game(make_game, [(1, 0), (2, 0)])
    game.step([FORWARD, FORWARD])
    assert [pos(game, 0), pos(game, 1)] == [(1, 0), (3, 0)]
    # ... but agent 1 can enter the cell agent 0 just vacated.
    game = _row_game(make_game, [(2, 0), (1, 0)])
    game.step([FORWARD, FORWARD])
    assert [pos(game, 0), pos(game, 1)] == [(3, 0), (2, 0)]
    # A chain moving east: only the front agent moves when it has the highest index.
    game = _row_game(make_game, [(1, 0), (2, 0), (3, 0)])
    game.step([FORWARD] * 3)
    assert [pos(game, i) for i in range(3)] == [(1, 0), (2, 0), (4, 0)]
    game = _row_game(make_game, [(3, 0), (2, 0), (1, 0)])
    game.step([FORWARD] * 3)
    assert [pos(game, i) for i in range(3)] == [(4, 0), (3, 0), (2, 0)]


def test_same_target_cell_goes_to_lower_index_and_no_swaps(make_game: MakeGame) -> None:
    game = _row_game(make_game, [(1, 0), (3, 0)])
    game.step([FORWARD, BACKWARD])  # both want (2, 0)
    assert [pos(game, 0), pos(game, 1)] == [(2, 0), (3, 0)]
    game = _row_game(make_game, [(3, 0), (1, 0)])
    game.step([BACKWARD, FORWARD])
    assert [pos(game, 0), pos(game, 1)] == [(2, 0), (1, 0)]
    game = _row_game(make_game, [(1, 0), (2, 0)])
    game.step([FORWARD, BACKWARD])  # a swap is never allowed
    assert [pos(game, 0), pos(game, 1)] == [(1, 0), (2, 0)]


# --------------------------------------------------------------------------------------------- laser


BEAM_4X2 = {
    UP: {(x, y) for x in range(2, 6) for y in (2, 3)},
    RIGHT: {(x, y) for x in (5, 6) for y in range(2, 6)},
    DOWN: {(x, y) for x in range(3, 7) for y in (5, 6)},
    LEFT: {(x, y) for x in (2, 3) for y in range(3, 7)},
}


@pytest.mark.parametrize("orientation", [UP, RIGHT, DOWN, LEFT])
def test_beam_geometry_even_width(make_game: MakeGame, orientation: int) -> None:
    """Width 4: laterals -2..1 (two on the left, one on the right); depth 1..2 ahead of (4, 4)."""
    game = single_agent(make_game, (4, 4), orientation, beam_width=4, beam_depth=2)
    step = game.step([LASER])
    assert bool(step.events.fired[0])
    mask = game.beam_mask()
    assert mask.shape == (9, 9)
    assert {(int(x), int(y)) for x, y in np.argwhere(mask)} == BEAM_4X2[orientation]


def test_default_beam_is_5_wide_20_deep_and_unblocked(make_game: MakeGame) -> None:
    walls = [(x, 15) for x in (3, 4, 5, 6, 7)]
    #             firer    in: l-2 d1  in: l+2 d20  d21    l+3     l-3     behind  beside
    spawns = [(5, 21), (3, 20), (7, 1), (5, 0), (8, 20), (2, 20), (5, 22), (6, 21)]
    game = make_game(
        map=text_map(11, 23, walls=walls), num_agents=8, spawn_points=spawns, teams=[0, 0, 1, 0, 0, 1, 0, 1]
    )
    game.reset()
    step = game.step(acts(8, a0=LASER))
    assert step.events.tagged.tolist() == [False, True, True, False, False, False, False, False]
    assert (int(step.events.us_hits[0]), int(step.events.them_hits[0])) == (1, 1)
    assert step.events.us_hits[1:].sum() == 0 and step.events.them_hits[1:].sum() == 0
    assert [pos(game, i) for i in (1, 2)] == [OUT, OUT]
    assert tuple(step.events.position[1]) == (3, 20)  # the cell during the step, before the tag
    beam = {(int(x), int(y)) for x, y in np.argwhere(game.beam_mask())}
    assert beam == {(x, y) for x in range(3, 8) for y in range(1, 21)}


def test_mutual_tagging_and_fired_flag(make_game: MakeGame) -> None:
    game = make_game(map=text_map(5, 6), num_agents=2, spawn_points=[(2, 4), (2, 2)])
    game.reset()
    game.step(acts(2, a1=ROTATE_RIGHT))
    game.step(acts(2, a1=ROTATE_RIGHT))  # agent 1 now faces DOWN, towards agent 0
    step = game.step([LASER, LASER])
    assert step.events.fired.tolist() == [True, True]
    assert step.events.tagged.tolist() == [True, True]
    assert step.events.us_hits.tolist() == [1, 1]
    step = game.step([LASER, LASER])  # out agents' actions are NOOP: no fire, no penalty
    assert step.events.fired.tolist() == [False, False]


def test_eat_and_get_tagged_in_one_step(make_game: MakeGame) -> None:
    game = make_game(map=text_map(5, 6, apples=[(2, 2)]), num_agents=2, spawn_points=[(2, 4), (2, 3)])
    game.reset()
    step = game.step([LASER, FORWARD])  # agent 1 steps onto the apple, inside agent 0's beam
    assert step.events.ate.tolist() == [False, True]
    assert step.events.tagged.tolist() == [False, True]
    assert step.rewards.tolist() == [0.0, 1.0]


@pytest.mark.parametrize("rules", RULE_SETS)
def test_laser_at_the_map_edge(make_game: MakeGame, rules: str) -> None:
    """Facing UP on row 0 (or LEFT on column 0) the beam is empty (paper) or lies off the map (clean): it
    counts as fired and tags nobody in both rule sets. One row further in, the beam covers row 0."""
    game = make_game(rules=rules)
    game.reset()
    step = game.step(acts(10, a3=LASER))
    assert step.events.fired.tolist() == [i == 3 for i in range(10)]
    assert not step.events.tagged.any() and not game.beam_mask().any()
    game = make_game(rules=rules, num_agents=3, spawn_points=[(0, 3), (0, 1), (1, 0)], spawn_orientation=LEFT)
    game.reset()
    step = game.step(acts(3, a0=LASER))  # column 0 facing LEFT
    assert step.events.fired[0] and not step.events.tagged.any() and not game.beam_mask().any()
    game.step(acts(3, a2=ROTATE_RIGHT))  # agent 2 at (1, 0) faces UP
    step = game.step(
        acts(3, a1=ROTATE_RIGHT)
    )  # agent 1 at (0, 1) faces UP, agent 2 is at lateral +1, depth 1
    step = game.step(acts(3, a1=LASER))
    assert step.events.tagged.tolist() == [False, False, True]


# --------------------------------------------------------------------------------- tag-out and respawn


def _tag_game(make_game: MakeGame, rules: str, **overrides: Any) -> Game:
    """Agent 0 at (2, 4) and agent 1 at (2, 2), both facing UP; a zone covers the whole map."""
    game = make_game(
        map=text_map(5, 5), num_agents=2, spawn_points=[(2, 4), (2, 2)], rules=rules, **overrides
    )
    game.set_target_zone(((0, 0), (5, 5)))
    game.reset()
    return game


@pytest.mark.parametrize(("rules", "out_steps"), [("paper", 24), ("clean", 25)])
def test_tag_out_and_respawn_timing(make_game: MakeGame, rules: str, out_steps: int) -> None:
    game = _tag_game(make_game, rules)
    game.step(acts(2, a1=ROTATE_RIGHT))  # agent 1 turns; it must respawn facing UP
    step = game.step(acts(2, a0=LASER, a1=FORWARD))  # tag step t: agent 1 moves east to (3, 2), tagged there
    assert step.events.tagged.tolist() == [False, True]
    assert tuple(step.events.position[1]) == (3, 2)  # facing RIGHT, FORWARD went east
    assert bool(step.events.in_target_zone[1])  # computed before the tag
    assert pos(game, 1) == OUT and int(game.tag_counters[1]) == out_steps
    if rules == "paper":
        assert ones(step.observations[1, US]) == {(5, 0)}  # still a normal (stale) observation at step t
        assert ones(step.observations[0, US]) == {(5, 0), (6, 2)}
    else:
        assert not step.observations[1].any()
        assert ones(step.observations[0, US]) == {(5, 0)}
    for k in range(1, out_steps + 1):  # forced NOOP: FORWARD is ignored, no fire, no zone, zero observation
        step = game.step(acts(2, a1=LASER if k % 2 else FORWARD))
        assert not step.events.fired[1] and not step.events.in_target_zone[1]
        assert tuple(step.events.position[1]) == OUT
        # Paper: the respawn step's observation is still taken before the respawn. Clean: after it.
        assert step.observations[1].any() == (rules == "clean" and k == out_steps), f"step t+{k}"
        assert int(game.tag_counters[1]) == out_steps - k
        assert pos(game, 1) == (OUT if k < out_steps else (2, 2))
        # events.orientation is the orientation after this step's rotation (types.py): the one held while out,
        # also on the respawn step, since the respawn (step 9) comes after it.
        assert int(step.events.orientation[1]) == RIGHT, f"step t+{k}"
    assert int(game.orientations[1]) == UP  # the respawn restores the spawn orientation
    step = game.step(acts(2, a1=FORWARD))  # t + out_steps + 1: it acts again
    assert pos(game, 1) == (2, 1) and step.observations[1].any()


@pytest.mark.parametrize(("rules", "out_steps"), [("paper", 4), ("clean", 5)])
def test_tag_out_steps_is_configurable(make_game: MakeGame, rules: str, out_steps: int) -> None:
    game = _tag_game(make_game, rules, tag_out_steps=5)
    game.step(acts(2, a0=LASER))
    counters = [int(game.tag_counters[1])]
    for _ in range(out_steps):
        game.step(acts(2))
        counters.append(int(game.tag_counters[1]))
    assert counters == list(range(out_steps, -1, -1))
    assert pos(game, 1) == (2, 2)


@pytest.mark.parametrize(("rules", "out_steps"), [("paper", 24), ("clean", 25)])
def test_blocked_respawn_holds_counter_at_one(make_game: MakeGame, rules: str, out_steps: int) -> None:
    game = _tag_game(make_game, rules)
    game.step(acts(2, a0=LASER))  # step 0: agent 1 tagged at (2, 2)
    game.step(acts(2, a0=FORWARD))  # step 1: agent 0 to (2, 3)
    game.step(acts(2, a0=FORWARD))  # step 2: agent 0 onto agent 1's spawn (2, 2)
    for k in range(3, 30):
        step = game.step(acts(2, a1=FORWARD))
        assert pos(game, 1) == OUT
        assert int(game.tag_counters[1]) == max(out_steps - k, 1), f"step {k}"
        assert not step.observations[1].any()
    step = game.step(acts(2, a0=BACKWARD))  # step 30: the blocker leaves; agent 1 respawns in the same step
    assert pos(game, 0) == (2, 3) and pos(game, 1) == (2, 2) and int(game.tag_counters[1]) == 0
    assert step.observations[1].any() == (rules == "clean")
    step = game.step(acts(2, a1=FORWARD))
    assert pos(game, 1) == (2, 1) and step.observations[1].any()


# --------------------------------------------------------------------------------------------- apples


@pytest.mark.parametrize("rules", RULE_SETS)
def test_apple_regrowth_and_visibility(make_game: MakeGame, rules: str) -> None:
    """Eaten at step 0: value -15, +1 a step; available at step 16, seen at step 17 (paper) / 16 (clean)."""
    game = single_agent(make_game, (2, 2), UP, map=text_map(5, 5, apples=[(2, 1)]), rules=rules)
    step = game.step([FORWARD])
    assert step.events.ate[0] and step.rewards[0] == 1.0 and int(game.apple_values[0]) == -15
    assert ones(step.observations[0, FOOD]) == ({(5, 0)} if rules == "paper" else set())
    game.step([BACKWARD])  # step 1: back to (2, 2); the apple cell is at (l=5, d=1)
    assert int(game.apple_values[0]) == -14
    first_seen = None
    for k in range(2, 19):
        step = game.step([NOOP])
        assert int(game.apple_values[0]) == min(-15 + k, 1)
        if first_seen is None and step.observations[0, FOOD, 5, 1]:
            first_seen = k
    assert first_seen == (17 if rules == "paper" else 16)


def test_apple_edible_again_after_16_steps(make_game: MakeGame) -> None:
    game = single_agent(make_game, (2, 2), UP, map=text_map(5, 5, apples=[(2, 1)]))
    assert game.step([FORWARD]).events.ate[0]  # step 0
    game.step([BACKWARD])  # step 1
    for _ in range(2, 15):
        game.step([NOOP])
    step = game.step([FORWARD])  # step 15: on the cell, value 0 after regrowth: not yet
    assert not step.events.ate[0] and int(game.apple_values[0]) == 0
    step = game.step([NOOP])  # step 16: regrows to 1 before consumption, eaten
    assert step.events.ate[0] and step.rewards[0] == 1.0 and int(game.apple_values[0]) == -15


def test_apple_regrowth_steps_is_configurable(make_game: MakeGame) -> None:
    game = single_agent(make_game, (2, 1), UP, map=text_map(5, 5, apples=[(2, 1)]), apple_regrowth_steps=3)
    ate = [bool(game.step([NOOP]).events.ate[0]) for _ in range(10)]  # standing on the apple the whole time
    assert ate == [True, False, False, False, True, False, False, False, True, False]


# -------------------------------------------------------------------------------------- target zones


def test_zone_flags_use_post_move_cells(make_game: MakeGame) -> None:
    game = single_agent(make_game, (2, 4), UP, map=text_map(5, 5))
    game.set_target_zone(((1, 1), (2, 2)))
    assert game.target_zone() == ((1, 1), (2, 2))
    assert not game.step([FORWARD]).events.in_target_zone[0]  # (2, 3)
    step = game.step([FORWARD])  # (2, 2)
    assert step.events.in_target_zone[0] and not step.events.in_banned_zone[0]
    # From (2, 2) facing UP: x = l - 3, y = 2 - d; the zone x 1..2, y 1..2 is at l 4..5, d 0..1.
    assert ones(step.observations[0, TARGET]) == {(4, 0), (5, 0), (4, 1), (5, 1)}
    game.set_target_zone(None)
    step = game.step([NOOP])
    assert game.target_zone() is None and not step.events.in_target_zone[0]
    assert not step.observations[0, TARGET].any()


def test_zone_observation_and_reset(make_game: MakeGame) -> None:
    game = single_agent(make_game, (2, 4), UP, map=text_map(5, 5))
    game.set_target_zone(((1, 1), (2, 2)))
    obs = game.reset()[0]  # the reset observation shows the zone set at that moment
    assert ones(obs[TARGET]) == {(4, 2), (5, 2), (4, 3), (5, 3)}
    game.set_target_zone(((3, 3), (2, 2)))  # set between steps: this step already uses it
    step = game.step([NOOP])
    assert ones(step.observations[0, TARGET]) == {(6, 0), (7, 0), (6, 1), (7, 1)}


def test_zones_are_per_team(make_game: MakeGame) -> None:
    game = make_game(
        map=text_map(5, 5), num_agents=2, teams=[0, 1], spawn_points=[(1, 2), (3, 2)],
        target_zones=[None, ((0, 0), (5, 5))],
    )  # fmt: skip
    obs = game.reset()
    assert game.target_zone(0) is None and game.target_zone(1) == ((0, 0), (5, 5))
    assert not obs[0, TARGET].any() and obs[1, TARGET].any()
    step = game.step([NOOP, NOOP])
    assert step.events.in_target_zone.tolist() == [False, True]
    game.set_target_zone(((1, 2), (1, 1)), team=0)
    step = game.step([NOOP, NOOP])
    assert step.events.in_target_zone.tolist() == [True, True]
    assert ones(step.observations[0, TARGET]) == {(5, 0)}


# ------------------------------------------------------------------------------------------ episodes


def test_truncation_and_reset(make_game: MakeGame) -> None:
    game = make_game(map=text_map(5, 6, apples=[(2, 1)]), num_agents=2, spawn_points=[(2, 4), (2, 2)],
                     episode_length=4)  # fmt: skip
    game.reset()
    truncated = []
    for actions in ([LASER, ROTATE_RIGHT], [FORWARD, NOOP], [FORWARD, NOOP], [FORWARD, NOOP]):
        truncated.append(game.step(actions).truncated)
    assert truncated == [False, False, False, True] and game.frame == 4
    assert pos(game, 1) == OUT and pos(game, 0) == (2, 1)
    assert np.array_equal(game.apple_values, [-15]) and int(game.orientations[1]) == RIGHT
    game.reset()
    assert game.frame == 0
    assert [pos(game, 0), pos(game, 1)] == [(2, 4), (2, 2)]
    assert np.array_equal(game.tag_counters, [0, 0]) and np.array_equal(game.orientations, [UP, UP])
    assert np.array_equal(game.apple_values, [1])


# ------------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "actions",
    [
        np.zeros(3, dtype=int),
        np.zeros((2, 1), dtype=int),
        np.array([0, 8]),
        np.array([-1, 0]),
        np.array([0.5, 1.5]),
    ],
    ids=["too-many", "bad-shape", "above-7", "negative", "float"],
)
def test_bad_actions_raise(make_game: MakeGame, actions: np.ndarray) -> None:
    game = make_game(map=text_map(5, 5), num_agents=2)
    game.reset()
    with pytest.raises(ValueError, match="action"):
        game.step(actions)


@pytest.mark.parametrize(
    "zone",
    [((3, 3), (3, 1)), ((-1, 0), (2, 2)), ((0, 0), (0, 2)), "corner", ((1, 2, 3), (1, 1))],
    ids=["past-east-edge", "negative", "empty", "not-a-zone", "three-coords"],
)
def test_bad_zones_raise(make_game: MakeGame, zone: Any) -> None:
    game = make_game(map=text_map(5, 5), num_agents=2)
    with pytest.raises(ValueError, match="zone"):
        game.set_target_zone(zone)


def test_bad_team_raises(make_game: MakeGame) -> None:
    game = make_game(map=text_map(5, 5), num_agents=2, teams=[0, 1])
    with pytest.raises(ValueError, match="team"):
        game.set_target_zone(((0, 0), (1, 1)), team=2)


def test_reference_error_messages_name_the_problem() -> None:
    game = ReferenceCrossing(map=text_map(5, 5), num_agents=2)
    with pytest.raises(ValueError, match=r"shape \(2,\).*got shape \(3,\)"):
        game.step([0, 0, 0])
    with pytest.raises(ValueError, match=r"0\.\.7, got 9 for agent 1"):
        game.step([0, 9])
    with pytest.raises(ValueError, match="integers"):
        game.step([0.0, 1.0])
    with pytest.raises(ValueError, match="outside the 5x5 map"):
        game.set_target_zone(((4, 4), (2, 2)))
