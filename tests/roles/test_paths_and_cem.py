"""The grid geometry the roles build on (ctma.sims.paths) and the cross-entropy method (ctma.learn.cem)."""

from __future__ import annotations

import numpy as np
import pytest

from ctma.learn.cem import CEMGeneration, cross_entropy_search
from ctma.sims.grid import reachable as grid_reachable
from ctma.sims.paths import (
    breadth_first,
    flood,
    line_is_free,
    plan_route,
    pull_taut,
    reachable,
    shortest_path,
)


def distances(walls: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """4-connected step distances by repeated relaxation (an oracle that uses no queue); inf if cut off."""
    dist = np.full(walls.shape, np.inf)
    dist[start] = 0
    free = ~walls
    while True:
        padded = np.pad(dist, 1, constant_values=np.inf)
        best = np.minimum.reduce([padded[2:, 1:-1], padded[:-2, 1:-1], padded[1:-1, 2:], padded[1:-1, :-2]])
        new = np.where(free, np.minimum(dist, best + 1), dist)
        if np.array_equal(new, dist):
            return dist
        dist = new


def random_walls(rng: np.random.Generator) -> np.ndarray:
    width, height = (int(v) for v in rng.integers(2, 16, size=2))
    return rng.random((width, height)) < 0.3


def test_shortest_paths_are_shortest_walkable_and_connected() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        walls = random_walls(rng)
        free_cells = np.argwhere(~walls)
        if len(free_cells) < 2:
            continue
        a, b = (tuple(int(v) for v in free_cells[i]) for i in rng.choice(len(free_cells), 2, replace=False))
        expected = distances(walls, a)[b]
        path = shortest_path(a, b, walls)
        if np.isinf(expected):
            assert path is None
            continue
        assert path is not None and path[0] == a and path[-1] == b
        assert len(path) - 1 == expected
        assert all(not walls[cell] for cell in path)
        assert all(abs(p[0] - q[0]) + abs(p[1] - q[1]) == 1 for p, q in zip(path, path[1:], strict=False))


def test_flood_fills_match_the_distance_oracle() -> None:
    rng = np.random.default_rng(2)
    for _ in range(100):
        walls = random_walls(rng)
        start = (int(rng.integers(walls.shape[0])), int(rng.integers(walls.shape[1])))
        seen = reachable(walls, start)
        oracle = np.isfinite(distances(walls, start))  # the start counts, and is left, even on a wall
        np.testing.assert_array_equal(seen, oracle)
        np.testing.assert_array_equal(grid_reachable(walls, start), seen)


def test_flood_from_several_starts_and_ends_on_walls() -> None:
    walls = np.zeros((7, 3), dtype=bool)
    walls[3, :] = True  # a wall splits the field in two halves
    np.testing.assert_array_equal(flood(~walls, [(0, 0)])[4:], False)
    both = flood(~walls, [(0, 0), (6, 2)])
    np.testing.assert_array_equal(both, ~walls)
    # A path may end on a wall (a zone's corner can sit on one) but never pass through one.
    path = shortest_path((0, 1), (3, 1), walls)
    assert path == [(0, 1), (1, 1), (2, 1), (3, 1)]
    assert shortest_path((0, 1), (5, 1), walls) is None


def test_breadth_first_stops_at_the_goal_before_expanding_it_and_uses_the_given_order() -> None:
    expanded: list[tuple[int, int]] = []

    def neighbours(cell: tuple[int, int]) -> list[tuple[int, int]]:
        expanded.append(cell)
        x, y = cell
        return [(x, y + 1), (x + 1, y)]  # south before east

    search = breadth_first([(0, 0)], lambda c: c[0] < 3 and c[1] < 3, lambda c: c == (1, 1), neighbours)
    assert search.goal == (1, 1) and (1, 1) not in expanded
    assert search.path_to((1, 1)) == [(0, 0), (0, 1), (1, 1)]  # reached through the south neighbour first
    everything = breadth_first([(0, 0), (0, 0)], lambda c: 0 <= c[0] < 3 and 0 <= c[1] < 3)
    assert everything.goal is None and len(everything.parents) == 9


def test_routes_lead_through_the_gap_of_a_barrier_and_are_taut() -> None:
    class Field:
        def __init__(self, walls: np.ndarray) -> None:
            self.walls = walls

        def fit_corner(self, corner: tuple[int, int], size: tuple[int, int]) -> tuple[int, int]:
            w, h = size
            width, height = self.walls.shape
            return min(max(corner[0], 0), width - w), min(max(corner[1], 0), height - h)

    walls = np.zeros((30, 20), dtype=bool)
    walls[15, :] = True
    walls[15, 16:19] = False  # the gap, at y 16..18
    route = plan_route((0, 0), (25, 0), Field(walls), (3, 3))
    centres = [(x + 1, y + 1) for x, y in route.path]
    assert not any(walls[c] for c in centres)
    assert any(x == 15 and 16 <= y <= 18 for x, y in centres)
    vertices = [centres[i] for i in route.bends]
    assert pull_taut(vertices, walls) == vertices  # nothing left to cut short
    assert all(line_is_free(a, b, walls) for a, b in zip(vertices, vertices[1:], strict=False))


def peak_score(generation: int, samples: np.ndarray) -> np.ndarray:
    return -((samples - np.array([0.3, -0.7])) ** 2).sum(axis=1)


def search(seed: int, **overrides) -> tuple[np.ndarray, list[CEMGeneration]]:
    generations: list[CEMGeneration] = []
    settings = dict(
        generations=25,
        population=32,
        elite_fraction=0.25,
        smoothing=0.7,
        init_std=0.35,
        min_std=0.001,
        include_mean=True,
        on_generation=generations.append,
    )
    settings.update(overrides)
    mean = cross_entropy_search(
        peak_score,
        np.array([-1.0, -1.0]),
        np.array([1.0, 1.0]),
        np.zeros(2),
        np.random.default_rng(seed),
        **settings,
    )
    return mean, generations


def test_cem_finds_the_peak_inside_the_box_and_is_reproducible() -> None:
    mean, generations = search(0)
    np.testing.assert_allclose(mean, [0.3, -0.7], atol=0.02)
    assert [g.generation for g in generations] == list(range(25))
    assert generations[-1].elite_scores.mean() > generations[0].elite_scores.mean()
    for g in generations:
        np.testing.assert_array_equal(g.samples[0], g.mean)  # candidate 0 is the current mean
        assert np.all(g.samples >= -1.0) and np.all(g.samples <= 1.0)
        assert g.num_elite == 8 and list(g.scores[g.order]) == sorted(g.scores, reverse=True)
    again, _ = search(0)
    np.testing.assert_array_equal(again, mean)
    other, _ = search(1)
    assert not np.array_equal(other, mean)


def test_cem_respects_the_box_and_the_std_floor() -> None:
    # The peak lies outside the box: the search ends on the nearest corner.
    def outside(generation: int, samples: np.ndarray) -> np.ndarray:
        return -((samples - 5.0) ** 2).sum(axis=1)

    mean = cross_entropy_search(
        outside,
        np.zeros(2),
        np.ones(2),
        np.full(2, 0.5),
        np.random.default_rng(0),
        generations=20,
        population=16,
        elite_fraction=0.25,
        smoothing=0.7,
        init_std=0.35,
        min_std=0.05,
    )
    np.testing.assert_allclose(mean, [1.0, 1.0], atol=0.05)
    _, generations = search(0, min_std=0.1)
    assert all(np.all(g.std >= 0.1 * 2 - 1e-12) for g in generations[1:])


@pytest.mark.parametrize("elite_fraction", [0.01, 1.0])
def test_cem_elite_is_at_least_one_and_at_most_the_population(elite_fraction: float) -> None:
    _, generations = search(0, generations=2, elite_fraction=elite_fraction)
    assert generations[0].num_elite == (1 if elite_fraction < 0.5 else 32)
