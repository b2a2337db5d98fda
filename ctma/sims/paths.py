"""Grid geometry: breadth-first search, raster lines, taut paths and zone routes.

Arrays are indexed ``[x, y]`` as everywhere in :mod:`ctma.sims`; cells are ``(x, y)`` tuples and
neighbours are 4-connected. This module holds the code base's one breadth-first search
(:func:`breadth_first`): flood fills (:func:`flood`, :func:`reachable`), shortest paths
(:func:`shortest_path`) and the scouts' walk to the nearest unexplored cell are all instances of it.

Routes. A zone moves through *corners* (its north-west cell); :func:`plan_route` plans the path of the zone's
centre: a straight raster line (:func:`line_cells`) when no wall lies on it, otherwise a shortest walkable
path pulled taut into straight legs (:func:`pull_taut`), so that a zone led along it passes through the gap
of a barrier instead of into the wall.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from ctma.config import ConfigError
from ctma.sims.zones import ZONE_SIZE

Cell = tuple[int, int]


# ---------------------------------------------------------------------- breadth-first search


def four_neighbours(cell: Cell) -> tuple[Cell, ...]:
    """The 4-connected neighbours of ``cell`` in the search's order: east, west, south, north."""
    x, y = cell
    return (x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)


@dataclass(frozen=True)
class Search:
    """What :func:`breadth_first` found.

    Attributes:
        parents: Every cell reached, mapped to the cell it was reached from (``None`` for a start).
        goal: The first cell popped that satisfied ``is_goal``; ``None`` if none did (or none was asked for).
    """

    parents: dict[Cell, Cell | None]
    goal: Cell | None

    def path_to(self, cell: Cell) -> list[Cell]:
        """The cells from a start to ``cell`` (both included), following :attr:`parents`.

        Raises:
            KeyError: If ``cell`` was not reached.
        """
        path = [cell]
        parent = self.parents[cell]
        while parent is not None:
            path.append(parent)
            parent = self.parents[parent]
        return path[::-1]


def breadth_first(
    starts: Iterable[Cell],
    passable: Callable[[Cell], bool],
    is_goal: Callable[[Cell], bool] | None = None,
    neighbours: Callable[[Cell], Iterable[Cell]] = four_neighbours,
) -> Search:
    """Breadth-first search from ``starts`` through the cells ``passable`` admits.

    Cells are expanded first in, first out; a neighbour joins the frontier the first time it is seen and
    ``passable``. The search stops at the first popped cell for which ``is_goal`` holds (checked before the
    cell is expanded, so ``neighbours`` is never called on it).

    Args:
        starts: Where the search begins (always reached, passable or not; duplicates count once).
        passable: Whether a neighbour may be entered (bounds checks belong here).
        is_goal: Stop condition; ``None`` searches everything reachable.
        neighbours: The cells adjacent to a cell, in the order they are tried (default:
            :func:`four_neighbours`).

    Returns:
        The :class:`Search`.
    """
    parents: dict[Cell, Cell | None] = {}
    queue: deque[Cell] = deque()
    for start in starts:
        if start not in parents:
            parents[start] = None
            queue.append(start)
    while queue:
        cell = queue.popleft()
        if is_goal is not None and is_goal(cell):
            return Search(parents, cell)
        for nxt in neighbours(cell):
            if nxt not in parents and passable(nxt):
                parents[nxt] = cell
                queue.append(nxt)
    return Search(parents, None)


def _inside(shape: tuple[int, ...]) -> Callable[[Cell], bool]:
    width, height = shape[0], shape[1]
    return lambda cell: 0 <= cell[0] < width and 0 <= cell[1] < height


def flood(passable: np.ndarray, starts: Iterable[Cell]) -> np.ndarray:
    """Bool ``[x, y]`` like ``passable``: the cells 4-connected to ``starts`` through passable cells.

    The starts themselves are included whether passable or not.
    """
    rows = np.asarray(passable, dtype=bool).tolist()  # nested lists index faster than numpy scalars
    inside = _inside(np.shape(passable))
    search = breadth_first(starts, lambda c: inside(c) and rows[c[0]][c[1]])
    seen = np.zeros(np.shape(passable), dtype=bool)
    if search.parents:
        xs, ys = zip(*search.parents, strict=True)
        seen[list(xs), list(ys)] = True
    return seen


def reachable(walls: np.ndarray, start: Cell) -> np.ndarray:
    """Bool ``[x, y]``: the cells 4-connected to ``start`` through non-wall cells (``start`` included)."""
    return flood(~np.asarray(walls, dtype=bool), [start])


def shortest_path(a: Cell, b: Cell, walls: np.ndarray) -> list[Cell] | None:
    """A shortest 4-connected path from ``a`` to ``b`` through non-wall cells (the ends may be walls).

    Among equally short paths the one found first in :func:`four_neighbours` order is returned; ``None`` when
    ``b`` cannot be reached.
    """
    inside = _inside(walls.shape)
    search = breadth_first([a], lambda c: inside(c) and (not walls[c] or c == b), is_goal=lambda c: c == b)
    return None if search.goal is None else search.path_to(search.goal)


# ---------------------------------------------------------------------- lines and taut paths


def line_cells(a: Cell, b: Cell) -> list[Cell]:
    """The 8-connected raster line from ``a`` to ``b``, ends included: a cell per step of the longer axis."""
    (ax, ay), (bx, by) = a, b
    steps = max(abs(bx - ax), abs(by - ay))
    if steps == 0:
        return [(int(ax), int(ay))]
    t = np.arange(steps + 1) / steps
    # floor(v + 0.5) rounds halves the same way in both directions of travel, unlike banker's rounding.
    xs = np.floor(ax + t * (bx - ax) + 0.5).astype(int)
    ys = np.floor(ay + t * (by - ay) + 0.5).astype(int)
    return [(int(x), int(y)) for x, y in zip(xs, ys, strict=True)]


def line_is_free(a: Cell, b: Cell, walls: np.ndarray) -> bool:
    """No wall on the raster line from ``a`` to ``b``, and no diagonal step squeezing between two walls."""
    cells = line_cells(a, b)
    for (x0, y0), (x1, y1) in zip(cells, cells[1:] + [cells[-1]], strict=True):
        if walls[x1, y1]:
            return False
        if x0 != x1 and y0 != y1 and walls[x1, y0] and walls[x0, y1]:
            return False
    return not walls[cells[0]]


def pull_taut(path: list[Cell], walls: np.ndarray) -> list[Cell]:
    """The vertices of ``path`` once every run that a free straight line can cut short is replaced by it."""
    vertices = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not line_is_free(path[i], path[j], walls):
            j -= 1
        vertices.append(path[j])
        i = j
    return vertices


def taut_legs(a: Cell, b: Cell, walls: np.ndarray) -> list[Cell]:
    """Vertices from ``a`` to ``b``: just (a, b) when the line is free, else a shortest path pulled taut."""
    if line_is_free(a, b, walls):
        return [a, b]
    path = shortest_path(a, b, walls)
    if path is None:  # unreachable: fly straight and let the followers do what they can
        return [a, b]
    return pull_taut(path, walls)


def nearest_cell(cell: Cell, allowed: np.ndarray) -> Cell:
    """The allowed cell nearest to ``cell`` (Euclidean; ties: x-major order); ``cell`` if none is."""
    if allowed[cell]:
        return cell
    candidates = np.argwhere(allowed)
    if len(candidates) == 0:
        return cell
    distance = ((candidates - np.array(cell)) ** 2).sum(axis=1)
    x, y = candidates[int(np.argmin(distance))]
    return int(x), int(y)


# ---------------------------------------------------------------------- zone routes


class ZoneMap(Protocol):
    """A map a zone moves on: its walls and how a corner is fitted onto it (e.g. a leader's map)."""

    walls: np.ndarray

    def fit_corner(self, corner: Cell, size: tuple[int, int]) -> Cell:
        """``corner`` moved the least so that a zone of ``size`` lies on the map."""
        ...


@dataclass(frozen=True)
class KnownMap:
    """A map as a planner knows it: its size, its walls and the team's spawn cells (a :class:`ZoneMap`).

    Attributes:
        width: Map columns.
        height: Map rows.
        walls: Bool ``[x, y]`` wall cells inside the map.
        spawns: The team's spawn cells (x, y).
    """

    width: int
    height: int
    walls: np.ndarray
    spawns: tuple[Cell, ...]

    @classmethod
    def open_field(cls, width: int, height: int, spawns: Sequence[Cell] = ((0, 0),)) -> KnownMap:
        """A map without walls."""
        return cls(int(width), int(height), np.zeros((width, height), dtype=bool), tuple(spawns))

    def fit_corner(self, corner: Cell, size: tuple[int, int]) -> Cell:
        """``corner`` moved the least so that a zone of ``size`` lies on the map."""
        w, h = size
        return (min(max(int(corner[0]), 0), self.width - w), min(max(int(corner[1]), 0), self.height - h))

    def check_cell(self, cell: Cell, what: str) -> Cell:
        """Return ``cell`` as ints, or raise :class:`ConfigError` when it lies off the map."""
        x, y = int(cell[0]), int(cell[1])
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ConfigError(
                f"{what} {tuple(cell)} is off the {self.width}x{self.height} map "
                f"(x 0..{self.width - 1}, y 0..{self.height - 1})"
            )
        return x, y

    def spawn_corner(self, size: tuple[int, int]) -> Cell:
        """The corner of the zone centred on the spawn area (clipped to the map)."""
        xs = [x for x, _ in self.spawns]
        ys = [y for _, y in self.spawns]
        centre = (int(math.floor(np.mean(xs))), int(math.floor(np.mean(ys))))
        return self.fit_corner((centre[0] - size[0] // 2, centre[1] - size[1] // 2), size)


@dataclass(frozen=True)
class Route:
    """A planned zone route.

    Attributes:
        path: Zone corners from the start to the goal, consecutive ones at most one cell apart in x and y.
        bends: Indices into ``path`` of the route's vertices (start, bends round walls and via points, goal).
    """

    path: list[Cell]
    bends: list[int]


def plan_route(
    start: Cell,
    goal: Cell,
    leader_map: ZoneMap,
    size: tuple[int, int] = ZONE_SIZE,
    via: Sequence[Cell] = (),
) -> Route:
    """A route for the zone from corner ``start`` to corner ``goal`` through the corners ``via``.

    The zone's centre is planned: each leg is a straight raster line when no wall lies on it, else a shortest
    walkable path pulled taut into straight legs. A via point whose centre falls on a wall (or out of the
    start's reach) is moved to the nearest reachable cell, so that a bend never sends the zone through a wall.

    Args:
        start: First zone corner.
        goal: Last zone corner.
        leader_map: The map (walls and corner fitting), e.g. a :class:`KnownMap`.
        size: Zone size (w, h).
        via: Intermediate corners, visited in order.

    Returns:
        The :class:`Route`; every corner lies on the map.
    """
    w, h = size
    half = (w // 2, h // 2)
    corners = [leader_map.fit_corner(c, size) for c in (start, *via, goal)]
    centres = [(cx + half[0], cy + half[1]) for cx, cy in corners]
    walls = leader_map.walls
    if len(centres) > 2:
        reach = reachable(walls, centres[0])
        centres[1:-1] = [nearest_cell(c, reach) for c in centres[1:-1]]
    vertices = [centres[0]]
    for a, b in zip(centres, centres[1:], strict=False):
        vertices += taut_legs(a, b, walls)[1:]
    path: list[Cell] = []
    bends: list[int] = []
    for k, (a, b) in enumerate(zip(vertices, vertices[1:] + [vertices[-1]], strict=True)):
        cells = line_cells(a, b) if k < len(vertices) - 1 else [a]
        for i, (cx, cy) in enumerate(cells):
            corner = leader_map.fit_corner((cx - half[0], cy - half[1]), size)
            if not path or path[-1] != corner:
                path.append(corner)
            if i == 0 and (not bends or bends[-1] != len(path) - 1):
                bends.append(len(path) - 1)
    return Route(path, bends)


def plan_path(
    start: Cell,
    goal: Cell,
    leader_map: ZoneMap,
    size: tuple[int, int] = ZONE_SIZE,
    via: Sequence[Cell] = (),
) -> list[Cell]:
    """The corners of :func:`plan_route`'s route (see there)."""
    return plan_route(start, goal, leader_map, size, via).path


def waypoints_every(path: Sequence[Cell], step_cells: int, bends: Sequence[int] = ()) -> list[Cell]:
    """Waypoints along ``path``: on each leg between consecutive ``bends``, every ``step_cells``-th cell and
    the leg's end (so every bend and the last cell are waypoints; the start is not)."""
    if step_cells < 1:
        raise ConfigError(f"step_cells must be >= 1, got {step_cells}")
    marks = sorted({0, len(path) - 1, *(b for b in bends if 0 <= b < len(path))})
    indices: list[int] = []
    for a, b in zip(marks, marks[1:], strict=False):
        indices += list(range(a + step_cells, b, step_cells)) + [b]
    if not indices:
        indices = [len(path) - 1]
    return [(int(path[i][0]), int(path[i][1])) for i in indices]


PathShape = Literal["straight", "east_then_south", "south_then_east"]
PATH_SHAPES: tuple[str, ...] = ("straight", "east_then_south", "south_then_east")


def shape_via(start: Cell, goal: Cell, shape: PathShape) -> list[Cell]:
    """The bend of a path shape: none (straight), along x first (east_then_south) or along y first.

    ``east`` and ``south`` name the paper's case (goal east and south of the spawn); for other goals the legs
    run the same way along x first or y first.
    """
    if shape == "straight":
        return []
    if shape == "east_then_south":
        return [(goal[0], start[1])]
    if shape == "south_then_east":
        return [(start[0], goal[1])]
    raise ConfigError(f"unknown path shape {shape!r}; allowed: {', '.join(PATH_SHAPES)}")


__all__ = [
    "PATH_SHAPES",
    "Cell",
    "KnownMap",
    "PathShape",
    "Route",
    "Search",
    "ZoneMap",
    "breadth_first",
    "flood",
    "four_neighbours",
    "line_cells",
    "line_is_free",
    "nearest_cell",
    "plan_path",
    "plan_route",
    "pull_taut",
    "reachable",
    "shortest_path",
    "shape_via",
    "taut_legs",
    "waypoints_every",
]
